//! The error of the IK jobs' set-up: what [`super::TwoBoneIk::new`] and the other
//! constructors report when given joints or settings they cannot use.

use crate::skeleton::JointIndex;

/// Why an IK job could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// A joint index is not in the skeleton.
    #[error("{what}: joint {joint} is out of range (the skeleton has {count} joints)")]
    JointOutOfRange {
        /// Which joint of the job.
        what: &'static str,
        /// The index given.
        joint: JointIndex,
        /// Joints in the skeleton.
        count: usize,
    },
    /// Two joints of a chain are not ancestor and descendant (or not parent and child
    /// where the job needs direct links).
    #[error("{what}: joint {child} is not {relation} of joint {parent}")]
    NotInChain {
        /// Which pair of the job.
        what: &'static str,
        /// The joint that should be higher in the hierarchy.
        parent: JointIndex,
        /// The joint that should be below it.
        child: JointIndex,
        /// "a descendant" or "a child".
        relation: &'static str,
    },
    /// A vector that must be unit length is not (within 1e-3).
    #[error("{what}: {value:?} is not a unit vector")]
    NotNormalized {
        /// Which setting.
        what: &'static str,
        /// Its value.
        value: [f32; 3],
    },
    /// A setting is not a finite number or is outside its range.
    #[error("{what}: {reason}")]
    Invalid {
        /// Which setting.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// Checks that `joint` is a joint of a skeleton of `count` joints.
pub(crate) fn check_joint(
    what: &'static str,
    joint: JointIndex,
    count: usize,
) -> Result<(), IkError> {
    if (joint as usize) < count {
        Ok(())
    } else {
        Err(IkError::JointOutOfRange { what, joint, count })
    }
}

/// Checks that `v` is finite and unit length within 1e-3.
pub(crate) fn check_unit(what: &'static str, v: glam::Vec3) -> Result<(), IkError> {
    if v.is_finite() && (v.length_squared() - 1.0).abs() <= 2e-3 {
        Ok(())
    } else {
        Err(IkError::NotNormalized {
            what,
            value: v.to_array(),
        })
    }
}

/// Checks that `x` is finite.
pub(crate) fn check_finite(what: &'static str, x: f32) -> Result<(), IkError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(IkError::Invalid {
            what,
            reason: format!("{x} is not a finite number"),
        })
    }
}
