//! # marionette-retarget
//!
//! Offline retargeting of clips from one skeleton onto another:
//!
//! 1. **Which joint drives which** ([`JointMap`]): built-in naming conventions
//!    ([`CONVENTIONS`]: CMU/MotionBuilder-friendly, CMU/3dsMax-friendly, Mixamo-style,
//!    DAZ-style) detected on each side and matched role by role; skeletons with the same
//!    joint names matched name by name; or a user map file (TOML, `[joints]` with one
//!    `target_joint = "source_joint"` line per mapped joint).
//! 2. **Rotations relative to each skeleton's rest pose, in model space**
//!    ([`retarget`]): a mapped target joint turns, in model space, by the rotation its
//!    source joint made away from the source's rest pose. Before that, each target bone
//!    that leads to exactly one mapped child is turned at rest so that it points where the
//!    source bone points (the shortest arc), so rest poses that differ (a T-pose source on
//!    an A-pose target) need no hand-set offsets. Source joints with no target are absorbed
//!    by the mapped joints below them (model-space transfer); target joints with no source
//!    are distributed along their chain where they lie between two mapped joints, and keep
//!    their rest rotation elsewhere.
//! 3. **Root translation scaled by the ratio of hip heights** (hips above the lowest joint
//!    at rest), in model space; the floor is y = 0 on both sides.
//! 4. **Foot contacts** ([`contacts`]): detected on the source by height and speed, and
//!    measured on the result: sliding during contacts in mm per frame, and how far feet go
//!    below the floor; optionally held on the target with two-bone IK ([`feet`],
//!    [`FeetMode::Hold`]).
//!
//! Conventions as in `marionette-core`: metres (target glTF units), seconds, radians,
//! right-handed Y up, unit quaternions (x, y, z, w). The arithmetic runs in `f64`.

#![warn(missing_docs)]

pub mod contacts;
mod error;
pub mod feet;
pub mod map;
mod transfer;

pub use contacts::{ContactSettings, FootReport};
pub use error::RetargetError;
pub use feet::{HOLD_BLEND_SECS, HOLD_SOFTEN};
pub use map::{Convention, JointMap, MapSource, Role, CONVENTIONS};
pub use transfer::{retarget, FeetMode, RetargetSettings, Retargeted};
