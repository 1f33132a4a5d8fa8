//! A look-at chain: head, neck and spine share one aim, each joint turning by its weight
//! and passing the rest of the work to the joint below (ozz's look-at sample).

use glam::{Mat4, Quat, Vec3A};

use super::aim::{aim, AimAxes, AimGoal};
use super::error::{check_finite, check_joint, IkError};
use super::math::{affine, inverse};
use crate::skeleton::{JointIndex, Skeleton};

/// Most joints of a [`LookAtChain`].
pub const MAX_LOOK_AT_JOINTS: usize = 8;

/// Head + neck + spine aiming together, checked once.
#[derive(Clone, Debug, PartialEq)]
pub struct LookAtChain {
    joints: Vec<JointIndex>,
    weights: Vec<f32>,
    axes: AimAxes,
}

/// The corrections of a look-at chain, one per joint in the chain's order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LookAtCorrection {
    /// Local rotation correction of each joint (`local.rotation * rotations[i]`); entries
    /// past the chain's length are identity.
    pub rotations: [Quat; MAX_LOOK_AT_JOINTS],
    /// Whether the last joint's aim could be solved (see [`super::AimCorrection`]).
    pub reached: bool,
}

impl LookAtChain {
    /// Sets up `joints` (the aiming joint first, e.g. head, then neck, spine…: each an
    /// ancestor of the one before) with a weight in [0, 1] each (the share of the
    /// remaining correction that joint takes; give the last 1 for the chain to aim fully)
    /// and the first joint's `axes`.
    pub fn new(
        skeleton: &Skeleton,
        joints: &[JointIndex],
        weights: &[f32],
        axes: AimAxes,
    ) -> Result<Self, IkError> {
        if joints.is_empty() || joints.len() > MAX_LOOK_AT_JOINTS {
            return Err(IkError::Invalid {
                what: "look-at joints",
                reason: format!(
                    "{} joints; a chain has 1 to {MAX_LOOK_AT_JOINTS}",
                    joints.len()
                ),
            });
        }
        if weights.len() != joints.len() {
            return Err(IkError::Invalid {
                what: "look-at weights",
                reason: format!("{} weights for {} joints", weights.len(), joints.len()),
            });
        }
        for &j in joints {
            check_joint("look-at joint", j, skeleton.joint_count())?;
        }
        for w in joints.windows(2) {
            super::check_descendant("look-at chain", skeleton, w[1], w[0])?;
        }
        for &w in weights {
            check_finite("look-at weight", w)?;
            if !(0.0..=1.0).contains(&w) {
                return Err(IkError::Invalid {
                    what: "look-at weight",
                    reason: format!("{w} is outside [0, 1]"),
                });
            }
        }
        axes.validate()?;
        Ok(LookAtChain {
            joints: joints.to_vec(),
            weights: weights.to_vec(),
            axes,
        })
    }

    /// The first joint's axes given at construction.
    #[must_use]
    pub fn axes(&self) -> &AimAxes {
        &self.axes
    }

    /// The chain's joints, aiming joint first.
    #[must_use]
    pub fn joints(&self) -> &[JointIndex] {
        &self.joints
    }

    /// Solves against `model` (model matrices of the uncorrected pose); `goal.weight`
    /// scales every joint's weight. Apply `rotations[i]` to `joints()[i]`.
    ///
    /// # Panics
    /// If `model` is shorter than the skeleton it was set up on.
    #[must_use]
    pub fn solve(&self, model: &[Mat4], goal: &AimGoal) -> LookAtCorrection {
        let mut out = LookAtCorrection {
            rotations: [Quat::IDENTITY; MAX_LOOK_AT_JOINTS],
            reached: false,
        };
        let mut axes = self.axes;
        let mut previous: Option<(usize, Quat)> = None;
        for (i, (&joint, &w)) in self.joints.iter().zip(&self.weights).enumerate() {
            let m = &model[joint as usize];
            if let Some((p, correction)) = previous {
                // The previous joint's corrected axes, through model space, into this one's.
                let prev = affine(&model[p]);
                let Some(inv) = inverse(&affine(m)) else {
                    return out;
                };
                let to_ms = |v: Vec3A| prev.transform_vector3a(correction * v);
                axes.forward = (inv.transform_vector3a(to_ms(axes.forward.into())))
                    .normalize_or_zero()
                    .into();
                axes.up = inv.transform_vector3a(to_ms(axes.up.into())).into();
                axes.offset = inv
                    .transform_point3a(
                        prev.transform_point3a(correction * Vec3A::from(axes.offset)),
                    )
                    .into();
            }
            let c = aim(
                m,
                &axes,
                &AimGoal {
                    weight: goal.weight * w,
                    ..*goal
                },
            );
            out.rotations[i] = c.rotation;
            out.reached = c.reached;
            previous = Some((joint as usize, c.rotation));
        }
        out.reached &= goal.weight >= 1.0;
        out
    }
}
