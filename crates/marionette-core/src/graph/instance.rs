//! [`GraphInstance`]: one character's run of a [`GraphDef`] — parameter values, each
//! machine's state and transition in flight — driving an [`Animator`] through its
//! commands (`play`, `transition`, blend parameters).
//!
//! ## One update
//! [`GraphInstance::update`] advances the animator by `dt` in as few pieces as the
//! transitions need, at each instant `t` (from the step's start):
//! 1. transitions in flight whose duration has passed complete (their source exits);
//! 2. each machine fires its first ready transition (conditions hold; an exit time is
//!    met when the source's normalized time reached it since the last check, within
//!    1e-9 cycles), repeatedly while instant ones chain, at most
//!    [`super::MAX_TRANSITIONS_PER_UPDATE`];
//! 3. blend-space parameters are passed to the motions playing;
//! 4. the animator advances to the earliest of: the step's end, the end of a transition
//!    in flight, the predicted instant a ready exit-time transition's exit time is met.
//!
//! So a transition starts at the instant its condition became true (a parameter set
//! between updates: at the update's start) or its exit time was reached, whatever the
//! frame rate. A trigger set between updates happens at the next update's start: a
//! transition ready at that instant consumes it (one transition per trigger), and it is
//! cleared right after, so a state entered later in the same update (a window opening)
//! does not see an earlier press. Nothing here allocates after construction.

use std::sync::Arc;

use glam::Vec2;

use crate::animator::Animator;

use super::error::{GraphError, Place};
use super::machine::{Drive, GraphDef, MAX_TRANSITIONS_PER_UPDATE};
use super::params::{Condition, ParamId, ParamKind};

/// Most state events one update keeps (more are counted in
/// [`GraphInstance::events_dropped`]).
pub const MAX_STATE_EVENTS: usize = 32;

/// Normalized-time tolerance of exit times (cycles).
const EXIT_EPS: f64 = 1e-9;

/// Most pieces one update is split into.
const MAX_PIECES: usize = 64;

/// A state entered or left.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateEvent {
    /// The machine (index in [`GraphDef::machines`]).
    pub machine: u16,
    /// The state.
    pub state: u16,
    /// Entered (a transition to it started) or exited (the transition away from it
    /// completed or was interrupted).
    pub entered: bool,
    /// Character time, seconds.
    pub time_secs: f64,
}

/// What a machine shows: its state and the transition in flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MachineStatus {
    /// The state (during a transition: the one being left).
    pub state: usize,
    /// The transition in flight: target state and progress in `[0, 1)` (time since its
    /// start over its duration).
    pub transition: Option<(usize, f32)>,
}

#[derive(Clone, Copy, Debug)]
struct Flight {
    transition: u16,
    from: u16,
    start_secs: f64,
    duration_secs: f64,
}

#[derive(Clone, Copy, Debug)]
struct MachineRun {
    /// The state playing or being transitioned to.
    state: u16,
    flight: Option<Flight>,
    /// Normalized time of the state's motion at the last exit check (+ tolerance).
    exit_from: f64,
    fired: u16,
}

/// One character's graph state (see the module docs). `Send + Sync`; clone it to copy a
/// character's state.
#[derive(Clone, Debug)]
pub struct GraphInstance {
    def: Arc<GraphDef>,
    values: Vec<f32>,
    machines: Vec<MachineRun>,
    events: Vec<StateEvent>,
    dropped: usize,
}

impl GraphInstance {
    /// Starts every machine in its entry state on `animator` (a cut), parameters at their
    /// defaults. `animator` must be of the rig and layers `def` was checked against.
    pub fn new(def: Arc<GraphDef>, animator: &mut Animator) -> Result<GraphInstance, GraphError> {
        let values = def.params().iter().map(|p| p.default).collect();
        let mut g = GraphInstance {
            values,
            machines: Vec::with_capacity(def.machines().len()),
            events: Vec::with_capacity(MAX_STATE_EVENTS),
            dropped: 0,
            def: def.clone(),
        };
        let now = animator.time_secs();
        for (mi, m) in def.machines().iter().enumerate() {
            let s = &m.states[m.entry];
            let bad = |e: crate::AnimatorError| {
                GraphError::at(Place::Machine(mi), format!("layer '{}': {e}", m.name))
            };
            animator.play(m.layer, s.motion, &s.play).map_err(bad)?;
            if let Some(w) = s.layer_weight {
                animator.set_layer_weight(m.layer, w, 0.0).map_err(bad)?;
            }
            g.machines.push(MachineRun {
                state: m.entry as u16,
                flight: None,
                exit_from: animator.motion_cycles(m.layer),
                fired: 0,
            });
            g.push_event(mi, m.entry, true, now);
        }
        g.drive(animator);
        Ok(g)
    }

    /// The graph.
    #[must_use]
    pub fn def(&self) -> &Arc<GraphDef> {
        &self.def
    }

    fn param(&self, p: ParamId, kind: ParamKind) -> Result<usize, GraphError> {
        match self.def.params().get(p.0 as usize) {
            Some(d) if d.kind == kind => Ok(p.0 as usize),
            Some(d) => Err(GraphError::at(
                Place::Parameter(p.0 as usize),
                format!("parameter '{}' is a {:?}, not a {kind:?}", d.name, d.kind),
            )),
            None => Err(GraphError::new(format!(
                "parameter #{} does not exist",
                p.0
            ))),
        }
    }

    /// Hints the CPU to fetch this character's parameter values and machine states (a
    /// crowd loop calls it for the next character while updating this one, beside
    /// [`Animator::prefetch`]). Changes nothing.
    #[inline]
    pub fn prefetch(&self) {
        crate::animator::prefetch_bytes(self.values.as_ptr().cast(), 0);
        crate::animator::prefetch_bytes(self.machines.as_ptr().cast(), 0);
    }

    /// Sets a float parameter (finite).
    pub fn set_float(&mut self, p: ParamId, value: f32) -> Result<(), GraphError> {
        let i = self.param(p, ParamKind::Float)?;
        if !value.is_finite() {
            return Err(GraphError::at(
                Place::Parameter(i),
                format!(
                    "parameter '{}': {value} is not finite",
                    self.def.params()[i].name
                ),
            ));
        }
        self.values[i] = value;
        Ok(())
    }

    /// Sets a bool parameter.
    pub fn set_bool(&mut self, p: ParamId, value: bool) -> Result<(), GraphError> {
        let i = self.param(p, ParamKind::Bool)?;
        self.values[i] = if value { 1.0 } else { 0.0 };
        Ok(())
    }

    /// Sets a trigger: it happens at the next update's start, where the first ready
    /// transition that tests it consumes it; it is cleared right after either way.
    pub fn fire(&mut self, p: ParamId) -> Result<(), GraphError> {
        let i = self.param(p, ParamKind::Trigger)?;
        self.values[i] = 1.0;
        Ok(())
    }

    /// The value of a parameter (bools and triggers: 0 or 1).
    #[must_use]
    pub fn value(&self, p: ParamId) -> f32 {
        self.values.get(p.0 as usize).copied().unwrap_or(0.0)
    }

    /// What machine `machine` shows.
    #[must_use]
    pub fn status(&self, machine: usize, now_secs: f64) -> MachineStatus {
        let m = &self.machines[machine];
        match m.flight {
            Some(f) => MachineStatus {
                state: usize::from(f.from),
                transition: Some((
                    usize::from(m.state),
                    (((now_secs - f.start_secs) / f.duration_secs).clamp(0.0, 1.0)) as f32,
                )),
            },
            None => MachineStatus {
                state: usize::from(m.state),
                transition: None,
            },
        }
    }

    /// States entered and exited by the last update (in order).
    #[must_use]
    pub fn events(&self) -> &[StateEvent] {
        &self.events
    }

    /// Events of the last update beyond [`MAX_STATE_EVENTS`].
    #[must_use]
    pub fn events_dropped(&self) -> usize {
        self.dropped
    }

    fn push_event(&mut self, machine: usize, state: usize, entered: bool, time_secs: f64) {
        if self.events.len() < MAX_STATE_EVENTS {
            self.events.push(StateEvent {
                machine: machine as u16,
                state: state as u16,
                entered,
                time_secs,
            });
        } else {
            self.dropped += 1;
        }
    }

    /// Advances `animator` (of the rig and layers the graph was built for) by `dt_secs`
    /// (non-finite or negative: 0), firing transitions at their instants. Allocates
    /// nothing.
    pub fn update(&mut self, animator: &mut Animator, dt_secs: f64) {
        let dt = if dt_secs.is_finite() {
            dt_secs.max(0.0)
        } else {
            0.0
        };
        self.events.clear();
        self.dropped = 0;
        for m in &mut self.machines {
            m.fired = 0;
        }
        let start = animator.time_secs();
        let end = start + dt;
        let mut now = start;
        let mut first = true;
        for _ in 0..MAX_PIECES {
            self.settle(now);
            let fired = self.fire_ready(animator, now);
            if first {
                // Triggers happen at the update's start: later instants do not see them.
                self.clear_triggers();
            }
            if !first && now >= end {
                if fired {
                    // The pose after the last command, events and root motion kept.
                    animator.update_more(0.0);
                }
                break;
            }
            self.drive(animator);
            let next = self.next_instant(animator, now, end);
            if first {
                animator.update(next - now);
                first = false;
            } else {
                animator.update_more(next - now);
            }
            // The animator's own clock, so later pieces agree with it exactly.
            now = if next >= end {
                end
            } else {
                animator.time_secs()
            };
        }
    }

    fn clear_triggers(&mut self) {
        for (v, p) in self.values.iter_mut().zip(self.def.params()) {
            if p.kind == ParamKind::Trigger {
                *v = 0.0;
            }
        }
    }

    /// Completes the transitions in flight that have ended by `now`.
    fn settle(&mut self, now: f64) {
        for mi in 0..self.machines.len() {
            if let Some(f) = self.machines[mi].flight {
                if f.start_secs + f.duration_secs <= now + 1e-12 {
                    self.machines[mi].flight = None;
                    self.push_event(
                        mi,
                        usize::from(f.from),
                        false,
                        f.start_secs + f.duration_secs,
                    );
                }
            }
        }
    }

    /// Whether transition `ti` of machine `mi` is ready at normalized time `n`.
    fn ready(&self, mi: usize, ti: usize, n: f64) -> bool {
        let t = &self.def.machines()[mi].transitions[ti];
        if !t.conditions.iter().all(|c| c.holds(&self.values)) {
            return false;
        }
        match t.exit_time {
            None => true,
            Some(e) => next_exit(self.machines[mi].exit_from, e) <= n + EXIT_EPS,
        }
    }

    /// The transitions machine `mi` may fire now, in order (none while a transition that
    /// cannot be interrupted is in flight).
    fn allowed(&self, mi: usize, ti: u16) -> bool {
        let run = &self.machines[mi];
        let Some(f) = run.flight else {
            return true;
        };
        let transitions = &self.def.machines()[mi].transitions;
        let flying = &transitions[usize::from(f.transition)];
        flying.interruptible && transitions[usize::from(ti)].priority > flying.priority
    }

    /// Fires every machine's ready transitions at `now`; whether any fired.
    fn fire_ready(&mut self, animator: &mut Animator, now: f64) -> bool {
        let mut any = false;
        for mi in 0..self.machines.len() {
            loop {
                if usize::from(self.machines[mi].fired) >= MAX_TRANSITIONS_PER_UPDATE {
                    break;
                }
                let n = animator.motion_cycles(self.def.machines()[mi].layer);
                let state = usize::from(self.machines[mi].state);
                let chosen = self
                    .def
                    .candidates(mi, state)
                    .iter()
                    .copied()
                    .find(|&ti| self.allowed(mi, ti) && self.ready(mi, usize::from(ti), n));
                // Exit times up to `n` are used up, fired or not.
                self.machines[mi].exit_from = self.machines[mi].exit_from.max(n + EXIT_EPS);
                let Some(ti) = chosen else {
                    break;
                };
                self.start(animator, mi, usize::from(ti), now);
                any = true;
            }
        }
        any
    }

    fn start(&mut self, animator: &mut Animator, mi: usize, ti: usize, now: f64) {
        let def = self.def.clone();
        let m = &def.machines()[mi];
        let t = &m.transitions[ti];
        let to = &m.states[t.to];
        // Checked when the graph was built (an animator of another rig or fewer layers
        // refuses it, and the layer stays as it was).
        let _ = animator.transition(m.layer, to.motion, &to.play, &t.blend);
        if let Some(w) = to.layer_weight {
            // Checked finite when the graph was built; the range by the layer's mode.
            let _ = animator.set_layer_weight(m.layer, w, t.blend.duration_secs);
        }
        for c in &t.conditions {
            if let Condition::Trigger(p) = c {
                self.values[p.0 as usize] = 0.0;
            }
        }
        let run = self.machines[mi];
        if let Some(f) = run.flight {
            // Interrupted: the state it was leaving is gone now.
            self.push_event(mi, usize::from(f.from), false, now);
        }
        self.push_event(mi, t.to, true, now);
        let duration = t.blend.duration_secs;
        let flight = if duration > 0.0 {
            Some(Flight {
                transition: ti as u16,
                from: run.state,
                start_secs: now,
                duration_secs: duration,
            })
        } else {
            self.push_event(mi, usize::from(run.state), false, now);
            None
        };
        self.machines[mi] = MachineRun {
            state: t.to as u16,
            flight,
            exit_from: animator.motion_cycles(m.layer),
            fired: run.fired + 1,
        };
        self.drive_machine(animator, mi);
    }

    /// Passes blend-space parameters to the motions each machine's state plays.
    fn drive(&self, animator: &mut Animator) {
        for mi in 0..self.machines.len() {
            self.drive_machine(animator, mi);
        }
    }

    fn drive_machine(&self, animator: &mut Animator, mi: usize) {
        let m = &self.def.machines()[mi];
        let state = &m.states[usize::from(self.machines[mi].state)];
        let v = |p: ParamId| self.values[p.0 as usize];
        // Parameters are finite (checked when set) and the motion is the space (checked
        // when the graph was built).
        let _ = match state.drive {
            Drive::Fixed => Ok(()),
            Drive::Space1D(p) => animator.set_blend_parameter(m.layer, v(p)),
            Drive::Space2D(p, q) => {
                animator.set_blend_parameters_2d(m.layer, Vec2::new(v(p), v(q)))
            }
        };
    }

    /// The earliest instant in `(now, end]` where something must happen.
    fn next_instant(&self, animator: &Animator, now: f64, end: f64) -> f64 {
        let mut next = end;
        for (mi, m) in self.def.machines().iter().enumerate() {
            let run = &self.machines[mi];
            if let Some(f) = run.flight {
                next = next.min(f.start_secs + f.duration_secs);
            }
            if usize::from(run.fired) >= MAX_TRANSITIONS_PER_UPDATE {
                continue;
            }
            let n = animator.motion_cycles(m.layer);
            let speed = animator.motion_cycles_per_sec(m.layer);
            if speed <= 0.0 {
                continue;
            }
            for &ti in self.def.candidates(mi, usize::from(run.state)) {
                let t = &m.transitions[usize::from(ti)];
                let Some(e) = t.exit_time else {
                    continue;
                };
                if !self.allowed(mi, ti) || !t.conditions.iter().all(|c| c.holds(&self.values)) {
                    continue;
                }
                let at = next_exit(run.exit_from, e);
                if at.is_finite() {
                    next = next.min(now + (at - n).max(0.0) / speed);
                }
            }
        }
        next.max(now)
    }
}

/// The first normalized time after `from` at which exit time `e` is met: `k + e` for
/// `e < 1` (every cycle), `e` itself from 1 on (once; infinity when passed).
fn next_exit(from: f64, e: f64) -> f64 {
    if e >= 1.0 {
        if from < e {
            e
        } else {
            f64::INFINITY
        }
    } else {
        ((from - e).floor() + 1.0).max(0.0) + e
    }
}

#[cfg(test)]
mod tests {
    use super::next_exit;

    #[test]
    fn exit_points() {
        assert_eq!(next_exit(0.0, 0.5), 0.5);
        assert_eq!(next_exit(0.5, 0.5), 1.5);
        assert_eq!(next_exit(0.7, 0.5), 1.5);
        assert_eq!(next_exit(0.0, 1.0), 1.0);
        assert_eq!(next_exit(1.0, 1.0), f64::INFINITY);
        assert_eq!(next_exit(0.2, 2.5), 2.5);
    }
}
