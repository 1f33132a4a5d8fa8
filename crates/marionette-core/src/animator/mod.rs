//! The character animator: the engine component a game ticks once per character per frame
//! and reads a pose from.
//!
//! ```text
//! Model ──Rig::new──▶ Arc<Rig> (clips as SoaClips, events, markers, blends, root motion)
//!                        │  shared by every character of that model
//!                        ▼
//!                     Animator (one per character: layers, transitions, clocks, buffers)
//!   game: play / transition / set_rate / set_layer_weight / set_blend_parameter
//!         update(dt) ──▶ local pose, model matrices, palettes (Mat4 or GPU rows),
//!                        morph weights, events, root-motion delta
//! ```
//!
//! * **Layers** (fixed at construction): override layers replace the pose below by their
//!   weight and per-joint mask; additive layers add their clips' motion relative to each
//!   clip's first frame. Layer weights fade linearly ([`Animator::set_layer_weight`]).
//! * **Motions** in a layer: a clip, an N-way blend (synced or not) or a 1D blend space
//!   ([`Rig::add_blend`], [`Rig::add_blend_space_1d`]), each with its rate, loop mode, start
//!   ([`Play`]).
//! * **Transitions** ([`Transition`]): cross-fades with a curve, optionally phase- or
//!   marker-synced (the clips advance as one sync group whose cycle slides from the
//!   source's to the target's, integrated over each update with Simpson's rule, so the
//!   phase does not depend on the frame rate and a huge step costs the same as a small
//!   one); and inertialization ([`inertial`]). A transition started during another takes
//!   the current output as its source: cross-fades keep the earlier motions fading out
//!   (up to [`MAX_SLOTS`] at once), inertialization measures the offset from the current
//!   output, so `(A → B) → C` never jumps.
//! * **Events** of every playing clip, exactly once per occurrence across wraps, reverse
//!   play and fades (the rules of [`crate::events`]), with the layer, clip and weight.
//! * **Root motion** ([`root_motion`]).
//! * **IK** ([`IkStep`], [`Animator::set_ik`]): jobs of [`crate::ik`] run on the composed
//!   pose, with goals the game sets, before model matrices and palettes are final.
//!
//! Everything runs on the SIMD path ([`crate::soa`]): clips are sampled as [`SoaClip`]s
//! with a 4-byte cursor each, blended with the SoA layer kernels, converted to model space
//! and palettes by the SoA jobs. The scalar jobs (`SamplingJob`, `BlendJob`,
//! `LocalToModelJob`, `Skin::skinning_matrices`) are the reference the tests hold it to.
//!
//! Commands validate their inputs and return [`AnimatorError`]; [`Animator::update`]
//! returns nothing and allocates nothing. `Animator` is `Send + Sync`; crowds update many
//! in parallel ([`update_all`]).
//!
//! [`SoaClip`]: crate::soa::SoaClip

#[allow(clippy::module_inception)]
mod animator;
mod error;
mod events;
mod ik_step;
pub mod inertial;
mod layer;
mod motion;
mod rig;
pub mod root_motion;
mod sample;
mod sequence;
#[cfg(test)]
mod shared_tests;

pub use animator::{affine_rows_bytes, AffineRows, Animator, Outputs};
pub use error::AnimatorError;
pub use events::{AnimatorEvent, MAX_EVENTS_PER_UPDATE};
pub use ik_step::{IkGoal, IkJob, IkOutcome, IkStep};
pub(crate) use layer::prefetch_lines as prefetch_bytes;
pub use layer::{
    LayerMode, LayerSpec, LayerState, SyncMode, Transition, TransitionMode, MAX_SLOTS,
};
pub use motion::Play;
pub use rig::{MotionId, Rig, MAX_MEMBERS};
pub use root_motion::{
    RootMotion, RootMotionAccum, RootMotionSettings, RotationMotion, TranslationMotion,
};
pub use sequence::{Cue, Sequence, SequenceCursor, SequencePlayer};

/// Updates every animator by `dt_secs`, in parallel on rayon's current pool (with the
/// `rayon` feature; one after another without it).
pub fn update_all(animators: &mut [Animator], dt_secs: f64) {
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        animators
            .par_chunks_mut(64)
            .for_each(|chunk| update_chunk(chunk, dt_secs));
    }
    #[cfg(not(feature = "rayon"))]
    update_chunk(animators, dt_secs);
}

/// Updates `chunk` in order, asking for the next characters' state while this one runs
/// (characters live apart on the heap, so the hardware prefetcher cannot guess them).
fn update_chunk(chunk: &mut [Animator], dt_secs: f64) {
    for i in 0..chunk.len() {
        if let Some(next) = chunk.get(i + 2) {
            next.prefetch();
        }
        if let Some(next) = chunk.get(i + 1) {
            next.prefetch_motions();
        }
        chunk[i].update(dt_secs);
    }
}
