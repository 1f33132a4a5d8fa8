//! The definition of a character graph: parameters and one state machine per animator
//! layer, validated once ([`GraphDef::new`]) and then shared by every character.

use crate::animator::{MotionId, Play, Rig, SyncMode, Transition, TransitionMode};

use super::error::{GraphError, Place};
use super::params::{Condition, ParamDef, ParamId, ParamKind};

/// Most transitions one update may fire per machine (zero-duration chains; cycles of
/// instant transitions are refused by [`GraphDef::new`], so this bound is never the reason
/// a chain stops on a valid graph unless it is longer than this).
pub const MAX_TRANSITIONS_PER_UPDATE: usize = 16;

/// Where a state's blend-space parameters come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Drive {
    /// The motion has no parameter (a clip, a blend).
    #[default]
    Fixed,
    /// A 1D blend space driven by a float parameter.
    Space1D(ParamId),
    /// A 2D blend space driven by two float parameters (x, y).
    Space2D(ParamId, ParamId),
}

/// A state: a motion of the rig (clip, N-way blend, 1D or 2D blend space) and how it plays.
#[derive(Clone, Debug, PartialEq)]
pub struct StateDef {
    /// The name (unique in its machine).
    pub name: String,
    /// What plays.
    pub motion: MotionId,
    /// Rate, loop mode and start.
    pub play: Play,
    /// Blend-space parameters.
    pub drive: Drive,
    /// The layer's weight while in this state (faded over the transition into it);
    /// `None` leaves it as it is. A state of weight 0 lets the layers below show (an
    /// upper-body layer between punches).
    pub layer_weight: Option<f32>,
}

/// A transition between states.
#[derive(Clone, Debug, PartialEq)]
pub struct TransitionDef {
    /// The state it leaves; `None`: any state (except its own target).
    pub from: Option<usize>,
    /// The state it enters.
    pub to: usize,
    /// All must hold.
    pub conditions: Vec<Condition>,
    /// Normalized time of the source's motion (cycles travelled, > 0) the transition waits
    /// for: below 1 it is met once per cycle (at each `k + exit`), from 1 on once.
    pub exit_time: Option<f64>,
    /// The animator transition: duration, curve, sync, cross-fade or inertialization.
    pub blend: Transition,
    /// Higher first when several are ready at once; a transition in flight is interrupted
    /// only by a ready transition of strictly higher priority (from its target or any
    /// state).
    pub priority: i32,
    /// Whether higher-priority transitions may interrupt it.
    pub interruptible: bool,
}

impl TransitionDef {
    /// A transition `from → to` with `blend`, no conditions, no exit time, priority 0,
    /// interruptible.
    #[must_use]
    pub fn new(from: Option<usize>, to: usize, blend: Transition) -> Self {
        TransitionDef {
            from,
            to,
            conditions: Vec::new(),
            exit_time: None,
            blend,
            priority: 0,
            interruptible: true,
        }
    }

    /// The same transition with `condition` added.
    #[must_use]
    pub fn when(mut self, condition: Condition) -> Self {
        self.conditions.push(condition);
        self
    }

    /// The same transition with an exit time.
    #[must_use]
    pub fn exit_at(mut self, exit_time: f64) -> Self {
        self.exit_time = Some(exit_time);
        self
    }

    /// The same transition with `priority`.
    #[must_use]
    pub fn priority(mut self, priority: i32) -> Self {
        self.priority = priority;
        self
    }

    /// Completes within the update that starts it and may start the next at once.
    fn instant(&self) -> bool {
        self.blend.duration_secs == 0.0
            && self.exit_time.is_none()
            && !self
                .conditions
                .iter()
                .any(|c| matches!(c, Condition::Trigger(_)))
    }
}

/// The state machine of one animator layer.
#[derive(Clone, Debug, PartialEq)]
pub struct MachineDef {
    /// The machine's (layer's) name, for messages and outputs.
    pub name: String,
    /// The animator layer it drives.
    pub layer: usize,
    /// Its states.
    pub states: Vec<StateDef>,
    /// Its transitions (file order breaks priority ties, any-state ones first).
    pub transitions: Vec<TransitionDef>,
    /// The state it starts in.
    pub entry: usize,
}

/// A validated graph: parameters and machines, with each state's candidate transitions in
/// the order they are tried. Immutable; share it in an `Arc`.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphDef {
    params: Vec<ParamDef>,
    machines: Vec<MachineDef>,
    /// Per machine, per state: transition indices, highest priority first, any-state
    /// transitions before the state's own on ties, then in order given.
    candidates: Vec<Vec<Vec<u16>>>,
}

fn place_state(machine: usize, state: usize) -> Place {
    Place::State { machine, state }
}

fn place_transition(machine: usize, transition: usize) -> Place {
    Place::Transition {
        machine,
        transition,
    }
}

impl GraphDef {
    /// Checks `machines` against `rig`, `layer_count` (the animator's layers) and `params`:
    /// names unique, every index in range, motions and their blend parameters matching,
    /// parameters of the right type, every state reachable from its machine's entry, no
    /// cycle of instant transitions (zero duration, no exit time, no trigger) that could
    /// loop forever in one update.
    pub fn new(
        rig: &Rig,
        layer_count: usize,
        params: Vec<ParamDef>,
        machines: Vec<MachineDef>,
    ) -> Result<GraphDef, GraphError> {
        if params.len() > usize::from(u16::MAX) {
            return Err(GraphError::new(format!("{} parameters", params.len())));
        }
        for (i, p) in params.iter().enumerate() {
            if params[..i].iter().any(|q| q.name == p.name) {
                return Err(GraphError::at(
                    Place::Parameter(i),
                    format!("parameter '{}' is defined twice", p.name),
                ));
            }
            if !p.default.is_finite() {
                return Err(GraphError::at(
                    Place::Parameter(i),
                    format!(
                        "parameter '{}': default {} is not finite",
                        p.name, p.default
                    ),
                ));
            }
        }
        if machines.is_empty() {
            return Err(GraphError::new("a graph needs at least one layer".into()));
        }
        let mut candidates = Vec::with_capacity(machines.len());
        for (mi, m) in machines.iter().enumerate() {
            check_machine(rig, layer_count, &params, &machines, mi)?;
            candidates.push(order_candidates(m));
        }
        Ok(GraphDef {
            params,
            machines,
            candidates,
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &[ParamDef] {
        &self.params
    }

    /// The parameter called `name`.
    #[must_use]
    pub fn find_param(&self, name: &str) -> Option<ParamId> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .map(|i| ParamId(i as u16))
    }

    /// The machines, one per driven layer.
    #[must_use]
    pub fn machines(&self) -> &[MachineDef] {
        &self.machines
    }

    pub(crate) fn candidates(&self, machine: usize, state: usize) -> &[u16] {
        &self.candidates[machine][state]
    }
}

fn order_candidates(m: &MachineDef) -> Vec<Vec<u16>> {
    (0..m.states.len())
        .map(|s| {
            let mut list: Vec<u16> = (0..m.transitions.len() as u16)
                .filter(|&t| {
                    let t = &m.transitions[t as usize];
                    match t.from {
                        Some(f) => f == s,
                        None => t.to != s,
                    }
                })
                .collect();
            list.sort_by_key(|&t| {
                let t = &m.transitions[t as usize];
                (std::cmp::Reverse(t.priority), t.from.is_some())
            });
            list
        })
        .collect()
}

fn check_machine(
    rig: &Rig,
    layer_count: usize,
    params: &[ParamDef],
    machines: &[MachineDef],
    mi: usize,
) -> Result<(), GraphError> {
    let m = &machines[mi];
    let here = Place::Machine(mi);
    let name = &m.name;
    if m.layer >= layer_count {
        return Err(GraphError::at(
            here,
            format!("layer '{name}': animator layer {} does not exist", m.layer),
        ));
    }
    if let Some(other) = machines[..mi].iter().find(|o| o.layer == m.layer) {
        return Err(GraphError::at(
            here,
            format!(
                "layer '{name}': animator layer {} already has the machine of '{}'",
                m.layer, other.name
            ),
        ));
    }
    if m.states.is_empty() || m.states.len() > usize::from(u16::MAX) {
        return Err(GraphError::at(
            here,
            format!("layer '{name}': {} states", m.states.len()),
        ));
    }
    if m.transitions.len() > usize::from(u16::MAX) {
        return Err(GraphError::at(
            here,
            format!("layer '{name}': {} transitions", m.transitions.len()),
        ));
    }
    if m.entry >= m.states.len() {
        return Err(GraphError::at(
            here,
            format!("layer '{name}': entry state {} does not exist", m.entry),
        ));
    }
    let float_param = |p: ParamId| {
        params
            .get(p.0 as usize)
            .is_some_and(|d| d.kind == ParamKind::Float)
    };
    for (si, s) in m.states.iter().enumerate() {
        let at = place_state(mi, si);
        let bad =
            |what: String| GraphError::at(at, format!("layer '{name}' state '{}': {what}", s.name));
        if m.states[..si].iter().any(|o| o.name == s.name) {
            return Err(bad("defined twice".into()));
        }
        if s.motion.0 as usize >= rig.motion_count() {
            return Err(bad(format!("motion #{} does not exist", s.motion.0)));
        }
        s.play.validate().map_err(|e| bad(e.to_string()))?;
        if let Some(w) = s.layer_weight.filter(|w| !w.is_finite()) {
            return Err(bad(format!("layer weight {w} is not finite")));
        }
        let dims = rig.blend_space_dims(s.motion);
        let motion = rig.motion_name(s.motion);
        match s.drive {
            Drive::Fixed if dims > 0 => {
                return Err(bad(format!(
                    "'{motion}' is a {dims}D blend space and needs its parameter"
                )))
            }
            Drive::Space1D(_) if dims != 1 => {
                return Err(bad(format!("'{motion}' is not a 1D blend space")))
            }
            Drive::Space2D(..) if dims != 2 => {
                return Err(bad(format!("'{motion}' is not a 2D blend space")))
            }
            Drive::Space1D(p) if !float_param(p) => {
                return Err(bad(format!("parameter #{} is not a float", p.0)))
            }
            Drive::Space2D(p, q) if !(float_param(p) && float_param(q)) => {
                return Err(bad("the blend parameters must be floats".into()))
            }
            _ => {}
        }
    }
    let state_name = |i: usize| m.states[i].name.as_str();
    for (ti, t) in m.transitions.iter().enumerate() {
        let from = t
            .from
            .map_or("*", |f| m.states.get(f).map_or("?", |s| s.name.as_str()));
        let to = m.states.get(t.to).map_or("?", |s| s.name.as_str());
        let at = place_transition(mi, ti);
        let bad = |what: String| {
            GraphError::at(
                at,
                format!("layer '{name}' transition {from} -> {to}: {what}"),
            )
        };
        if t.from.is_some_and(|f| f >= m.states.len()) || t.to >= m.states.len() {
            return Err(bad("names a state that does not exist".into()));
        }
        for c in &t.conditions {
            let Some(p) = params.get(c.param().0 as usize) else {
                return Err(bad(format!("parameter #{} does not exist", c.param().0)));
            };
            if p.kind != c.kind() {
                return Err(bad(format!(
                    "parameter '{}' is a {:?}, the condition tests a {:?}",
                    p.name,
                    p.kind,
                    c.kind()
                )));
            }
            if let Condition::Float { value, .. } = c {
                if !value.is_finite() {
                    return Err(bad(format!("compares with {value}")));
                }
            }
        }
        if let Some(e) = t.exit_time {
            if !(e.is_finite() && e > 0.0) {
                return Err(bad(format!("exit time {e} must be finite and > 0")));
            }
        }
        t.blend.checked_secs().map_err(|e| bad(e.to_string()))?;
        if t.blend.mode == TransitionMode::Inertialize && t.blend.sync == SyncMode::Markers {
            return Err(bad(
                "marker sync is for cross-fades; inertialize with phase sync or none".into(),
            ));
        }
    }
    // Every state reachable from the entry.
    let mut reached = vec![false; m.states.len()];
    let mut stack = vec![m.entry];
    reached[m.entry] = true;
    while let Some(s) = stack.pop() {
        for t in &m.transitions {
            if t.from.is_none_or(|f| f == s) && !reached[t.to] {
                reached[t.to] = true;
                stack.push(t.to);
            }
        }
    }
    if let Some(s) = reached.iter().position(|r| !r) {
        return Err(GraphError::at(
            place_state(mi, s),
            format!(
                "layer '{name}' state '{}': unreachable from the entry state '{}'",
                state_name(s),
                state_name(m.entry)
            ),
        ));
    }
    // No cycle of instant transitions: depth-first search over instant edges.
    let n = m.states.len();
    let edges = |s: usize| {
        m.transitions
            .iter()
            .enumerate()
            .filter(move |(_, t)| t.instant() && t.from.map_or(t.to != s, |f| f == s))
    };
    // 0 unvisited, 1 on the stack, 2 done.
    let mut mark = vec![0u8; n];
    for root in 0..n {
        if mark[root] != 0 {
            continue;
        }
        let mut path: Vec<(usize, Vec<(usize, usize)>)> = Vec::new();
        mark[root] = 1;
        path.push((root, edges(root).map(|(i, t)| (i, t.to)).collect()));
        while let Some((_, pending)) = path.last_mut() {
            match pending.pop() {
                Some((ti, next)) if mark[next] == 1 => {
                    let cycle: Vec<&str> = path
                        .iter()
                        .map(|(s, _)| state_name(*s))
                        .skip_while(|s| *s != state_name(next))
                        .chain([state_name(next)])
                        .collect();
                    return Err(GraphError::at(
                        place_transition(mi, ti),
                        format!(
                            "layer '{name}': the zero-duration transitions {} form a cycle that could loop forever in one update (give one a duration, an exit time or a trigger)",
                            cycle.join(" -> ")
                        ),
                    ));
                }
                Some((_, next)) if mark[next] == 0 => {
                    mark[next] = 1;
                    path.push((next, edges(next).map(|(i, t)| (i, t.to)).collect()));
                }
                Some(_) => {}
                None => {
                    let (s, _) = path.pop().unwrap_or((root, Vec::new()));
                    mark[s] = 2;
                }
            }
        }
    }
    Ok(())
}
