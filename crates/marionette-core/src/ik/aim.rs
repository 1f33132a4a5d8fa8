//! Aim / look-at of one joint: the rotation correction that points a joint-space forward
//! axis (from an optional offset) at a model-space target, keeping a joint-space up axis
//! towards a pole (ozz-animation's `IKAimJob` parameters).

use glam::{Mat3A, Mat4, Quat, Vec3, Vec3A};

use super::error::{check_finite, check_joint, check_unit, IkError};
use super::math::{
    affine, arc_with_len, dot4, frame_turn_any, inverse, rsqrt4, turn_about, weighted,
};
use crate::skeleton::{JointIndex, Skeleton};

/// What the game asks of an aiming joint this frame (model space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AimGoal {
    /// The point to aim at, model space.
    pub target: Vec3,
    /// Model-space direction the joint's up axis should point to: it ends in the half-plane
    /// spanned by the aim direction and `pole`.
    pub pole: Vec3,
    /// Rotation about the aim direction, radians (0 = none).
    pub twist_rad: f32,
    /// Blend from no correction (0) to full aim (1); clamped to [0, 1].
    pub weight: f32,
}

impl AimGoal {
    /// Full-weight goal with no twist.
    #[must_use]
    pub fn new(target: Vec3, pole: Vec3) -> Self {
        AimGoal {
            target,
            pole,
            twist_rad: 0.0,
            weight: 1.0,
        }
    }
}

/// The joint-space axes of an aiming joint, fixed for a skeleton.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AimAxes {
    /// The axis to point at the target, joint space, unit length.
    pub forward: Vec3,
    /// The axis kept towards the pole, joint space (any length; zero = no up constraint).
    pub up: Vec3,
    /// The point that aims (an eye, a muzzle), joint space: the ray from it along
    /// `forward` passes through the target.
    pub offset: Vec3,
}

impl Default for AimAxes {
    /// Forward +X, up +Y, no offset (ozz's defaults).
    fn default() -> Self {
        AimAxes {
            forward: Vec3::X,
            up: Vec3::Y,
            offset: Vec3::ZERO,
        }
    }
}

impl AimAxes {
    /// Checks once: `forward` unit length, `up` and `offset` finite.
    pub fn validate(&self) -> Result<(), IkError> {
        check_unit("aim forward", self.forward)?;
        for (what, v) in [("aim up", self.up), ("aim offset", self.offset)] {
            for c in v.to_array() {
                check_finite(what, c)?;
            }
        }
        Ok(())
    }
}

/// The result of an aim solve: a local rotation correction (`local.rotation * rotation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AimCorrection {
    /// Correction of the joint.
    pub rotation: Quat,
    /// False where the target lies inside the sphere the offset sweeps (no direction from
    /// the offset can pass through it) or on the joint.
    pub reached: bool,
}

/// One aiming joint of a skeleton, checked once.
#[derive(Clone, Debug, PartialEq)]
pub struct AimIk {
    /// The joint that turns.
    pub joint: JointIndex,
    axes: AimAxes,
}

impl AimIk {
    /// Sets up `joint` of `skeleton` to aim with `axes`.
    pub fn new(skeleton: &Skeleton, joint: JointIndex, axes: AimAxes) -> Result<Self, IkError> {
        check_joint("aim joint", joint, skeleton.joint_count())?;
        axes.validate()?;
        Ok(AimIk { joint, axes })
    }

    /// The axes given at construction.
    #[must_use]
    pub fn axes(&self) -> &AimAxes {
        &self.axes
    }

    /// Solves against `model` (model-space matrices of every joint). Cannot fail.
    ///
    /// # Panics
    /// If `model` is shorter than the skeleton it was set up on.
    #[must_use]
    pub fn solve(&self, model: &[Mat4], goal: &AimGoal) -> AimCorrection {
        aim(&model[self.joint as usize], &self.axes, goal)
    }
}

/// The aim kernel on the joint's model matrix; `axes` must have passed
/// [`AimAxes::validate`]. Solved in joint space, so any scale or mirror of the joint is
/// honoured.
#[must_use]
pub fn aim(joint: &Mat4, axes: &AimAxes, goal: &AimGoal) -> AimCorrection {
    if let Some(c) = aim_turned(joint, axes, goal) {
        return c;
    }
    aim_general(joint, axes, goal)
}

/// The common case on a short critical path: the target and pole into joint space
/// through the adjugate, and the correction as the one rotation that takes the aim
/// direction and the up plane's normal onto the target direction and the pole plane's
/// normal ([`frame_turn_any`]), with one packed square root and reciprocal for the three
/// lengths. `None` where [`aim_general`] must decide (target inside the offset's sphere
/// or on the joint, up or pole along the aim, a singular or
/// non-finite joint, a non-finite goal); the two agree elsewhere to f32 rounding.
#[inline(always)]
fn aim_turned(joint: &Mat4, axes: &AimAxes, goal: &AimGoal) -> Option<AimCorrection> {
    let (jx, jy, jz) = (
        Vec3A::from_vec4(joint.x_axis),
        Vec3A::from_vec4(joint.y_axis),
        Vec3A::from_vec4(joint.z_axis),
    );
    let (c0, c1, c2) = (jy.cross(jz), jz.cross(jx), jx.cross(jy));
    let det = jx.dot(c0);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    // Joint space up to the positive factor |det| (directions need only the sign).
    let adj = Mat3A::from_cols(c0, c1, c2).transpose();
    let sign = 1.0f32.copysign(det);
    let to_target = adj.mul_vec3a(Vec3A::from(goal.target) - Vec3A::from_vec4(joint.w_axis)) * sign;
    let pole = adj.mul_vec3a(Vec3A::from(goal.pole)) * sign;
    let forward = Vec3A::from(axes.forward);
    let up = Vec3A::from(axes.up);
    let t2 = to_target.length_squared();
    // The aim direction: `forward` itself without an offset, else the point of the ray
    // offset + s·forward at the target's distance from the joint.
    let (aim_dir, t2_ok) = if axes.offset == Vec3::ZERO {
        (forward, t2 > 0.0)
    } else {
        let offset = Vec3A::from(axes.offset);
        let r2 = t2 * (1.0 / (det * det));
        let along = forward.dot(offset);
        let across2 = offset.length_squared() - along * along;
        let dir = offset + forward * ((r2 - across2).max(0.0).sqrt() - along);
        (dir, t2 > 0.0 && across2 <= r2)
    };
    let n_up = up.cross(aim_dir);
    let n_pole = pole.cross(to_target);
    let l2 = dot4(
        [to_target, n_up, n_pole, aim_dir],
        [to_target, n_up, n_pole, aim_dir],
    );
    let (up2, pole2) = (up.length_squared(), pole.length_squared());
    if !(t2_ok && l2.y > 1e-12 * up2 * l2.w && l2.z > 1e-12 * pole2 * t2 && l2.z < f32::INFINITY) {
        return None;
    }
    let inv = rsqrt4(l2);
    let t_dir = to_target * inv.x;
    let q = frame_turn_any(aim_dir * inv.w, n_up * inv.y, t_dir, n_pole * inv.z);
    let mut q = Quat::from_vec4(q);
    if goal.twist_rad != 0.0 {
        q = Quat::from_axis_angle(Vec3::from(t_dir), goal.twist_rad) * q;
    }
    Some(AimCorrection {
        rotation: weighted(q, goal.weight),
        reached: true,
    })
}

/// Every case, degenerate ones included: the solve from the joint's full inverse, the
/// aim direction turned onto the target, then about it towards the pole.
#[cold]
#[inline(never)]
fn aim_general(joint: &Mat4, axes: &AimAxes, goal: &AimGoal) -> AimCorrection {
    let none = AimCorrection {
        rotation: Quat::IDENTITY,
        reached: false,
    };
    if !goal.target.is_finite() || !goal.pole.is_finite() {
        return none;
    }
    let Some(inv) = inverse(&affine(joint)) else {
        return none;
    };
    let to_target = inv.transform_point3a(Vec3A::from(goal.target));
    let r2 = to_target.length_squared();
    let forward = Vec3A::from(axes.forward);
    let offset = Vec3A::from(axes.offset);
    // The aiming direction from the offset: the point of the ray offset + s·forward at the
    // target's distance from the joint (ozz's construction).
    let along = forward.dot(offset);
    let across2 = offset.length_squared() - along * along;
    if across2 > r2 {
        return none;
    }
    let reached = true;
    if r2 == 0.0 {
        return AimCorrection {
            rotation: Quat::IDENTITY,
            reached,
        };
    }
    let aim_dir = offset + forward * ((r2 - across2).sqrt() - along);
    // Both on the sphere of radius |to_target|: |aim_dir| · |to_target| = r².
    let to_dir = arc_with_len(aim_dir, to_target, r2, Vec3A::from(axes.up));
    let mut q = to_dir;
    let t_axis = to_target * (1.0 / r2.sqrt());
    // Up towards the pole: the plane (aim, up) onto the plane (aim, pole).
    let up = to_dir * Vec3A::from(axes.up);
    let pole = inv.transform_vector3a(Vec3A::from(goal.pole));
    let n_up = up.cross(to_target);
    let n_pole = pole.cross(to_target);
    if n_up.length_squared() > 0.0 && n_pole.length_squared() > 0.0 {
        q = turn_about(t_axis, n_up, n_pole) * q;
    }
    if goal.twist_rad != 0.0 {
        q = Quat::from_axis_angle(Vec3::from(t_axis), goal.twist_rad) * q;
    }
    AimCorrection {
        rotation: weighted(q, goal.weight),
        reached,
    }
}
