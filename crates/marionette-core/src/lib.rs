//! # marionette-core
//!
//! The runtime core of marionette: skeletons, poses, clips and their sampling, the
//! local-to-model job, skinning and morph targets, and the [`Animator`] a game ticks once
//! per character per frame ([`animator`]: layers, transitions, inertialization, events,
//! root motion; [`Crowd`] for many). It performs no I/O; importers (`marionette-gltf`, …)
//! build its types and the CLI and renderers consume them.
//!
//! ## Which path ships
//! The animator, crowds and every command run the SIMD path ([`soa`], [`skin_simd`]). The
//! scalar jobs ([`SamplingJob`], [`BlendJob`], [`LocalToModelJob`],
//! [`Skin::skinning_matrices`], [`Model::evaluate_clip`]) are the reference
//! implementation the tests hold the SIMD path to, written for clarity.
//!
//! ## Conventions (stated once, used everywhere)
//! - Units: metres (or whatever the asset uses), **seconds** for time, radians for angles.
//! - Space: right-handed, Y up (glTF). Column vectors: `p' = M * p`.
//! - Matrices are `glam::Mat4`, **column-major** (the layout of glTF `node.matrix`).
//! - Quaternions are `glam::Quat`, stored **(x, y, z, w)**, unit length.
//! - A *local* transform is relative to the joint's parent; a *model* matrix is relative
//!   to the skeleton root (the scene root for glTF).
//! - A joint's position in the skeleton's arrays is a [`JointIndex`]; the hash of its
//!   name is a [`JointId`]. They are not interchangeable.
//! - Jobs read borrowed inputs and write caller-owned output slices; `run` validates
//!   and then executes a kernel that never allocates.

#![warn(missing_docs)]

// The layout shows the architecture: animation data and jobs, time, deformation, the SIMD
// runtime path, the animator on top; `compress` holds the offline encoder beside the
// runtime decoder. The old flat paths (`marionette_core::skeleton`, …) stay as re-exports.
pub mod animation;
pub mod animator;
pub mod compress;
#[cfg(feature = "rayon")]
pub mod crowd;
pub mod deformation;
pub mod ik;
pub mod model;
pub mod soa;
pub mod sprite;
pub mod time;

pub use animation::{
    blend, clip, frames, hash, job, local_to_model, sampling, skeleton, transform,
};
pub use deformation::{mesh, morph, skin, skin_simd, vertex_cache};
pub use time::{crossfade, events, playback, sync};

pub use animator::{
    affine_rows_bytes, AffineRows, Animator, AnimatorError, AnimatorEvent, LayerMode, LayerSpec,
    MotionId, Outputs, Play, Rig, RootMotion, RootMotionSettings, SyncMode, Transition,
    TransitionMode,
};
pub use blend::{
    difference_clip, difference_pose, lerp_poses, AdditiveLayer, BlendError, BlendJob, BlendLayer,
    JointAccum, JointMask, DEFAULT_BLEND_THRESHOLD,
};
pub use clip::{Clip, ClipError, Interpolation, MorphWeightsTrack, RotationTrack, Vec3Track};
pub use compress::{CompressedClip, CompressionSettings, DecompressionJob};
pub use crossfade::{phase_matched_start_secs, CrossFade, CrossFadeError, FadeCurve};
#[cfg(feature = "rayon")]
pub use crowd::{Crowd, TwoClipState};
pub use events::{ClipEvent, EventError, EventTrack, FiredEvent};
pub use frames::FrameTiming;
pub use hash::JointId;
pub use local_to_model::{JobError, LocalToModelJob};
pub use mesh::{InfluenceError, Influences, Mesh, MorphTarget, Primitive};
pub use model::{DeformScratch, MeshInstance, Model, ModelError, MorphSlot, PoseBuffers};
pub use playback::{LoopMode, Playback, PlaybackError, PlaybackState};
pub use sampling::{SamplingContext, SamplingJob};
pub use skeleton::{JointDef, JointIndex, Skeleton, SkeletonError, NO_PARENT};
pub use skin::{Skin, SkinError};
pub use skin_simd::{skin_vertices_fast, SkinKernel, SkinningStreams};
pub use sync::{
    cycle_secs, BlendSpace1D, MarkerSyncGroup, SyncError, SyncGroup, SyncMarkers, SyncedBlendJob,
};
pub use time::{CharacterClock, LocalClock, MasterClock, TimeError};
pub use transform::Transform;

pub use glam;
