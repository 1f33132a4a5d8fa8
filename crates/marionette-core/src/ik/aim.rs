//! Aim / look-at of one joint: the rotation correction that points a joint-space forward
//! axis (from an optional offset) at a model-space target, keeping a joint-space up axis
//! towards a pole (ozz-animation's `IKAimJob` parameters).

use glam::{Mat4, Quat, Vec3, Vec3A, Vec4};

use super::error::{check_finite, check_joint, check_unit, IkError};
use super::math::{
    affine, arc_with_len, dot4, inverse, load3, rsqrt4, transpose_mul, turn_about, weighted,
    weighted_nonnegative,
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
    frame: Option<AimFrame>,
}

impl AimIk {
    /// Sets up `joint` of `skeleton` to aim with `axes`.
    pub fn new(skeleton: &Skeleton, joint: JointIndex, axes: AimAxes) -> Result<Self, IkError> {
        check_joint("aim joint", joint, skeleton.joint_count())?;
        axes.validate()?;
        Ok(AimIk {
            joint,
            axes,
            frame: AimFrame::new(&axes),
        })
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
        let joint = &model[self.joint as usize];
        match &self.frame {
            Some(frame) => aim_framed(joint, frame, &self.axes, goal),
            None => aim_general(joint, &self.axes, goal),
        }
    }
}

/// The aim kernel on the joint's model matrix; `axes` must have passed
/// [`AimAxes::validate`]. Solved in joint space, so any scale or mirror of the joint is
/// honoured.
#[must_use]
pub fn aim(joint: &Mat4, axes: &AimAxes, goal: &AimGoal) -> AimCorrection {
    match AimFrame::new(axes) {
        Some(frame) => aim_framed(joint, &frame, axes, goal),
        None => aim_general(joint, axes, goal),
    }
}

/// The joint-space frame an aim turns from, where there is no offset and up is off the
/// forward axis: forward `f0`, the up plane's normal `f1 = unit(up × forward)` and
/// `f2 = f0 × f1`; kept as the splatted entries `c[i][j] = fᵢ[j]`, so that the rotation
/// `R = Σ gᵢ fᵢᵀ` onto a target frame `g` is nine multiplies and six adds.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AimFrame {
    c: [[Vec3A; 3]; 3],
}

impl AimFrame {
    fn new(axes: &AimAxes) -> Option<AimFrame> {
        let forward = Vec3A::from(axes.forward);
        let up = Vec3A::from(axes.up);
        let n_up = up.cross(forward);
        let ok = axes.offset == Vec3::ZERO
            && n_up.length_squared() > 1e-12 * up.length_squared() * forward.length_squared();
        ok.then(|| {
            let f0 = forward.normalize();
            let f1 = n_up.normalize();
            let f = [f0, f1, f0.cross(f1)];
            AimFrame {
                c: f.map(|fi| [Vec3A::splat(fi.x), Vec3A::splat(fi.y), Vec3A::splat(fi.z)]),
            }
        })
    }
}

/// The common case on a short path, for a joint whose matrix is a similarity: the target
/// direction and the pole plane's normal into joint space through the transposed matrix
/// (no inverse), the rotation from the joint's [`AimFrame`] onto the target's frame, and
/// its quaternion from the best conditioned column of `4·q·qᵀ` (Shepperd's method,
/// branch-free), of unit length to within 1e-6 (1e-5, and turned as far off, for a joint
/// only similar to within the tolerance below). [`aim_general`] decides the rest: the
/// target on the joint, the pole along the target, joints scaled non-uniformly, singular
/// or non-finite joints, non-finite goals.
#[inline(always)]
fn aim_framed(joint: &Mat4, frame: &AimFrame, axes: &AimAxes, goal: &AimGoal) -> AimCorrection {
    match aim_framed_checked(joint, frame, goal) {
        Some(c) => c,
        None => aim_general(joint, axes, goal),
    }
}

#[inline(always)]
fn aim_framed_checked(joint: &Mat4, frame: &AimFrame, goal: &AimGoal) -> Option<AimCorrection> {
    let (jx, jy, jz) = (
        Vec3A::from_vec4(joint.x_axis),
        Vec3A::from_vec4(joint.y_axis),
        Vec3A::from_vec4(joint.z_axis),
    );
    // A similarity (rotation, uniform scale s, maybe a mirror), as skeletons' joints are:
    // Jᵀ = s²·J⁻¹, so joint-space directions are Jᵀ of model-space ones and joint-space
    // lengths s times model-space ones, neither waiting for an inverse. Columns equal in
    // length and perpendicular within 1e-5 of s²; other joints take the general solve.
    let s2 = jx.length_squared();
    let gram = dot4([jy, jz, jx, jy], [jy, jz, jy, jz]);
    let off = (gram - Vec4::new(s2, s2, 0.0, 0.0))
        .abs()
        .max_element()
        .max(jz.dot(jx).abs());
    let det = jx.dot(jy.cross(jz));
    if !(s2 > 0.0 && s2 < f32::INFINITY && off <= 1e-5 * s2 && det != 0.0) {
        return None;
    }
    let sign = 1.0f32.copysign(det);
    let to_target = load3(&goal.target) - Vec3A::from_vec4(joint.w_axis);
    let t = transpose_mul(jx, jy, jz, to_target);
    // The pole plane's normal `Jᵀpole × Jᵀw = det(Jᵀ)·J⁻¹(pole × w)`, in direction
    // sign(det)·Jᵀ(pole × w).
    let n_model = load3(&goal.pole).cross(to_target);
    let n = transpose_mul(jx, jy, jz, n_model) * sign;
    let tn = t.cross(n);
    let pole2 = goal.pole.length_squared();
    let l2 = dot4(
        [to_target, n_model, to_target, to_target],
        [to_target, n_model, to_target, to_target],
    );
    let (to_target2, n_model2) = (l2.x, l2.y);
    if !(to_target2 > 0.0 && n_model2 > 1e-12 * pole2 * to_target2 && n_model2 < f32::INFINITY) {
        return None;
    }
    let l2 = l2 * s2;
    // The target frame (t, n, t × n), unit; R = Σ gᵢ fᵢᵀ takes the joint's frame onto it.
    let inv = rsqrt4(l2);
    let g = [t * inv.x, n * inv.y, tn * (inv.x * inv.y)];
    let c = &frame.c;
    let col = |j: usize| g[0] * c[0][j] + g[1] * c[1][j] + g[2] * c[2][j];
    let (r0, r1, r2) = (col(0), col(1), col(2));
    // Rᵢⱼ = rⱼ[i].
    let tr = r0.x + r1.y + r2.z;
    let diag = Vec4::new(
        1.0 + 2.0 * r0.x - tr,
        1.0 + 2.0 * r1.y - tr,
        1.0 + 2.0 * r2.z - tr,
        1.0 + tr,
    );
    let (s01, s02, s12) = (r0.y + r1.x, r0.z + r2.x, r1.z + r2.y);
    let (vx, vy, vz) = (r1.z - r2.y, r2.x - r0.z, r0.y - r1.x);
    // The largest diagonal (≥ 1, as they sum to 4) as 0/1 weights rather than branches:
    // which one wins changes from call to call.
    let flag = |b: bool| f32::from(u8::from(b));
    let high = flag(diag.z.max(diag.w) > diag.x.max(diag.y));
    let odd_lo = flag(diag.y > diag.x);
    let odd = odd_lo + high * (flag(diag.w > diag.z) - odd_lo);
    let pick = Vec4::new(
        (1.0 - high) * (1.0 - odd),
        (1.0 - high) * odd,
        high * (1.0 - odd),
        high * odd,
    );
    let column = Vec4::new(diag.x, s01, s02, vx) * pick.x
        + Vec4::new(s01, diag.y, s12, vy) * pick.y
        + Vec4::new(s02, s12, diag.z, vz) * pick.z
        + Vec4::new(vx, vy, vz, diag.w) * pick.w;
    // Column j is 4·qⱼ·q: over ±2·sqrt(4qⱼ²), the sign making w non-negative (the lanes
    // not picked raised off zero, so that their reciprocals stay finite).
    let scale =
        (rsqrt4(diag.max(Vec4::splat(0.25))) * pick).element_sum() * 0.5f32.copysign(column.w);
    let mut q = Quat::from_vec4(column * scale);
    if goal.twist_rad != 0.0 {
        q = Quat::from_axis_angle(Vec3::from(g[0]), goal.twist_rad) * q;
    }
    Some(AimCorrection {
        rotation: weighted_nonnegative(q, goal.weight),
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
