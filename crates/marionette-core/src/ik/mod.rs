//! Inverse kinematics: jobs that correct a sampled pose so that joints reach targets the
//! game gives each frame.
//!
//! | job | moves | ozz counterpart |
//! |---|---|---|
//! | [`TwoBoneIk`] | start + middle joint so the end reaches a target (legs, arms) | `IKTwoBoneJob` |
//! | [`AimIk`] | one joint so a forward axis points at a target | `IKAimJob` |
//! | [`LookAtChain`] | head, neck, spine, each taking its share of the aim | the look-at sample |
//! | [`ChainIk`] | a chain of any length (FABRIK or CCD) within per-joint limits | — |
//! | [`FootPlacement`] | pelvis height, both legs and ankles onto ground | the foot-IK sample |
//!
//! Conventions (those of the other jobs):
//! - Inputs are **model-space** matrices of the pose being corrected (the output of
//!   local-to-model); targets and poles are model-space.
//! - Outputs are **local rotation corrections**, multiplied on the right of the local
//!   rotation: `local.rotation = local.rotation * correction`. [`apply_correction`] and
//!   [`apply_correction_soa`] do this on a pose (AoS or SoA); [`update_model`] then
//!   refreshes the model matrices of the joints below.
//! - Joints, axes and settings are checked once, by each job's constructor
//!   (`Result<_, IkError>`); the per-frame `solve` cannot fail, allocates nothing and
//!   degrades to "no correction, not reached" on non-finite goals or singular matrices.
//! - Every goal has a `weight` in [0, 1] that blends from the input pose (0, exactly no
//!   change) to the full solution (1).
//!
//! The [`crate::animator`] runs a list of these jobs after blending, before the model
//! matrices and palettes are final ([`crate::animator::IkStep`]).

mod aim;
mod chain;
mod error;
mod foot;
mod look_at;
mod math;
pub(crate) mod pose;
mod two_bone;

pub use aim::{aim, AimAxes, AimCorrection, AimGoal, AimIk};
pub use chain::{
    swing_twist, ChainIk, ChainResult, ChainSettings, ChainSolver, JointLimit, MAX_CHAIN_JOINTS,
};
pub use error::IkError;
pub use foot::{FootPlacement, FootResult, Ground, Leg};
pub use look_at::{LookAtChain, LookAtCorrection, MAX_LOOK_AT_JOINTS};
pub use pose::{apply_correction, apply_correction_soa, descendants, update_model};
pub use two_bone::{
    mid_axis_from_pose, two_bone, TwoBoneCorrection, TwoBoneGoal, TwoBoneIk, TwoBoneSettings,
};

use crate::skeleton::{JointIndex, Skeleton, NO_PARENT};

/// Whether `ancestor` is `joint` or one of its ancestors.
pub(crate) fn is_ancestor(skeleton: &Skeleton, ancestor: JointIndex, joint: JointIndex) -> bool {
    let parents = skeleton.parents();
    let mut j = joint;
    // Parents come first, so the walk ends in at most `joint` steps.
    while j != NO_PARENT {
        if j == ancestor {
            return true;
        }
        j = parents[j as usize];
    }
    false
}

/// Checks that `child` is a strict descendant of `parent`.
pub(crate) fn check_descendant(
    what: &'static str,
    skeleton: &Skeleton,
    parent: JointIndex,
    child: JointIndex,
) -> Result<(), IkError> {
    if parent != child && is_ancestor(skeleton, parent, child) {
        Ok(())
    } else {
        Err(IkError::NotInChain {
            what,
            parent,
            child,
            relation: "a descendant",
        })
    }
}

#[cfg(test)]
mod tests;
