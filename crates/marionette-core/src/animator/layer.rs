//! A layer of the animator: the motions playing in it (at most [`MAX_SLOTS`] at once while
//! transitions overlap), its fades and its inertialization, evaluated into one SoA pose.

use glam::Vec4;

use crate::blend::{JointMask, DEFAULT_BLEND_THRESHOLD};
use crate::crossfade::FadeCurve;
use crate::soa::{
    accumulate_soa, finish_accum_soa, lerp_soa_kernel, soa_mask, SoaAccum, SoaTransform,
};

use super::error::{finite, within, AnimatorError};
use super::events::EventSink;
use super::inertial::Inertialization;
use super::motion::{sample_member, sample_member_at, MotionState, Play};
use super::rig::{MotionId, MotionKind, Rig, MAX_MEMBERS};
use super::root_motion::{MotionSum, RootMotion};
use super::sample::sample_weights;

/// Most motions one layer plays at once (a transition interrupted by another keeps both
/// sources fading out; past this the faintest source is dropped).
pub const MAX_SLOTS: usize = 4;

/// Distinct samples one layer evaluation keeps to share them between slots and members
/// (more take the general path).
pub(crate) const SHARED_POSES: usize = 4;

/// The shared-sample path's switch and counter, for the tests that hold it to the general
/// path (always on, counting nothing, outside tests).
pub(crate) mod shared {
    #[cfg(test)]
    thread_local! {
        pub(crate) static OFF: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
        pub(crate) static RUNS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    }

    /// Whether evaluations may share samples.
    #[inline(always)]
    pub(crate) fn enabled() -> bool {
        #[cfg(test)]
        return !OFF.with(std::cell::Cell::get);
        #[cfg(not(test))]
        true
    }

    /// Counts a shared evaluation.
    #[inline(always)]
    pub(crate) fn count() {
        #[cfg(test)]
        RUNS.with(|r| r.set(r.get() + 1));
    }
}

/// Intervals of the Simpson rule that integrates a sync group's phase across a fade.
const SIMPSON_INTERVALS: usize = 16;

/// How a layer combines with the layers below it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum LayerMode {
    /// Replaces the pose below by its weight (and mask): `lerp(below, layer, w·mask)`.
    #[default]
    Override,
    /// Adds its clips' motion relative to their first frame: `below ∘ Δ^(w·mask)`.
    Additive,
}

/// A layer of an [`super::Animator`], given at construction.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerSpec {
    /// The layer's name (what [`super::Animator::find_layer`] matches).
    pub name: String,
    /// How the layer combines with the layers below it.
    pub mode: LayerMode,
    /// Initial weight in `[0, 1]` (additive layers: any finite value).
    pub weight: f32,
    /// Per-joint weights (an upper body, a face).
    pub mask: Option<JointMask>,
}

impl LayerSpec {
    /// A full-body override layer of weight 1.
    #[must_use]
    pub fn base(name: &str) -> Self {
        LayerSpec {
            name: name.to_string(),
            mode: LayerMode::Override,
            weight: 1.0,
            mask: None,
        }
    }

    /// An override layer restricted by `mask`.
    #[must_use]
    pub fn masked(name: &str, weight: f32, mask: JointMask) -> Self {
        LayerSpec {
            name: name.to_string(),
            mode: LayerMode::Override,
            weight,
            mask: Some(mask),
        }
    }

    /// An additive layer, optionally masked.
    #[must_use]
    pub fn additive(name: &str, weight: f32, mask: Option<JointMask>) -> Self {
        LayerSpec {
            name: name.to_string(),
            mode: LayerMode::Additive,
            weight,
            mask,
        }
    }
}

/// How a transition keeps the clips in step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SyncMode {
    /// The target starts where its `Play` says and runs on its own clock.
    #[default]
    None,
    /// The target starts at the source's phase, and both advance as one sync group whose
    /// cycle slides from the source's to the target's (feet stay in step).
    Phase,
    /// As `Phase`, but the target starts at the source's position between its sync markers
    /// (both clips need markers, [`Rig::set_markers`]).
    Markers,
}

/// How a transition blends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TransitionMode {
    /// Source and target are both evaluated and blended by the fade weight.
    #[default]
    CrossFade,
    /// Only the target is evaluated; the source's offset decays (see [`super::inertial`]).
    Inertialize,
}

/// A transition to a new motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Fade length, seconds (0 cuts).
    pub duration_secs: f64,
    /// Shape of the fade weight over the duration.
    pub curve: FadeCurve,
    /// How the target's time is aligned with the source's.
    pub sync: SyncMode,
    /// Cross-fade (both evaluated) or inertialization (target only).
    pub mode: TransitionMode,
}

impl Transition {
    /// A linear cross-fade of `secs`.
    #[must_use]
    pub fn cross_fade(secs: f64) -> Self {
        Transition {
            duration_secs: secs,
            curve: FadeCurve::Linear,
            sync: SyncMode::None,
            mode: TransitionMode::CrossFade,
        }
    }

    /// An inertialized transition of `secs`.
    #[must_use]
    pub fn inertialize(secs: f64) -> Self {
        Transition {
            mode: TransitionMode::Inertialize,
            ..Self::cross_fade(secs)
        }
    }

    /// The same transition with `sync`.
    #[must_use]
    pub fn synced(self, sync: SyncMode) -> Self {
        Transition { sync, ..self }
    }

    /// The duration, checked: finite and `>= 0` seconds.
    pub(crate) fn checked_secs(&self) -> Result<f64, AnimatorError> {
        super::error::non_negative_secs("transition duration", self.duration_secs)
    }

    /// The same transition with `curve`.
    #[must_use]
    pub fn with_curve(self, curve: FadeCurve) -> Self {
        Transition { curve, ..self }
    }
}

/// The small fields first (`repr(C)`): an update reads them for every slot, and the
/// motion state behind them only for active slots.
#[derive(Clone, Debug, Default)]
#[repr(C)]
pub(crate) struct Slot {
    /// When the slot started (a layer-wide counter): slots blend oldest first, so the
    /// result sits in the source's hemisphere.
    pub order: u64,
    /// Weight when the running fade began.
    pub base_weight: f32,
    /// Weight after the last update.
    pub weight: f32,
    pub active: bool,
    /// Advances with the layer's sync group.
    pub grouped: bool,
    pub state: MotionState,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct Fade {
    pub start_secs: f64,
    pub duration_secs: f64,
    pub curve: FadeCurve,
    pub target: usize,
}

impl Fade {
    fn progress(&self, t: f64) -> f64 {
        self.curve
            .weight((t - self.start_secs) / self.duration_secs)
    }
}

/// A layer weight moving linearly to a new value.
#[derive(Clone, Copy, Debug)]
struct WeightFade {
    from: f32,
    to: f32,
    start_secs: f64,
    secs: f64,
}

impl WeightFade {
    fn at(&self, t: f64) -> f32 {
        if self.secs <= 0.0 || t >= self.start_secs + self.secs {
            return self.to;
        }
        let x = ((t - self.start_secs) / self.secs).clamp(0.0, 1.0) as f32;
        self.from + (self.to - self.from) * x
    }
}

/// The state of a layer a caller can inspect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayerState {
    /// The motion being transitioned to (or playing), if any.
    pub motion: Option<MotionId>,
    /// The transition in flight: the motion it comes from (the strongest source) and its
    /// progress in `[0, 1)`.
    pub transition: Option<(Option<MotionId>, f32)>,
    /// Phase of the current motion in `[0, 1]`.
    pub ratio: f64,
    /// The layer's weight.
    pub weight: f32,
}

#[derive(Clone)]
pub(crate) struct Layer {
    pub name: String,
    pub mode: LayerMode,
    pub mask: Option<Vec<Vec4>>,
    /// Mask weight at the root-motion joint (1 without a mask).
    pub mask_root: f32,
    weight: WeightFade,
    pub weight_now: f32,
    /// Inline (no pointer to chase per update).
    pub slots: [Slot; MAX_SLOTS],
    pub target: Option<usize>,
    pub fade: Option<Fade>,
    pub inertial: Inertialization,
    /// After `evaluate`: the additive reference is this clip's first frame
    /// (`Scratch::reference` unused).
    pub reference_clip: Option<u32>,
    pub root_delta: RootMotion,
    pub root_weight: f32,
    old_progress: [f64; MAX_MEMBERS],
    started: u64,
    /// Bit `k` set when slot `k` is active: per-frame loops read this, not the slots
    /// (each slot lies on its own page).
    active_mask: u8,
}

/// Per-thread scratch of animator updates: everything an update needs only while it
/// runs, so an animator keeps just its state and outputs (crowds stay small in memory).
/// Sized on a thread's first update of a rig this large; never shrunk.
#[derive(Default)]
pub(crate) struct Scratch {
    /// A clip's sample (and a second one, for two-clip blends).
    pub pose: Vec<SoaTransform>,
    pub pose_b: Vec<SoaTransform>,
    /// One motion's accumulation while several are blended.
    pub accum: Vec<SoaAccum>,
    /// A clip's morph weights.
    pub weights: Vec<f32>,
    /// The layer being evaluated: accumulation, pose, morph weights.
    pub layer_accum: Vec<SoaAccum>,
    pub layer_pose: Vec<SoaTransform>,
    pub layer_weights: Vec<f32>,
    /// Additive layers: the reference (first frames) accumulation, pose, weights.
    pub ref_accum: Vec<SoaAccum>,
    pub reference: Vec<SoaTransform>,
    pub ref_weights: Vec<f32>,
    /// The distinct samples of a shared evaluation, [`SHARED_POSES`] poses one after another.
    pub samples: Vec<SoaTransform>,
    /// Local pose and model matrices of animators that do not keep them.
    pub local: Vec<SoaTransform>,
    pub model: Vec<glam::Mat4>,
    /// Palettes staged before their streaming copy (the largest skin).
    pub palette: Vec<glam::Mat4>,
}

impl Scratch {
    /// A motion blended on its own (in `accum`) folded into the layer's accumulation with
    /// `weight`, through `pose`.
    #[inline]
    fn fold_nested(&mut self, rest: &[SoaTransform], weight: f32) {
        finish_accum_soa(&self.accum, rest, DEFAULT_BLEND_THRESHOLD, &mut self.pose);
        accumulate_soa(&mut self.layer_accum, &self.pose, weight, None);
    }

    /// Sizes every buffer for `rig` (allocating only when it grows).
    pub(crate) fn fit(&mut self, rig: &Rig) {
        let groups = rig.rest.len();
        let weights = rig.model.rest_weights().len();
        let joints = rig.model.skeleton.joint_count();
        fn fit<T: Clone>(v: &mut Vec<T>, n: usize, x: T) {
            if v.len() != n {
                v.resize(n, x);
            }
        }
        fit(&mut self.pose, groups, SoaTransform::IDENTITY);
        fit(&mut self.pose_b, groups, SoaTransform::IDENTITY);
        fit(&mut self.accum, groups, SoaAccum::ZERO);
        fit(&mut self.weights, weights, 0.0);
        fit(&mut self.layer_accum, groups, SoaAccum::ZERO);
        fit(&mut self.layer_pose, groups, SoaTransform::IDENTITY);
        fit(&mut self.layer_weights, weights, 0.0);
        fit(&mut self.ref_accum, groups, SoaAccum::ZERO);
        fit(&mut self.reference, groups, SoaTransform::IDENTITY);
        fit(&mut self.ref_weights, weights, 0.0);
        fit(
            &mut self.samples,
            SHARED_POSES * groups,
            SoaTransform::IDENTITY,
        );
        fit(&mut self.local, groups, SoaTransform::IDENTITY);
        fit(&mut self.model, joints, glam::Mat4::IDENTITY);
        let largest = rig
            .model
            .skins
            .iter()
            .map(|s| s.joints.len())
            .max()
            .unwrap_or(0);
        fit(&mut self.palette, largest, glam::Mat4::IDENTITY);
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Runs `f` with this thread's scratch, sized for `rig`.
pub(crate) fn with_scratch<R>(rig: &Rig, f: impl FnOnce(&mut Scratch) -> R) -> R {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        s.fit(rig);
        f(&mut s)
    })
}

/// Hints the CPU to fetch the cache lines of `bytes` bytes from `p` (at least the line of
/// `p`). Only a hint: never faults, changes nothing.
#[inline(always)]
pub(crate) fn prefetch_lines(p: *const u8, bytes: usize) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
    {
        let mut offset = 0;
        loop {
            // SAFETY: a prefetch is only a hint; it never faults, whatever the address.
            unsafe {
                std::arch::x86_64::_mm_prefetch(
                    p.wrapping_add(offset).cast::<i8>(),
                    std::arch::x86_64::_MM_HINT_T0,
                )
            };
            offset += 64;
            if offset >= bytes {
                break;
            }
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
    let _ = (p, bytes);
}

/// [`prefetch_lines`] over `x`.
#[inline(always)]
fn prefetch_of<T>(x: &T) {
    prefetch_lines((x as *const T).cast(), std::mem::size_of::<T>());
}

impl Layer {
    pub(crate) fn new(rig: &Rig, spec: &LayerSpec) -> Result<Layer, AnimatorError> {
        let joints = rig.model.skeleton.joint_count();
        let w = f64::from(spec.weight);
        match spec.mode {
            LayerMode::Override => within("layer weight", w, 0.0, 1.0, "[0, 1]")?,
            LayerMode::Additive => finite("layer weight", w)?,
        };
        let mask = match &spec.mask {
            Some(m) if m.weights().len() != joints => {
                return Err(AnimatorError::Invalid(format!(
                    "layer '{}': mask has {} weights for {joints} joints",
                    spec.name,
                    m.weights().len()
                )))
            }
            Some(m) => Some(soa_mask(m.weights())),
            None => None,
        };
        let mask_root = match (&spec.mask, &rig.root_motion) {
            (Some(m), Some(e)) => m.weights()[e.settings.joint as usize],
            _ => 1.0,
        };
        Ok(Layer {
            name: spec.name.clone(),
            mode: spec.mode,
            mask,
            mask_root,
            weight: WeightFade {
                from: spec.weight,
                to: spec.weight,
                start_secs: 0.0,
                secs: 0.0,
            },
            weight_now: spec.weight,
            slots: std::array::from_fn(|_| Slot::default()),
            target: None,
            fade: None,
            inertial: Inertialization::with_joints(joints),
            reference_clip: None,
            root_delta: RootMotion::IDENTITY,
            root_weight: 0.0,
            old_progress: [0.0; MAX_MEMBERS],
            started: 0,
            active_mask: 0,
        })
    }

    /// Hints the CPU to fetch the layer's own fields (reads nothing of the layer).
    #[inline]
    pub(crate) fn prefetch(&self) {
        prefetch_of(&self.active_mask);
        prefetch_of(&self.fade);
        prefetch_of(&self.weight);
        prefetch_of(&self.inertial);
        prefetch_of(&self.old_progress);
        prefetch_of(&self.root_delta);
    }

    /// Hints the CPU to fetch each active slot's fields and the members in use (reads the
    /// layer's fields: call [`Layer::prefetch`] a little earlier).
    #[inline]
    pub(crate) fn prefetch_motions(&self) {
        for (k, slot) in self.slots.iter().enumerate() {
            if self.is_active(k) {
                let start = (slot as *const Slot).cast::<u8>();
                let end = slot.state.members[..slot.state.count.min(MAX_MEMBERS)]
                    .as_ptr_range()
                    .end
                    .cast::<u8>();
                prefetch_lines(start, end as usize - start as usize);
            }
        }
    }

    pub(crate) fn set_weight(
        &mut self,
        now: f64,
        weight: f32,
        secs: f64,
    ) -> Result<(), AnimatorError> {
        let w = f64::from(weight);
        match self.mode {
            LayerMode::Override => within("layer weight", w, 0.0, 1.0, "[0, 1]")?,
            LayerMode::Additive => finite("layer weight", w)?,
        };
        super::error::non_negative_secs("layer weight fade", secs)?;
        self.weight = WeightFade {
            from: self.weight_now,
            to: weight,
            start_secs: now,
            secs,
        };
        if secs == 0.0 {
            self.weight_now = weight;
        }
        Ok(())
    }

    /// The slot being transitioned to.
    pub(crate) fn target_state(&self) -> Option<&MotionState> {
        self.target.map(|t| &self.slots[t].state)
    }

    pub(crate) fn target_state_mut(&mut self) -> Option<&mut MotionState> {
        self.target.map(|t| &mut self.slots[t].state)
    }

    pub(crate) fn state(&self) -> LayerState {
        let motion = self.target_state().map(|s| s.motion);
        let transition = self.fade.map(|f| {
            let from = (0..MAX_SLOTS)
                .filter(|&k| k != f.target && self.slots[k].active)
                .max_by(|&a, &b| {
                    self.slots[a]
                        .base_weight
                        .total_cmp(&self.slots[b].base_weight)
                })
                .map(|k| self.slots[k].state.motion);
            (from, self.slots[f.target].weight)
        });
        LayerState {
            motion,
            transition,
            ratio: self.target_state().map_or(0.0, MotionState::ratio),
            weight: self.weight_now,
        }
    }

    #[inline]
    fn is_active(&self, k: usize) -> bool {
        self.active_mask & (1 << k) != 0
    }

    /// Recomputes `active_mask` after slots were started or stopped.
    fn refresh_mask(&mut self) {
        self.active_mask = self
            .slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.active)
            .fold(0, |m, (k, _)| m | (1 << k));
    }

    /// Marks the layer unsampled this update (weight 0).
    pub(crate) fn skip(&mut self) {
        for slot in &mut self.slots {
            for m in slot.state.members_mut() {
                m.root_valid = false;
            }
        }
        self.root_weight = 0.0;
    }

    /// The active slot of the largest weight (a transition's source).
    fn strongest(&self) -> Option<usize> {
        (0..MAX_SLOTS)
            .filter(|&k| self.is_active(k))
            .max_by(|&a, &b| self.slots[a].weight.total_cmp(&self.slots[b].weight))
    }

    /// Phase of the strongest playing motion.
    pub(crate) fn strongest_ratio(&self) -> Option<f64> {
        self.strongest().map(|k| self.slots[k].state.ratio())
    }

    /// Stops everything and plays `motion` at full weight from now.
    pub(crate) fn cut_to(
        &mut self,
        rig: &Rig,
        motion: MotionId,
        play: &Play,
        phase: Option<f64>,
        scratch: &mut Scratch,
    ) -> Result<(), AnimatorError> {
        let mut state = std::mem::take(&mut self.slots[0].state);
        let started = state.start(rig, motion, play);
        if let Some(ratio) = phase {
            state.set_ratio(ratio);
        }
        self.slots[0].state = state;
        started?;
        for s in &mut self.slots[1..] {
            s.active = false;
        }
        self.started += 1;
        let s = &mut self.slots[0];
        s.active = true;
        s.weight = 1.0;
        s.base_weight = 1.0;
        s.grouped = false;
        s.order = self.started;
        self.target = Some(0);
        self.fade = None;
        self.refresh_mask();
        prime_root(rig, &mut self.slots[0].state, scratch);
        Ok(())
    }

    /// Starts a cross-fade (inertialized transitions are set up by the animator).
    pub(crate) fn cross_fade(
        &mut self,
        rig: &Rig,
        now: f64,
        motion: MotionId,
        play: &Play,
        transition: &Transition,
        scratch: &mut Scratch,
    ) -> Result<(), AnimatorError> {
        let secs = transition.checked_secs()?;
        let Some(source) = self.strongest().filter(|_| secs > 0.0) else {
            return self.cut_to(rig, motion, play, None, scratch);
        };
        let free = (0..MAX_SLOTS)
            .find(|&k| !self.slots[k].active)
            .unwrap_or_else(|| {
                // Drop the faintest source other than the strongest.
                (0..MAX_SLOTS)
                    .filter(|&k| k != source)
                    .min_by(|&a, &b| self.slots[a].weight.total_cmp(&self.slots[b].weight))
                    .unwrap_or(0)
            });
        // Set the new motion up in the free slot's storage; nothing changes on error.
        let mut state = std::mem::take(&mut self.slots[free].state);
        if let Err(e) = state.start(rig, motion, play) {
            self.slots[free].state = state;
            return Err(e);
        }
        let grouped = match transition.sync {
            SyncMode::None => false,
            SyncMode::Phase => {
                state.set_ratio(self.slots[source].state.ratio());
                true
            }
            SyncMode::Markers => {
                let src = &self.slots[source].state;
                let m = &src.members()[0];
                let (Some(from), Some(to)) = (
                    rig.clips[m.clip as usize].markers.as_ref(),
                    rig.clips[state.members[0].clip as usize].markers.as_ref(),
                ) else {
                    self.slots[free].state = state;
                    return Err(AnimatorError::Invalid(
                        "marker sync needs sync markers on both clips".into(),
                    ));
                };
                let phase = from.marker_phase(m.local_secs(m.progress_secs));
                let d = f64::from(rig.clips[state.members[0].clip as usize].duration);
                state.set_ratio(to.local_secs(phase) / d);
                true
            }
        };
        if self.slots[free].active {
            // The dropped source's weight goes to the others in proportion.
            let lost = self.slots[free].weight;
            let keep = 1.0 - lost;
            for (k, s) in self.slots.iter_mut().enumerate() {
                if k != free && s.active && keep > 0.0 {
                    s.weight /= keep;
                }
            }
        }
        if grouped {
            self.slots[source].grouped = true;
            state.delay_secs = 0.0;
        }
        for s in self.slots.iter_mut().filter(|s| s.active) {
            s.base_weight = s.weight;
        }
        prime_root(rig, &mut state, scratch);
        self.started += 1;
        self.slots[free] = Slot {
            active: true,
            state,
            base_weight: 0.0,
            weight: 0.0,
            grouped,
            order: self.started,
        };
        self.target = Some(free);
        self.fade = Some(Fade {
            start_secs: now,
            duration_secs: secs,
            curve: transition.curve,
            target: free,
        });
        self.refresh_mask();
        Ok(())
    }

    /// Whether the sampled clips (weight > 0) of the slots in `order` are exactly two,
    /// unmasked, one-clip or two-clip motions with slot weights summing to 1.
    fn unmasked_pair(&self, order: &[Option<usize>; MAX_SLOTS]) -> bool {
        let mut n = 0;
        let mut slot_weight = 0.0;
        for &k in order.iter().flatten() {
            let s = &self.slots[k];
            slot_weight += s.weight;
            for m in s.state.members().iter().filter(|m| m.weight > 0.0) {
                if m.mask != super::motion::NO_MASK {
                    return false;
                }
                n += 1;
            }
        }
        n == 2 && (slot_weight - 1.0f32).abs() < 1e-6
    }

    /// Active slots with weight, oldest first.
    fn blend_order(&self) -> [Option<usize>; MAX_SLOTS] {
        let mut order = [None; MAX_SLOTS];
        let mut n = 0;
        for (k, s) in self.slots.iter().enumerate() {
            if self.is_active(k) && s.weight > 0.0 {
                order[n] = Some(k);
                n += 1;
            }
        }
        order[..n].sort_by_key(|k| k.map(|k| self.slots[k].order));
        order
    }

    /// Weight of slot `k` at character time `t` under the running fade.
    fn slot_weight_at(&self, k: usize, t: f64) -> f32 {
        match self.fade {
            Some(f) => {
                let x = f.progress(t) as f32;
                if k == f.target {
                    x
                } else {
                    self.slots[k].base_weight * (1.0 - x)
                }
            }
            None => self.slots[k].weight,
        }
    }

    /// `1 / cycle` of the sync group at `t` (cycles per second).
    fn group_rate_at(&self, t: f64, cycles: &[f64; MAX_SLOTS]) -> f64 {
        let (mut w, mut wc) = (0.0, 0.0);
        for (k, (s, &cycle)) in self.slots.iter().zip(cycles).enumerate() {
            if self.is_active(k) && s.grouped {
                let wk = f64::from(self.slot_weight_at(k, t));
                w += wk;
                wc += wk * cycle;
            }
        }
        if w > 0.0 && wc.is_finite() && wc > 0.0 {
            w / wc
        } else {
            0.0
        }
    }

    /// A linear fade from one grouped source (all of the old weight) to a grouped target:
    /// the cycle `A + (B − A)·x` is linear in time, so the phase is exact,
    /// `∫ dt / cycle = D/(B − A) · ln(cycle(b) / cycle(a))`.
    fn linear_pair_cycles(&self, a: f64, b: f64, cycles: &[f64; MAX_SLOTS]) -> Option<f64> {
        let f = self.fade?;
        if f.curve != FadeCurve::Linear || b <= a {
            return None;
        }
        let mut grouped = (0..MAX_SLOTS).filter(|&k| self.is_active(k) && self.slots[k].grouped);
        let (k0, k1) = (grouped.next()?, grouped.next()?);
        if grouped.next().is_some() {
            return None;
        }
        let source = if k0 == f.target { k1 } else { k0 };
        if (source != k0 && source != k1) || (k0 != f.target && k1 != f.target) {
            return None;
        }
        if self.slots[source].base_weight != 1.0 {
            return None;
        }
        let (ca, cb) = (cycles[source], cycles[f.target]);
        if !(ca.is_finite() && cb.is_finite() && ca > 0.0 && cb > 0.0) {
            return None;
        }
        let x = |t: f64| ((t - f.start_secs) / f.duration_secs).clamp(0.0, 1.0);
        let cycle = |t: f64| ca + (cb - ca) * x(t);
        let slope = (cb - ca) / f.duration_secs;
        Some(if slope.abs() < 1e-12 * ca.max(cb) {
            (b - a) / ca
        } else {
            (cycle(b) / cycle(a)).ln() / slope
        })
    }

    /// Cycles the sync group advances from `t0` to `t1`.
    fn group_cycles(&self, rig: &Rig, t0: f64, t1: f64) -> f64 {
        let mut cycles = [f64::INFINITY; MAX_SLOTS];
        for (k, s) in self.slots.iter().enumerate() {
            if self.is_active(k) && s.grouped {
                cycles[k] = s.state.cycle_secs(rig);
            }
        }
        let fade_end = self.fade.map(|f| f.start_secs + f.duration_secs);
        let mut total = 0.0;
        let mut a = t0;
        if let Some(end) = fade_end {
            let b = t1.min(end);
            if let Some(exact) = self.linear_pair_cycles(a, b, &cycles) {
                total += exact;
                a = b;
            } else if b > a {
                let h = (b - a) / SIMPSON_INTERVALS as f64;
                let mut sum = self.group_rate_at(a, &cycles) + self.group_rate_at(b, &cycles);
                for i in 1..SIMPSON_INTERVALS {
                    let c = if i % 2 == 1 { 4.0 } else { 2.0 };
                    sum += c * self.group_rate_at(a + h * i as f64, &cycles);
                }
                total += sum * h / 3.0;
                a = b;
            }
        }
        if t1 > a {
            // Weights are constant from here on (at their values at the end of the fade).
            total += (t1 - a) * self.group_rate_at(t1.max(fade_end.unwrap_or(t1)), &cycles);
        }
        total
    }

    /// Advances the layer from `t0` to `t1`: weights, fades, progress and events.
    pub(crate) fn advance(
        &mut self,
        rig: &Rig,
        index: usize,
        t0: f64,
        t1: f64,
        events: &mut EventSink,
    ) {
        let dt = t1 - t0;
        self.weight_now = self.weight.at(t1);
        let group = if (0..MAX_SLOTS).any(|k| self.is_active(k) && self.slots[k].grouped) {
            self.group_cycles(rig, t0, t1)
        } else {
            0.0
        };
        for k in 0..MAX_SLOTS {
            if !self.is_active(k) {
                continue;
            }
            let weight_end = self.slot_weight_at(k, t1);
            let slot = &mut self.slots[k];
            let state = &mut slot.state;
            for (o, m) in self.old_progress.iter_mut().zip(state.members()) {
                *o = m.progress_secs;
            }
            if slot.grouped {
                state.advance_cycles(group);
            } else {
                let wait = state.delay_secs.min(dt);
                state.delay_secs -= wait;
                state.advance_secs(rig, (dt - wait) * state.rate.abs());
            }
            let slot_weight = slot.weight.max(weight_end);
            for (i, m) in state.members_mut().iter_mut().enumerate() {
                let (mut p0, p1) = (self.old_progress[i], m.progress_secs);
                if m.fresh && p1 > p0 {
                    // The start itself belongs to the first step.
                    m.fresh = false;
                    p0 -= 1e-9;
                }
                let track = &rig.clips[m.clip as usize].events;
                if track.events().is_empty() {
                    continue;
                }
                let weight = self.weight_now * slot_weight * m.weight;
                events.collect(track, &m.playback, p0, p1, t0, t1, index, m.clip, weight);
            }
        }
        // Fade weights at t1; a finished fade leaves its target alone.
        if let Some(f) = self.fade {
            for k in 0..MAX_SLOTS {
                if self.is_active(k) {
                    self.slots[k].weight = self.slot_weight_at(k, t1);
                }
            }
            if t1 >= f.start_secs + f.duration_secs {
                for (k, s) in self.slots.iter_mut().enumerate() {
                    if k != f.target {
                        s.active = false;
                    }
                }
                let s = &mut self.slots[f.target];
                s.weight = 1.0;
                s.base_weight = 1.0;
                s.grouped = false;
                self.fade = None;
                self.refresh_mask();
            }
        }
    }

    /// Samples and blends the layer's motions at their current progress into `scratch.layer_pose`
    /// (and morph weights, the additive reference and the root-motion delta).
    pub(crate) fn evaluate(&mut self, rig: &Rig, now: f64, scratch: &mut Scratch) {
        let additive = self.mode == LayerMode::Additive;
        scratch.layer_weights.fill(0.0);
        let mut weight_sum = 0.0f32;
        let mut root = MotionSum::default();
        let offsets = rig.model.weight_offsets();
        let order = self.blend_order();
        // Several motions at once with a multi-clip one among them: each multi-clip motion
        // is blended on its own first (a blend fades in as the pose it shows); one-clip
        // motions add their sample directly.
        let several = order.iter().flatten().count() > 1;
        let direct = !several
            && order[0].is_some_and(|k| {
                let s = &self.slots[k];
                s.weight == 1.0 && s.state.is_single_clip()
            });
        // Exactly two unmasked clips in all (a two-clip blend, or a cross-fade between two
        // clips): sampled apart and blended by one `lerp_soa_kernel` (the scalar
        // `lerp_poses`), weights normalized.
        let pair = !direct && self.unmasked_pair(&order);
        let mut taken = 0usize;
        let mut pair_weights = [0.0f32; 2];
        self.reference_clip = None;
        if !direct && !pair && !additive && shared::enabled() {
            if let Some((weight_sum, root)) = self.evaluate_shared(rig, &order, several, scratch) {
                normalize_weights(
                    &mut scratch.layer_weights,
                    weight_sum,
                    rig.model.rest_weights(),
                );
                self.inertial.apply(now, &mut scratch.layer_pose);
                let delta = root.finish_weighted();
                self.root_weight = if delta.is_some() { 1.0 } else { 0.0 };
                self.root_delta = delta.unwrap_or(RootMotion::IDENTITY);
                return;
            }
        }
        if !direct && !pair {
            scratch.layer_accum.fill(SoaAccum::ZERO);
            if additive {
                scratch.ref_accum.fill(SoaAccum::ZERO);
                scratch.ref_weights.fill(0.0);
            }
        }
        for &k in order.iter().flatten() {
            let slot = &mut self.slots[k];
            let slot_weight = slot.weight;
            let mut motion = MotionSum::default();
            let nested = several && !slot.state.is_single_clip();
            if nested {
                scratch.accum.fill(SoaAccum::ZERO);
            }
            for m in slot.state.members_mut() {
                let w = slot_weight * m.weight;
                if w <= 0.0 {
                    m.root_valid = false;
                    continue;
                }
                let clip = &rig.clips[m.clip as usize];
                // One clip at full weight (no transition, no blend): sampled straight into
                // the layer's pose. (`sample_soa` writes every group.)
                let target = if direct {
                    &mut scratch.layer_pose
                } else if pair && taken == 1 {
                    &mut scratch.pose_b
                } else {
                    &mut scratch.pose
                };
                let mut cursor = m.cursor;
                let d = sample_member(rig, m, &mut cursor, m.progress_secs, target);
                m.cursor = cursor;
                if let (Some(d), Some(r)) = (d, clip.root) {
                    m.accumulate_root(rig, d, &r.loop_motion, &mut motion);
                }
                if direct {
                    self.reference_clip = Some(m.clip);
                } else if pair {
                    pair_weights[taken] = w;
                    taken += 1;
                } else if nested {
                    accumulate_soa(&mut scratch.accum, &scratch.pose, m.weight, m.mask(rig));
                } else {
                    accumulate_soa(&mut scratch.layer_accum, &scratch.pose, w, m.mask(rig));
                }
                if clip.weights.weights.is_empty() {
                    // Rest weights (the accumulation below adds them once, normalized).
                    for (o, &x) in scratch
                        .layer_weights
                        .iter_mut()
                        .zip(rig.model.rest_weights())
                    {
                        *o += w * x;
                    }
                    weight_sum += w;
                    if additive && !direct {
                        accumulate_soa(&mut scratch.ref_accum, &clip.first_pose, w, m.mask(rig));
                        for (o, &x) in scratch.ref_weights.iter_mut().zip(&clip.first_weights) {
                            *o += w * x;
                        }
                    }
                    continue;
                }
                scratch.weights.copy_from_slice(rig.model.rest_weights());
                let local = m.local_secs(m.progress_secs) as f32;
                sample_weights(&clip.weights, local, offsets, &mut scratch.weights);
                for (o, &x) in scratch.layer_weights.iter_mut().zip(&scratch.weights) {
                    *o += w * x;
                }
                weight_sum += w;
                if additive && !direct {
                    accumulate_soa(&mut scratch.ref_accum, &clip.first_pose, w, m.mask(rig));
                    for (o, &x) in scratch.ref_weights.iter_mut().zip(&clip.first_weights) {
                        *o += w * x;
                    }
                }
            }
            if nested {
                scratch.fold_nested(&rig.rest, slot_weight);
            }
            if let Some(m) = motion.finish_weighted() {
                root.add(&m, slot_weight);
            }
        }
        if pair {
            let total = pair_weights[0] + pair_weights[1];
            let weight_b = (pair_weights[1] / total).clamp(0.0, 1.0);
            lerp_soa_kernel(
                &scratch.pose,
                &scratch.pose_b,
                weight_b,
                &mut scratch.layer_pose,
            );
        } else if !direct {
            finish_accum_soa(
                &scratch.layer_accum,
                &rig.rest,
                DEFAULT_BLEND_THRESHOLD,
                &mut scratch.layer_pose,
            );
        }
        normalize_weights(
            &mut scratch.layer_weights,
            weight_sum,
            rig.model.rest_weights(),
        );
        if additive && !direct {
            finish_accum_soa(
                &scratch.ref_accum,
                &rig.rest,
                DEFAULT_BLEND_THRESHOLD,
                &mut scratch.reference,
            );
            normalize_weights(
                &mut scratch.ref_weights,
                weight_sum,
                rig.model.rest_weights(),
            );
        }
        self.inertial.apply(now, &mut scratch.layer_pose);
        let delta = root.finish_weighted();
        self.root_weight = if delta.is_some() { 1.0 } else { 0.0 };
        self.root_delta = delta.unwrap_or(RootMotion::IDENTITY);
    }

    /// [`Layer::evaluate`] of an override layer blending several samples, each distinct
    /// sample (clip and local time) taken once: a clip the fading source and a blend-space
    /// target both play in phase, a clip on two points of a space. The blend is the
    /// general path's, so are the bits. Returns the morph-weight sum and the root motion,
    /// with `scratch.layer_pose` and `scratch.layer_weights` written; `None`, having
    /// changed nothing, when the distinct samples are more than [`SHARED_POSES`].
    fn evaluate_shared(
        &mut self,
        rig: &Rig,
        order: &[Option<usize>; MAX_SLOTS],
        several: bool,
        scratch: &mut Scratch,
    ) -> Option<(f32, MotionSum)> {
        // Which distinct sample each member takes, by (clip, local time bits).
        let mut keys = [(u32::MAX, 0u32); SHARED_POSES];
        let mut distinct = 0usize;
        let mut which = [[0u8; MAX_MEMBERS]; MAX_SLOTS];
        let mut locals = [[0f32; MAX_MEMBERS]; MAX_SLOTS];
        for &k in order.iter().flatten() {
            let slot = &self.slots[k];
            for (i, m) in slot.state.members().iter().enumerate() {
                if slot.weight * m.weight <= 0.0 {
                    continue;
                }
                let local = m.local_secs(m.progress_secs) as f32;
                let key = (m.clip, local.to_bits());
                let p = match keys[..distinct].iter().position(|&x| x == key) {
                    Some(p) => p,
                    None if distinct < SHARED_POSES => {
                        keys[distinct] = key;
                        distinct += 1;
                        distinct - 1
                    }
                    None => return None,
                };
                which[k][i] = p as u8;
                locals[k][i] = local;
            }
        }
        shared::count();
        let groups = rig.rest.len();
        let offsets = rig.model.weight_offsets();
        let mut cursors = [None; SHARED_POSES];
        let mut deltas = [None; SHARED_POSES];
        let mut weight_sum = 0.0f32;
        let mut root = MotionSum::default();
        let samples = &mut scratch.samples;
        for &k in order.iter().flatten() {
            let slot = &mut self.slots[k];
            let slot_weight = slot.weight;
            let mut motion = MotionSum::default();
            for (i, m) in slot.state.members_mut().iter_mut().enumerate() {
                let w = slot_weight * m.weight;
                if w <= 0.0 {
                    m.root_valid = false;
                    continue;
                }
                let clip = &rig.clips[m.clip as usize];
                let p = usize::from(which[k][i]);
                let d = match cursors[p] {
                    // Taken already: the same bits; the cursor where that sample left it.
                    Some(c) => {
                        m.cursor = c;
                        deltas[p]
                    }
                    None => {
                        let pose = &mut samples[p * groups..(p + 1) * groups];
                        let mut cursor = m.cursor;
                        let d = sample_member_at(rig, m, &mut cursor, locals[k][i], pose);
                        m.cursor = cursor;
                        cursors[p] = Some(cursor);
                        deltas[p] = d;
                        d
                    }
                };
                if let (Some(d), Some(r)) = (d, clip.root) {
                    m.accumulate_root(rig, d, &r.loop_motion, &mut motion);
                }
                weight_sum += w;
                if clip.weights.weights.is_empty() {
                    for (o, &x) in scratch
                        .layer_weights
                        .iter_mut()
                        .zip(rig.model.rest_weights())
                    {
                        *o += w * x;
                    }
                    continue;
                }
                scratch.weights.copy_from_slice(rig.model.rest_weights());
                sample_weights(&clip.weights, locals[k][i], offsets, &mut scratch.weights);
                for (o, &x) in scratch.layer_weights.iter_mut().zip(&scratch.weights) {
                    *o += w * x;
                }
            }
            if let Some(m) = motion.finish_weighted() {
                root.add(&m, slot_weight);
            }
        }
        // The blend, as the general path's: per slot, its members directly (weights × the
        // slot's), or a multi-clip motion among several blended on its own first.
        let samples = &scratch.samples;
        let pose_of = |p: u8| &samples[usize::from(p) * groups..(usize::from(p) + 1) * groups];
        scratch.layer_accum.fill(SoaAccum::ZERO);
        for &k in order.iter().flatten() {
            let slot = &self.slots[k];
            let nested = several && !slot.state.is_single_clip();
            if nested {
                scratch.accum.fill(SoaAccum::ZERO);
            }
            for (i, m) in slot.state.members().iter().enumerate() {
                let w = slot.weight * m.weight;
                if w <= 0.0 {
                    continue;
                }
                let pose = pose_of(which[k][i]);
                if nested {
                    accumulate_soa(&mut scratch.accum, pose, m.weight, m.mask(rig));
                } else {
                    accumulate_soa(&mut scratch.layer_accum, pose, w, m.mask(rig));
                }
            }
            if nested {
                // (`samples` is borrowed: the fold of `Scratch::fold_nested`, written out.)
                finish_accum_soa(
                    &scratch.accum,
                    &rig.rest,
                    DEFAULT_BLEND_THRESHOLD,
                    &mut scratch.pose,
                );
                accumulate_soa(&mut scratch.layer_accum, &scratch.pose, slot.weight, None);
            }
        }
        finish_accum_soa(
            &scratch.layer_accum,
            &rig.rest,
            DEFAULT_BLEND_THRESHOLD,
            &mut scratch.layer_pose,
        );
        Some((weight_sum, root))
    }

    /// The layer's output `ahead_secs` from now (with any inertialization offset) into
    /// `out`, changing nothing; `with_offset: false` leaves the offset out.
    pub(crate) fn evaluate_ahead(
        &mut self,
        rig: &Rig,
        now: f64,
        ahead_secs: f64,
        with_offset: bool,
        scratch: &mut Scratch,
        out: &mut [SoaTransform],
    ) {
        scratch.layer_accum.fill(SoaAccum::ZERO);
        let mut progress = [0.0f64; MAX_MEMBERS];
        let order = self.blend_order();
        // Several motions at once with a multi-clip one among them: each multi-clip motion
        // is blended on its own first (a blend fades in as the pose it shows); one-clip
        // motions add their sample directly.
        let several = order.iter().flatten().count() > 1;
        for &k in order.iter().flatten() {
            let slot = &self.slots[k];
            slot.state.progress_ahead(rig, ahead_secs, &mut progress);
            let nested = several && !slot.state.is_single_clip();
            if nested {
                scratch.accum.fill(SoaAccum::ZERO);
            }
            for (m, &p) in slot.state.members().iter().zip(&progress) {
                if slot.weight * m.weight <= 0.0 {
                    continue;
                }
                let mut cursor = m.cursor;
                sample_member(rig, m, &mut cursor, p, &mut scratch.pose);
                if nested {
                    accumulate_soa(&mut scratch.accum, &scratch.pose, m.weight, m.mask(rig));
                } else {
                    let w = slot.weight * m.weight;
                    accumulate_soa(&mut scratch.layer_accum, &scratch.pose, w, m.mask(rig));
                }
            }
            if nested {
                scratch.fold_nested(&rig.rest, slot.weight);
            }
        }
        finish_accum_soa(
            &scratch.layer_accum,
            &rig.rest,
            DEFAULT_BLEND_THRESHOLD,
            out,
        );
        if with_offset {
            self.inertial.peek(now + ahead_secs, out);
        }
    }

    /// Sets the current motion's blend weights (a blend's members, in order).
    pub(crate) fn set_blend_weights(&mut self, weights: &[f32]) -> Result<(), AnimatorError> {
        let state = self
            .target_state_mut()
            .ok_or_else(|| AnimatorError::Invalid("the layer plays nothing".into()))?;
        if weights.len() != state.count {
            return Err(AnimatorError::Blend(format!(
                "{} weights for a motion of {} clips",
                weights.len(),
                state.count
            )));
        }
        if let Some(w) = weights.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
            return Err(AnimatorError::Blend(format!(
                "weight {w} must be finite and >= 0"
            )));
        }
        let total: f32 = weights.iter().sum();
        if total <= 0.0 {
            return Err(AnimatorError::Blend("all weights are 0".into()));
        }
        for (m, &w) in state.members_mut().iter_mut().zip(weights) {
            m.weight = w / total;
        }
        Ok(())
    }

    /// Sets the current blend space's parameter.
    pub(crate) fn set_blend_parameter(&mut self, rig: &Rig, x: f32) -> Result<(), AnimatorError> {
        finite("blend parameter", f64::from(x))?;
        let state = self
            .target_state_mut()
            .ok_or_else(|| AnimatorError::Invalid("the layer plays nothing".into()))?;
        let MotionKind::Space1D(space) = &rig.motions[state.motion.0 as usize].kind else {
            return Err(AnimatorError::Invalid(format!(
                "'{}' is not a blend space",
                rig.motion_name(state.motion)
            )));
        };
        let pairs = space.weights(x)?;
        for m in state.members_mut() {
            m.weight = 0.0;
        }
        // Members follow the space's points in order, so the point index is the member.
        for (clip, w) in pairs {
            let i = space.points().iter().position(|p| p.1 == clip).unwrap_or(0);
            state.members[i].weight += w;
        }
        Ok(())
    }

    /// Changes the current motion's rate; a change of sign turns it around in place.
    pub(crate) fn set_rate(&mut self, rate: f64) -> Result<(), AnimatorError> {
        finite("rate", rate)?;
        let state = self
            .target_state_mut()
            .ok_or_else(|| AnimatorError::Invalid("the layer plays nothing".into()))?;
        let flip = (rate < 0.0) != (state.rate < 0.0);
        state.rate = rate;
        if flip {
            for m in state.members_mut() {
                let s = m.playback.state_at_progress(m.progress_secs);
                let d = m.playback.duration_secs();
                let sign = if rate < 0.0 { -1.0 } else { 1.0 };
                let count = m
                    .playback
                    .passes()
                    .filter(|_| m.playback.loop_mode() != crate::LoopMode::Once)
                    .map(|p| p as u32);
                let pb =
                    crate::playback::Playback::new(d, 0.0, sign, m.playback.loop_mode(), count)?;
                let base = s.pass as f64 * d;
                m.progress_secs = if pb.pass_reversed(s.pass) {
                    base + (d - s.local_secs)
                } else {
                    base + s.local_secs
                };
                m.playback = pb;
                m.root_pass = m.root_pass(m.progress_secs);
            }
        }
        Ok(())
    }
}

fn normalize_weights(weights: &mut [f32], sum: f32, rest: &[f32]) {
    if sum > 0.0 {
        for w in weights.iter_mut() {
            *w /= sum;
        }
    } else {
        weights.copy_from_slice(rest);
    }
}

/// Samples a just-started motion's members at their start so the first update reports the
/// root motion from there.
pub(crate) fn prime_root(rig: &Rig, state: &mut MotionState, scratch: &mut Scratch) {
    if rig.root_motion.is_none() {
        return;
    }
    for m in state.members_mut() {
        let mut cursor = m.cursor;
        if let Some(d) = sample_member(rig, m, &mut cursor, m.progress_secs, &mut scratch.pose) {
            m.root = d;
            m.root_pass = m.root_pass(m.progress_secs);
            m.root_valid = true;
        }
    }
}
