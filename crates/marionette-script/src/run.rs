//! [`GraphRun`]: a character's animator and graph instance, with its inputs applied at
//! their exact times, movable to any time (forward by updating, backward by starting
//! again).

use marionette_core::animator::Animator;
use marionette_core::graph::{GraphInstance, MachineStatus, ParamId};
use marionette_core::AnimatorError;

use crate::graph::CharacterGraph;
use crate::inputs::{InputValue, Inputs};

/// Longest update a run makes, seconds: each update fires at most 64 transitions at their
/// instants, so a machine that changes state many times a second still gets them all.
const MAX_STEP_SECS: f64 = 0.25;

/// Furthest a run plays, seconds (10 million updates at most).
pub const MAX_RUN_SECS: f64 = 2.5e6;

/// One character playing a graph under scripted inputs.
pub struct GraphRun {
    graph: CharacterGraph,
    inputs: Inputs,
    animator: Animator,
    instance: GraphInstance,
    next_input: usize,
    /// Inputs were applied since the last update.
    pending: bool,
    /// Floats moving linearly: (parameter, from, to, start, end seconds).
    ramps: Vec<(ParamId, f32, f32, f64, f64)>,
    /// Step of one update while floats ramp, seconds (frames of a game).
    max_step_secs: f64,
}

impl GraphRun {
    /// The character at time 0, in every machine's entry state.
    pub fn new(graph: CharacterGraph, inputs: Inputs) -> Result<GraphRun, String> {
        let (animator, instance) = Self::fresh(&graph)?;
        Ok(GraphRun {
            graph,
            inputs,
            animator,
            instance,
            next_input: 0,
            pending: false,
            ramps: Vec::new(),
            max_step_secs: 1.0 / 60.0,
        })
    }

    fn fresh(graph: &CharacterGraph) -> Result<(Animator, GraphInstance), String> {
        let mut animator = Animator::new(graph.rig.clone(), &graph.layers)
            .map_err(|e: AnimatorError| e.to_string())?;
        let mut instance =
            GraphInstance::new(graph.def.clone(), &mut animator).map_err(|e| e.to_string())?;
        // The pose with the entry states' blend parameters applied.
        instance.update(&mut animator, 0.0);
        Ok((animator, instance))
    }

    /// The graph.
    #[must_use]
    pub fn graph(&self) -> &CharacterGraph {
        &self.graph
    }

    /// The inputs.
    #[must_use]
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }

    /// The animator (its pose is the one at [`GraphRun::time_secs`]).
    #[must_use]
    pub fn animator(&self) -> &Animator {
        &self.animator
    }

    /// The graph instance.
    #[must_use]
    pub fn instance(&self) -> &GraphInstance {
        &self.instance
    }

    /// The current time, seconds.
    #[must_use]
    pub fn time_secs(&self) -> f64 {
        self.animator.time_secs()
    }

    /// What each machine shows now.
    pub fn statuses(&self) -> impl Iterator<Item = MachineStatus> + '_ {
        let now = self.time_secs();
        (0..self.graph.def.machines().len()).map(move |m| self.instance.status(m, now))
    }

    /// Sets the ramped floats to their values at `now`, dropping finished ramps.
    fn apply_ramps(&mut self, now: f64) {
        for &(p, from, to, t0, t1) in &self.ramps {
            let x = ((now - t0) / (t1 - t0)).clamp(0.0, 1.0) as f32;
            // Finite values of a float parameter (checked when the inputs were read).
            let _ = self.instance.set_float(p, from + (to - from) * x);
        }
        self.ramps.retain(|r| now < r.4);
    }

    fn step_to(&mut self, t: f64) {
        while self.animator.time_secs() < t {
            let now = self.animator.time_secs();
            self.apply_ramps(now);
            // The graph fires transitions at their instants, so the step only matters
            // while floats ramp (frames of `max_step_secs`, at most 1,024 per ramp) and
            // is at most `MAX_STEP_SECS`.
            let ramp_step = self
                .ramps
                .iter()
                .map(|r| self.max_step_secs.max((r.4 - r.3) / 1024.0).min(r.4 - now))
                .fold(f64::INFINITY, f64::min);
            let dt = (t - now).min(ramp_step).min(MAX_STEP_SECS);
            let before = self.animator.time_secs();
            self.instance.update(&mut self.animator, dt);
            self.pending = false;
            if self.animator.time_secs() <= before {
                break;
            }
        }
    }

    /// Moves to `secs` (finite): inputs at or before it are applied at their times.
    pub fn seek(&mut self, secs: f64) -> Result<(), String> {
        if !(secs.is_finite() && secs <= MAX_RUN_SECS) {
            return Err(format!(
                "time {secs} s: a graph run plays up to {MAX_RUN_SECS} s"
            ));
        }
        if secs < self.time_secs() {
            let (a, g) = Self::fresh(&self.graph)?;
            self.animator = a;
            self.instance = g;
            self.next_input = 0;
            self.pending = false;
            self.ramps.clear();
        }
        while let Some(entry) = self.inputs.entries.get(self.next_input) {
            if entry.time_secs > secs {
                break;
            }
            let at = entry.time_secs;
            self.step_to(at);
            let entry = &self.inputs.entries[self.next_input];
            let over = entry.over_secs;
            for &(p, v) in &entry.changes {
                let r = match v {
                    InputValue::Float(x) if over > 0.0 => {
                        self.ramps.retain(|r| r.0 != p);
                        self.ramps
                            .push((p, self.instance.value(p), x, at, at + over));
                        Ok(())
                    }
                    InputValue::Float(x) => {
                        self.ramps.retain(|r| r.0 != p);
                        self.instance.set_float(p, x)
                    }
                    InputValue::Bool(b) => self.instance.set_bool(p, b),
                    InputValue::Fire => self.instance.fire(p),
                };
                r.map_err(|e| e.to_string())?;
            }
            self.pending = true;
            self.next_input += 1;
        }
        self.step_to(secs);
        if self.pending {
            // Inputs at exactly `secs` take effect at `secs`.
            self.instance.update(&mut self.animator, 0.0);
            self.pending = false;
        }
        Ok(())
    }
}
