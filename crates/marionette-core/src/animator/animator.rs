//! [`Animator`]: one per character; the game ticks it once a frame and reads its pose.

use std::sync::Arc;

use glam::{Mat4, Vec4};

use crate::soa::{
    additive_soa, affine_palette_kernel, from_soa, lerp_weights, override_soa, soa_local_to_model,
    SoaTransform,
};
use crate::time::MasterClock;
use crate::transform::Transform;

use super::error::{finite, AnimatorError};
use super::events::{AnimatorEvent, EventSink};
use super::ik_step::IkStep;
use super::inertial::VELOCITY_PROBE_SECS;
use super::layer::{
    prefetch_lines, with_scratch, Layer, LayerMode, LayerSpec, LayerState, Scratch, Transition,
    TransitionMode,
};
use super::motion::Play;
use super::rig::{MotionId, MotionKind, Rig};
use super::root_motion::{lerp_motion, RootMotion, RootMotionAccum};

/// A skinning matrix as three rows of an affine 3×4 matrix (`row · (x, y, z, 1)`), the
/// layout a vertex shader reads from a storage or uniform buffer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct AffineRows(pub [Vec4; 3]);

impl AffineRows {
    /// The rows of `m` (its last row is taken to be `0 0 0 1`).
    #[must_use]
    pub fn from_mat4(m: &Mat4) -> Self {
        AffineRows([m.row(0), m.row(1), m.row(2)])
    }
}

/// The bytes of a palette of [`AffineRows`] (48 bytes each, native-endian `f32`s), ready to
/// upload.
#[must_use]
pub fn affine_rows_bytes(rows: &[AffineRows]) -> &[u8] {
    // SAFETY: `AffineRows` is `repr(C)` of twelve `f32`s with no padding; any byte
    // pattern of initialized floats is a valid `u8` slice of the same length.
    unsafe { std::slice::from_raw_parts(rows.as_ptr().cast::<u8>(), std::mem::size_of_val(rows)) }
}

/// Which per-joint outputs an animator keeps besides its palettes and morph weights.
/// A crowd that only renders needs neither (its characters then keep ~1 KB of state and
/// their palettes, and the intermediate poses stay in the updating thread's cache).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outputs {
    /// [`Animator::local_pose`] / [`Animator::local_pose_soa`].
    pub local_pose: bool,
    /// [`Animator::model_matrices`].
    pub model_matrices: bool,
}

impl Default for Outputs {
    /// Everything.
    fn default() -> Self {
        Outputs {
            local_pose: true,
            model_matrices: true,
        }
    }
}

impl Outputs {
    /// Palettes and morph weights only.
    pub const PALETTES: Outputs = Outputs {
        local_pose: false,
        model_matrices: false,
    };
}

/// One character's animation state and outputs. Build it once (this allocates every buffer
/// it will use); [`Animator::update`] allocates nothing and cannot fail.
///
/// Layers are fixed at construction (layer 0 at the bottom). Each plays motions — clips,
/// blends, blend spaces ([`Rig`]) — started with [`Animator::play`] or
/// [`Animator::transition`]; everything given to them is checked there. A clone is an
/// independent copy of the character's state (it shares the rig).
#[derive(Clone)]
pub struct Animator {
    rig: Arc<Rig>,
    spawn_secs: f64,
    time_secs: f64,
    layers: Vec<Layer>,
    outputs: Outputs,
    /// Poses measured at an inertialized transition's start (sized on the first one).
    probes: [Vec<SoaTransform>; 6],
    local: Vec<SoaTransform>,
    model: Vec<Mat4>,
    palettes: Vec<Vec<Mat4>>,
    weights: Vec<f32>,
    events: EventSink,
    root_delta: RootMotion,
    root_total: RootMotionAccum,
    /// Root motion since the last [`Animator::update`] (composed by [`Animator::update_more`]).
    frame_root: RootMotion,
    /// IK jobs run after the layers (none by default).
    ik: Option<Box<IkStep>>,
}

/// A step as the animator takes it: negative and non-finite steps are steps of 0.
fn step_secs(dt_secs: f64) -> f64 {
    if dt_secs.is_finite() {
        dt_secs.max(0.0)
    } else {
        0.0
    }
}

impl Animator {
    /// An animator of `rig` with `layers` (at least one), at character time 0, keeping
    /// every output.
    pub fn new(rig: Arc<Rig>, layers: &[LayerSpec]) -> Result<Animator, AnimatorError> {
        Self::with_outputs(rig, layers, Outputs::default())
    }

    /// As [`Animator::new`], keeping only `outputs` (palettes and morph weights always).
    pub fn with_outputs(
        rig: Arc<Rig>,
        layers: &[LayerSpec],
        outputs: Outputs,
    ) -> Result<Animator, AnimatorError> {
        if layers.is_empty() {
            return Err(AnimatorError::Invalid(
                "an animator needs at least one layer".into(),
            ));
        }
        if layers.len() > usize::from(u16::MAX) {
            return Err(AnimatorError::Invalid(format!("{} layers", layers.len())));
        }
        let layers = layers
            .iter()
            .map(|spec| Layer::new(&rig, spec))
            .collect::<Result<Vec<_>, _>>()?;
        let model = &rig.model;
        let mut a = Animator {
            spawn_secs: 0.0,
            time_secs: 0.0,
            layers,
            outputs,
            probes: Default::default(),
            local: if outputs.local_pose {
                rig.rest.clone()
            } else {
                Vec::new()
            },
            model: if outputs.model_matrices {
                vec![Mat4::IDENTITY; model.skeleton.joint_count()]
            } else {
                Vec::new()
            },
            palettes: model
                .skins
                .iter()
                .map(|s| vec![Mat4::IDENTITY; s.joints.len()])
                .collect(),
            weights: model.rest_weights().to_vec(),
            events: EventSink::new(),
            root_delta: RootMotion::IDENTITY,
            root_total: RootMotionAccum::default(),
            frame_root: RootMotion::IDENTITY,
            ik: None,
            rig,
        };
        a.refresh();
        Ok(a)
    }

    /// An animator with one full-body layer, `"base"`.
    pub fn with_base_layer(rig: Arc<Rig>) -> Result<Animator, AnimatorError> {
        Self::new(rig, &[LayerSpec::base("base")])
    }

    /// Places the character's spawn on `master`'s timeline: [`Animator::update_to`] then
    /// takes global times of that clock.
    pub fn spawned_at(mut self, master: &MasterClock) -> Self {
        self.spawn_secs = master.now_secs() - self.time_secs;
        self
    }

    /// Places the character's spawn at global time `global_secs` (see
    /// [`Animator::spawned_at`]).
    pub fn spawned_at_secs(mut self, global_secs: f64) -> Self {
        self.spawn_secs = global_secs - self.time_secs;
        self
    }

    /// The current global time: spawn + character time.
    #[must_use]
    pub fn global_secs(&self) -> f64 {
        self.spawn_secs + self.time_secs
    }

    /// The shared rig.
    #[must_use]
    pub fn rig(&self) -> &Arc<Rig> {
        &self.rig
    }

    /// Character time since spawn, seconds.
    #[must_use]
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    fn layer_index(&self, layer: usize) -> Result<usize, AnimatorError> {
        if layer < self.layers.len() {
            Ok(layer)
        } else {
            Err(AnimatorError::UnknownLayer(layer))
        }
    }

    /// Index of the layer called `name`.
    #[must_use]
    pub fn find_layer(&self, name: &str) -> Option<usize> {
        self.layers.iter().position(|l| l.name == name)
    }

    /// Cuts layer `layer` to `motion` (no transition).
    pub fn play(
        &mut self,
        layer: usize,
        motion: MotionId,
        play: &Play,
    ) -> Result<(), AnimatorError> {
        let l = self.layer_index(layer)?;
        self.layers[l].inertial.active = false;
        let (rig, layer) = (&self.rig, &mut self.layers[l]);
        with_scratch(rig, |s| layer.cut_to(rig, motion, play, None, s))?;
        self.refresh();
        Ok(())
    }

    /// Starts a transition of `layer` to `motion`: a cross-fade (optionally phase- or
    /// marker-synced) or an inertialization. A transition started while another is in
    /// flight takes the current output as its source, so nothing jumps.
    pub fn transition(
        &mut self,
        layer: usize,
        motion: MotionId,
        play: &Play,
        transition: &Transition,
    ) -> Result<(), AnimatorError> {
        let l = self.layer_index(layer)?;
        match transition.mode {
            TransitionMode::CrossFade => {
                let now = self.time_secs;
                let (rig, layer) = (&self.rig, &mut self.layers[l]);
                with_scratch(rig, |s| {
                    layer.cross_fade(rig, now, motion, play, transition, s)
                })?
            }
            TransitionMode::Inertialize => self.inertialize(l, motion, play, transition)?,
        }
        self.refresh();
        Ok(())
    }

    /// A cross-fade of `secs` with `sync` (linear), looping the target at rate 1.
    pub fn cross_fade(
        &mut self,
        layer: usize,
        motion: MotionId,
        secs: f64,
        sync: super::SyncMode,
    ) -> Result<(), AnimatorError> {
        self.transition(
            layer,
            motion,
            &Play::default(),
            &Transition::cross_fade(secs).synced(sync),
        )
    }

    fn inertialize(
        &mut self,
        l: usize,
        motion: MotionId,
        play: &Play,
        transition: &Transition,
    ) -> Result<(), AnimatorError> {
        let secs = transition.checked_secs()?;
        play.validate()?;
        let rig = &self.rig;
        let now = self.time_secs;
        let h = VELOCITY_PROBE_SECS;
        for p in &mut self.probes {
            p.resize(rig.rest.len(), SoaTransform::IDENTITY);
        }
        let [s0, s1, s2, t0, t1, t2] = &mut self.probes;
        let layer = &mut self.layers[l];
        let phase = match transition.sync {
            super::SyncMode::None => None,
            super::SyncMode::Phase => layer.strongest_ratio(),
            super::SyncMode::Markers => {
                return Err(AnimatorError::Invalid(
                    "marker sync is for cross-fades; inertialize with phase sync or none".into(),
                ))
            }
        };
        with_scratch(rig, |s| {
            layer.evaluate_ahead(rig, now, -h, true, s, s0);
            layer.evaluate_ahead(rig, now, 0.0, true, s, s1);
            layer.evaluate_ahead(rig, now, h, true, s, s2);
            layer.cut_to(rig, motion, play, phase, s)?;
            layer.evaluate_ahead(rig, now, 0.0, false, s, t0);
            layer.evaluate_ahead(rig, now, h, false, s, t1);
            layer.evaluate_ahead(rig, now, 2.0 * h, false, s, t2);
            Ok::<(), AnimatorError>(())
        })?;
        layer
            .inertial
            .start(now, secs as f32, [s0, s1, s2], [t0, t1, t2]);
        Ok(())
    }

    /// Sets the rate of the motion `layer` is transitioning to or playing (negative plays
    /// in reverse, from where it is).
    pub fn set_rate(&mut self, layer: usize, rate: f64) -> Result<(), AnimatorError> {
        let l = self.layer_index(layer)?;
        self.layers[l].set_rate(rate)
    }

    /// Moves `layer`'s weight to `weight` over `fade_secs` (0: at once).
    pub fn set_layer_weight(
        &mut self,
        layer: usize,
        weight: f32,
        fade_secs: f64,
    ) -> Result<(), AnimatorError> {
        let l = self.layer_index(layer)?;
        let now = self.time_secs;
        self.layers[l].set_weight(now, weight, fade_secs)?;
        self.refresh();
        Ok(())
    }

    /// Sets the weights of the blend `layer` plays (one per clip of the blend).
    pub fn set_blend_weights(
        &mut self,
        layer: usize,
        weights: &[f32],
    ) -> Result<(), AnimatorError> {
        let l = self.layer_index(layer)?;
        self.layers[l].set_blend_weights(weights)
    }

    /// Sets the parameter of the blend space `layer` plays.
    pub fn set_blend_parameter(
        &mut self,
        layer: usize,
        parameter: f32,
    ) -> Result<(), AnimatorError> {
        let l = self.layer_index(layer)?;
        self.layers[l].set_blend_parameter(&self.rig, parameter)
    }

    /// What `layer` plays and the transition in flight.
    pub fn layer_state(&self, layer: usize) -> Result<LayerState, AnimatorError> {
        Ok(self.layers[self.layer_index(layer)?].state())
    }

    /// Number of layers.
    #[must_use]
    pub fn layer_count(&self) -> usize {
        self.layers.len()
    }

    /// Hints the CPU to fetch the fields of this animator's layers (reads only the
    /// animator itself). With [`Animator::prefetch_motions`] one character later, a crowd
    /// loop hides the misses of characters that live apart on the heap: at character `i`,
    /// `prefetch` character `i + 2` and `prefetch_motions` character `i + 1`. Changes
    /// nothing.
    #[inline]
    pub fn prefetch(&self) {
        prefetch_lines(self.layers.as_ptr().cast(), 0);
        for layer in &self.layers {
            layer.prefetch();
        }
    }

    /// Hints the CPU to fetch the motions the layers play (reads the layers' fields, see
    /// [`Animator::prefetch`]). Changes nothing.
    #[inline]
    pub fn prefetch_motions(&self) {
        for layer in &self.layers {
            layer.prefetch_motions();
        }
    }

    /// Advances by `dt_secs` (game time; non-finite or negative steps count as 0) and
    /// computes the outputs. Allocates nothing.
    pub fn update(&mut self, dt_secs: f64) {
        self.events.clear();
        self.step(step_secs(dt_secs));
        self.frame_root = self.root_delta;
    }

    /// Continues the last [`Animator::update`] by `dt_secs` more: the events crossed are
    /// added to that update's, and [`Animator::root_motion_delta`] reports the motion since
    /// its start. For one frame's update split at an instant where a command must land (a
    /// state machine's exit time), so the result does not depend on where the frame ends.
    /// Allocates nothing.
    pub fn update_more(&mut self, dt_secs: f64) {
        self.step(step_secs(dt_secs));
        self.root_delta = self.frame_root.then(&self.root_delta);
        self.frame_root = self.root_delta;
    }

    fn step(&mut self, dt: f64) {
        let (t0, t1) = (self.time_secs, self.time_secs + dt);
        for (i, layer) in self.layers.iter_mut().enumerate() {
            layer.advance(&self.rig, i, t0, t1, &mut self.events);
        }
        self.time_secs = t1;
        self.evaluate();
        if self.rig.root_motion.is_some() {
            self.root_total.apply(&self.root_delta);
        }
    }

    /// Cycles the motion `layer` plays (or transitions to) has travelled: its first clip's
    /// progress over its duration (0 at the start of the clip, 1.5 half-way through its
    /// second pass; reverse play counts up too). 0 when the layer plays nothing.
    #[must_use]
    pub fn motion_cycles(&self, layer: usize) -> f64 {
        let Some(state) = self.layers.get(layer).and_then(|l| l.target_state()) else {
            return 0.0;
        };
        let m = &state.members[0];
        let d = m.playback.duration_secs();
        if d > 0.0 {
            m.progress_secs / d
        } else {
            0.0
        }
    }

    /// Cycles per second of the motion `layer` plays (or transitions to) on its own clock
    /// (0 when it holds or the layer plays nothing).
    #[must_use]
    pub fn motion_cycles_per_sec(&self, layer: usize) -> f64 {
        let Some(state) = self.layers.get(layer).and_then(|l| l.target_state()) else {
            return 0.0;
        };
        let c = state.cycle_secs(&self.rig);
        if c.is_finite() && c > 0.0 {
            1.0 / c
        } else {
            0.0
        }
    }

    /// Sets the parameter of the 2D blend space `layer` plays (see
    /// [`Rig::add_blend_space_2d`]).
    pub fn set_blend_parameters_2d(
        &mut self,
        layer: usize,
        parameter: glam::Vec2,
    ) -> Result<(), AnimatorError> {
        let l = self.layer_index(layer)?;
        finite("blend parameter x", f64::from(parameter.x))?;
        finite("blend parameter y", f64::from(parameter.y))?;
        let rig = &self.rig;
        let state = self.layers[l]
            .target_state_mut()
            .ok_or_else(|| AnimatorError::Invalid("the layer plays nothing".into()))?;
        let MotionKind::Space2D(space) = &rig.motions[state.motion.0 as usize].kind else {
            return Err(AnimatorError::Invalid(format!(
                "'{}' is not a 2D blend space",
                rig.motion_name(state.motion)
            )));
        };
        let mut weights = [0.0f32; super::MAX_MEMBERS];
        space.weights(parameter, &mut weights);
        // Members follow the space's points in order.
        for (m, &w) in state.members_mut().iter_mut().zip(&weights) {
            m.weight = w;
        }
        Ok(())
    }

    /// Advances to global time `global_secs` of the master clock the character was spawned
    /// on (times before the current one are a step of 0).
    pub fn update_to(&mut self, global_secs: f64) {
        self.update(global_secs - self.spawn_secs - self.time_secs);
    }

    /// Recomputes the outputs at the current time after a command, without advancing
    /// (root motion is measured between updates: a refresh reports none).
    fn refresh(&mut self) {
        self.evaluate();
        self.root_delta = RootMotion::IDENTITY;
    }

    /// Evaluates every layer at the current time and composes them: local pose, morph
    /// weights, root motion; then model matrices and palettes.
    fn evaluate(&mut self) {
        // Not `self.rig.clone()`: every character's update would then write the rig's
        // shared reference count, a cache line that threads updating a crowd contend for.
        // SAFETY: the rig lives in its own allocation, kept alive by `self.rig`, which
        // `evaluate_with` never replaces; `&mut self` there reaches the `Arc` pointer, not
        // the `Rig` behind it, so the shared borrow aliases nothing it writes.
        let rig: &Rig = unsafe { &*Arc::as_ptr(&self.rig) };
        with_scratch(rig, |s| self.evaluate_with(rig, s));
    }

    fn evaluate_with(&mut self, rig: &Rig, s: &mut Scratch) {
        let t = self.time_secs;
        // The kept outputs, or the thread's scratch (moved out and back: no copy).
        let mut local = std::mem::take(if self.outputs.local_pose {
            &mut self.local
        } else {
            &mut s.local
        });
        let mut model_mats = std::mem::take(if self.outputs.model_matrices {
            &mut self.model
        } else {
            &mut s.model
        });
        // A full-weight unmasked bottom layer replaces the rest pose entirely.
        let covered = self.layers.first().is_some_and(|l| {
            l.mode == LayerMode::Override && l.weight_now == 1.0 && l.mask.is_none()
        });
        if !covered {
            local.copy_from_slice(&rig.rest);
            self.weights.copy_from_slice(rig.model.rest_weights());
        }
        let mut root = RootMotion::IDENTITY;
        let mut root_weight = 0.0f32;
        for layer in &mut self.layers {
            let w = layer.weight_now;
            if w == 0.0 {
                // Not sampled: its root motion restarts from its next sample.
                layer.skip();
                continue;
            }
            layer.evaluate(rig, t, s);
            let mask = layer.mask.as_deref();
            match layer.mode {
                LayerMode::Override => {
                    override_soa(&mut local, &s.layer_pose, w, mask);
                    lerp_weights(&mut self.weights, &s.layer_weights, w);
                    if layer.root_weight > 0.0 {
                        let wr = w * layer.mask_root;
                        root = if root_weight == 0.0 {
                            layer.root_delta
                        } else {
                            lerp_motion(&root, &layer.root_delta, wr)
                        };
                        root_weight = root_weight.max(wr);
                    }
                }
                LayerMode::Additive => {
                    let (reference, ref_weights) = match layer.reference_clip {
                        Some(c) => {
                            let clip = &rig.clips[c as usize];
                            (&clip.first_pose, &clip.first_weights)
                        }
                        None => (&s.reference, &s.ref_weights),
                    };
                    additive_soa(&mut local, &s.layer_pose, reference, w, mask);
                    for ((o, &x), &r) in self
                        .weights
                        .iter_mut()
                        .zip(&s.layer_weights)
                        .zip(ref_weights)
                    {
                        *o += w * (x - r);
                    }
                }
            }
        }
        self.root_delta = root;
        let model = &rig.model;
        soa_local_to_model(
            model.skeleton.parents(),
            &local,
            Mat4::IDENTITY,
            &mut model_mats,
        );
        if let Some(ik) = self.ik.as_deref_mut() {
            ik.apply_soa(&mut local, &mut model_mats);
        }
        // Palette-only animators (crowds) write their palettes with streaming stores: read
        // by a renderer later, they need not displace this thread's cache.
        let stream = self.outputs == Outputs::PALETTES;
        for ((skin, palette), &affine) in model
            .skins
            .iter()
            .zip(&mut self.palettes)
            .zip(&rig.affine_skins)
        {
            if affine && stream {
                let staged = &mut s.palette[..palette.len()];
                affine_palette_kernel(&skin.joints, &skin.inverse_bind, &model_mats, staged);
                crate::soa::simd::stream_copy(palette, staged);
            } else if affine {
                affine_palette_kernel(&skin.joints, &skin.inverse_bind, &model_mats, palette);
            } else {
                for ((o, &j), ibm) in palette.iter_mut().zip(&skin.joints).zip(&skin.inverse_bind) {
                    *o = model_mats[j as usize] * *ibm;
                }
            }
        }
        if stream {
            crate::soa::simd::store_fence();
        }
        if self.outputs.local_pose {
            self.local = local;
        } else {
            s.local = local;
        }
        if self.outputs.model_matrices {
            self.model = model_mats;
        } else {
            s.model = model_mats;
        }
    }

    /// Runs `step`'s IK jobs on every update from now on, after the layers and before
    /// model matrices and palettes are final (replaces any earlier step); the outputs are
    /// recomputed at once. The jobs must be built on this rig's skeleton.
    pub fn set_ik(&mut self, step: IkStep) -> Result<(), AnimatorError> {
        if step.parents() != self.rig.model.skeleton.parents() {
            return Err(AnimatorError::Invalid(
                "the IK step was built for another skeleton".into(),
            ));
        }
        self.ik = Some(Box::new(step));
        self.refresh();
        Ok(())
    }

    /// The IK step, if any.
    #[must_use]
    pub fn ik(&self) -> Option<&IkStep> {
        self.ik.as_deref()
    }

    /// The IK step, to set goals ([`IkStep::set_goal`]); they apply from the next update.
    pub fn ik_mut(&mut self) -> Option<&mut IkStep> {
        self.ik.as_deref_mut()
    }

    /// The local pose (SoA: four joints per element; see [`crate::soa`]); empty unless
    /// kept ([`Outputs::local_pose`]).
    #[must_use]
    pub fn local_pose_soa(&self) -> &[SoaTransform] {
        &self.local
    }

    /// The local pose, one transform per joint, into `out` (at least one per joint);
    /// nothing unless kept ([`Outputs::local_pose`]).
    pub fn local_pose(&self, out: &mut [Transform]) {
        let n = self.model.len().min(out.len());
        from_soa(&self.local, &mut out[..n]);
    }

    /// Model-space matrix of every joint (attach a weapon, aim a camera); empty unless
    /// kept ([`Outputs::model_matrices`]).
    #[must_use]
    pub fn model_matrices(&self) -> &[Mat4] {
        &self.model
    }

    /// Skinning palette of skin `skin` (one matrix per skin joint).
    #[must_use]
    pub fn palette(&self, skin: usize) -> &[Mat4] {
        &self.palettes[skin]
    }

    /// Every skin's palette.
    #[must_use]
    pub fn palettes(&self) -> &[Vec<Mat4>] {
        &self.palettes
    }

    /// Skin `skin`'s palette as GPU rows into `out` (see [`affine_rows_bytes`]).
    pub fn palette_rows(&self, skin: usize, out: &mut [AffineRows]) {
        for (o, m) in out.iter_mut().zip(&self.palettes[skin]) {
            *o = AffineRows::from_mat4(m);
        }
    }

    /// Morph weights, laid out by the model's morph slots.
    #[must_use]
    pub fn morph_weights(&self) -> &[f32] {
        &self.weights
    }

    /// Events crossed by the last update, in the order crossed per layer and clip.
    #[must_use]
    pub fn events(&self) -> &[AnimatorEvent] {
        &self.events.events
    }

    /// Events the last update crossed beyond [`super::MAX_EVENTS_PER_UPDATE`].
    #[must_use]
    pub fn events_dropped(&self) -> usize {
        self.events.dropped
    }

    /// The name of an event.
    #[must_use]
    pub fn event_name(&self, event: &AnimatorEvent) -> &str {
        &self.rig.events(event.clip as usize)[event.event as usize].name
    }

    /// The character motion of the last update, in the character's frame at its start
    /// (identity without root motion): apply it as `C ← C · Δ`.
    #[must_use]
    pub fn root_motion_delta(&self) -> RootMotion {
        self.root_delta
    }

    /// Every update's root motion composed since the animator was made (or
    /// [`Animator::reset_root_motion`]).
    #[must_use]
    pub fn root_motion_total(&self) -> RootMotionAccum {
        self.root_total
    }

    /// Starts accumulating root motion afresh.
    pub fn reset_root_motion(&mut self) {
        self.root_total = RootMotionAccum::default();
    }

    /// Fills a [`crate::PoseBuffers`] (local pose, model matrices, palettes, weights) from
    /// the outputs, for code that consumes the scalar path's buffers.
    pub fn write_pose_buffers(
        &self,
        buffers: &mut crate::PoseBuffers,
    ) -> Result<(), AnimatorError> {
        if self.outputs != Outputs::default() {
            return Err(AnimatorError::Invalid(
                "this animator keeps only its palettes (Outputs::PALETTES)".into(),
            ));
        }
        let n = self.model.len();
        if buffers.local.len() < n
            || buffers.model.len() < n
            || buffers.weights.len() < self.weights.len()
            || buffers.palettes.len() < self.palettes.len()
        {
            return Err(AnimatorError::Invalid(
                "pose buffers are not sized for this model".into(),
            ));
        }
        self.local_pose(&mut buffers.local);
        buffers.model[..n].copy_from_slice(&self.model);
        buffers.weights[..self.weights.len()].copy_from_slice(&self.weights);
        for (o, p) in buffers.palettes.iter_mut().zip(&self.palettes) {
            o.clear();
            o.extend_from_slice(p);
        }
        Ok(())
    }
}
