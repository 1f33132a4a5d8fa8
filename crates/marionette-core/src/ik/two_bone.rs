//! Two-bone IK (hip–knee–ankle, shoulder–elbow–wrist): rotation corrections of the start
//! and middle joints that bring the end joint onto a target.
//!
//! The parameters are those of ozz-animation's `IKTwoBoneJob` (target, pole, twist,
//! soften, weight, mid axis); the solution is analytic. Everything is solved in the start
//! joint's space, so the start correction comes out directly in the form the pose needs
//! (`local.rotation * correction`), and no trigonometric function is evaluated unless a
//! twist is asked for: the middle joint's angle change is built from the cosines and sines
//! of the law of cosines in factored form, quaternions from half-angle forms.

use glam::{Affine3A, Mat4, Quat, Vec3, Vec3A, Vec4};

use super::error::{check_finite, check_joint, check_unit, IkError};
use super::math::{
    affine, arc_with_len, axis_cos_sin, dot4, frame_turn, inverse, inverse3, load3, rotate_cos_sin,
    sqrt4, transpose_mul, turn_about, weighted,
};
use crate::skeleton::{JointIndex, Skeleton};

/// What the game asks of a two-bone chain this frame (model space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoBoneGoal {
    /// Where the end joint should be, model space.
    pub target: Vec3,
    /// Model-space direction the middle joint should point to: it ends in the half-plane
    /// spanned by `target − start` and `pole` (undefined where the two are parallel).
    pub pole: Vec3,
    /// Rotation of the whole chain about the start → target axis, radians (0 = none).
    pub twist_rad: f32,
    /// Blend from no correction (0) to full IK (1); clamped to [0, 1].
    pub weight: f32,
}

impl TwoBoneGoal {
    /// Full-weight goal with no twist.
    #[must_use]
    pub fn new(target: Vec3, pole: Vec3) -> Self {
        TwoBoneGoal {
            target,
            pole,
            twist_rad: 0.0,
            weight: 1.0,
        }
    }
}

/// The result of a two-bone solve: local rotation corrections, to be multiplied on the
/// right of each joint's local rotation (`local.rotation * start`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoBoneCorrection {
    /// Correction of the start joint (hip, shoulder).
    pub start: Quat,
    /// Correction of the middle joint (knee, elbow).
    pub mid: Quat,
    /// Whether the end joint reaches the target: the target lies between `|a − b|` and the
    /// softened chain length `soften · (a + b)` from the start, and the weight is 1.
    pub reached: bool,
}

impl TwoBoneCorrection {
    /// No correction.
    pub const NONE: TwoBoneCorrection = TwoBoneCorrection {
        start: Quat::IDENTITY,
        mid: Quat::IDENTITY,
        reached: false,
    };
}

/// Settings of a chain that do not change from frame to frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoBoneSettings {
    /// The middle joint's hinge axis in its own local space, unit length: a positive
    /// rotation about it opens the angle between the two bones, which sets the side the
    /// chain bends to when it starts straight.
    pub mid_axis: Vec3,
    /// Distance ratio of the chain length from which the chain falls gradually behind the
    /// target instead of snapping straight, in [0, 1] (1 = no softening).
    pub soften: f32,
}

impl Default for TwoBoneSettings {
    /// Mid axis +Z, no softening (ozz's defaults).
    fn default() -> Self {
        TwoBoneSettings {
            mid_axis: Vec3::Z,
            soften: 1.0,
        }
    }
}

impl TwoBoneSettings {
    /// Checks the settings once: `mid_axis` unit length, `soften` a finite number.
    pub fn validate(&self) -> Result<(), IkError> {
        check_unit("two-bone mid_axis", self.mid_axis)?;
        check_finite("two-bone soften", self.soften)
    }
}

/// A two-bone chain of a skeleton, checked once: the start is an ancestor of the middle
/// joint, the middle joint an ancestor of the end (joints between them stay as they are).
#[derive(Clone, Debug, PartialEq)]
pub struct TwoBoneIk {
    /// Start joint (hip, shoulder).
    pub start: JointIndex,
    /// Middle joint (knee, elbow).
    pub mid: JointIndex,
    /// End joint (ankle, wrist): the one brought to the target.
    pub end: JointIndex,
    settings: TwoBoneSettings,
}

impl TwoBoneIk {
    /// Sets up the chain `start → mid → end` of `skeleton` with `settings`.
    pub fn new(
        skeleton: &Skeleton,
        start: JointIndex,
        mid: JointIndex,
        end: JointIndex,
        settings: TwoBoneSettings,
    ) -> Result<Self, IkError> {
        let n = skeleton.joint_count();
        check_joint("two-bone start", start, n)?;
        check_joint("two-bone mid", mid, n)?;
        check_joint("two-bone end", end, n)?;
        super::check_descendant("two-bone start → mid", skeleton, start, mid)?;
        super::check_descendant("two-bone mid → end", skeleton, mid, end)?;
        settings.validate()?;
        Ok(TwoBoneIk {
            start,
            mid,
            end,
            settings,
        })
    }

    /// The settings given at construction.
    #[must_use]
    pub fn settings(&self) -> &TwoBoneSettings {
        &self.settings
    }

    /// Solves against `model` (model-space matrices of every joint, from the pose the
    /// corrections will be applied to). Cannot fail; a non-finite goal gives no correction.
    ///
    /// # Panics
    /// If `model` holds fewer matrices than the chain's joints need (it is the skeleton's).
    #[must_use]
    pub fn solve(&self, model: &[Mat4], goal: &TwoBoneGoal) -> TwoBoneCorrection {
        two_bone(
            &model[self.start as usize],
            &model[self.mid as usize],
            &model[self.end as usize],
            &self.settings,
            goal,
        )
    }
}

/// The middle joint's hinge axis (its own local space, unit) for the chain posed as
/// `start`, `mid`, `end` (model matrices): the normal of the bones' plane where the chain
/// is bent by more than about 0.5°, else the normal that bends it towards model-space
/// `pole`. `None` where neither is defined (zero bones, pole along the chain, singular
/// matrices). Use it on the rest pose (or a reference pose) to set up
/// [`TwoBoneSettings::mid_axis`].
#[must_use]
pub fn mid_axis_from_pose(start: &Mat4, mid: &Mat4, end: &Mat4, pole: Vec3) -> Option<Vec3> {
    let (s, m, e) = (
        start.w_axis.truncate(),
        mid.w_axis.truncate(),
        end.w_axis.truncate(),
    );
    let (u, v) = (s - m, e - m);
    let n = u.cross(v);
    let ab = u.length() * v.length();
    let axis_ms = if ab > 0.0 && n.length() > 1e-2 * ab {
        n
    } else {
        let d = e - s;
        let p = pole - d * (pole.dot(d) / d.length_squared().max(f32::MIN_POSITIVE));
        d.cross(p)
    };
    let inv = inverse3(&affine(mid).matrix3)?;
    let local = Vec3::from(inv * Vec3A::from(axis_ms));
    let l = local.length();
    (l.is_finite() && l > 1e-12).then(|| local / l)
}

/// The two-bone kernel on the model matrices of the three joints (ozz's `IKTwoBoneJob`
/// inputs); `settings` must have passed [`TwoBoneSettings::validate`].
///
/// The middle joint's correction turns about the bones' plane normal (oriented like
/// `mid_axis`, which is used itself where the bones are aligned), so the chain's plane
/// stays exact even where `mid_axis` is not quite perpendicular to the bones. Between
/// the start and the middle joint the hierarchy must be a similarity (rotation and
/// uniform scale), as skeletons are; the start joint itself may be scaled or mirrored.
#[must_use]
pub fn two_bone(
    start: &Mat4,
    mid: &Mat4,
    end: &Mat4,
    settings: &TwoBoneSettings,
    goal: &TwoBoneGoal,
) -> TwoBoneCorrection {
    // Non-finite targets and poles fail the bent solve's checks and meet theirs in the
    // general one.
    if goal.weight.is_nan() || goal.weight <= 0.0 {
        return TwoBoneCorrection::NONE;
    }
    if let Some(c) = solve_bent(start, mid, end, settings, goal) {
        return c;
    }
    solve_general(start, mid, end, settings, goal)
}

/// The common case, a bent chain with a pole off the target line, on a short critical
/// path: the square roots and reciprocals of independent lengths taken four at a time,
/// the middle joint's hinge in its own space straight from the model-space bones, and
/// both corrections assembled from half angles, so that only one packed square root and
/// one packed reciprocal wait on the softened target distance. `None` where a degenerate
/// case needs [`solve_general`] (aligned bones, zero lengths, pole along the target, a
/// start turn near a half turn, singular matrices); the two agree elsewhere to f32
/// rounding.
#[inline(always)]
fn solve_bent(
    start: &Mat4,
    mid: &Mat4,
    end: &Mat4,
    settings: &TwoBoneSettings,
    goal: &TwoBoneGoal,
) -> Option<TwoBoneCorrection> {
    let (sx, sy, sz) = (
        Vec3A::from_vec4(start.x_axis),
        Vec3A::from_vec4(start.y_axis),
        Vec3A::from_vec4(start.z_axis),
    );
    let st = Vec3A::from_vec4(start.w_axis);
    // Model-space offsets from the start.
    let mid_o = Vec3A::from_vec4(mid.w_axis) - st;
    let end_o = Vec3A::from_vec4(end.w_axis) - st;
    let target_o = load3(&goal.target) - st;
    // The bones' plane normal, model space, made exactly perpendicular to the second bone
    // (a normal of nearly aligned bones is only known to f32 rounding over its length,
    // and the middle joint must turn about an axis perpendicular to the bone it moves).
    let (mx, my, mz) = (
        Vec3A::from_vec4(mid.x_axis),
        Vec3A::from_vec4(mid.y_axis),
        Vec3A::from_vec4(mid.z_axis),
    );
    let bone_o = end_o - mid_o;
    let g = end_o.cross(mid_o);
    let g = g - bone_o * (bone_o.dot(g) / bone_o.length_squared());
    // The normal in the middle joint's space, through the transposed frame (its inverse
    // up to a positive scale, the hierarchy between start and middle joint being a
    // similarity), oriented like the mid axis; and in start space, `n = Sᵀg / det`
    // (the normal of the start-space bones, the same direction to rounding).
    let k = transpose_mul(mx, my, mz, g);
    let mid_det = mx.dot(my.cross(mz));
    let sigma = if k.dot(Vec3A::from(settings.mid_axis)) < 0.0 {
        -1.0
    } else {
        1.0
    };
    // Into start space through the adjugate, then 1/det.
    let (c0, c1, c2) = (sy.cross(sz), sz.cross(sx), sx.cross(sy));
    let det = sx.dot(c0);
    if det == 0.0 || !det.is_finite() || mid_det == 0.0 || !mid_det.is_finite() {
        return None;
    }
    let adj = glam::Mat3A::from_cols(c0, c1, c2).transpose();
    let r = 1.0 / det;
    let m = adj.mul_vec3a(mid_o) * r;
    let e = adj.mul_vec3a(end_o) * r;
    let t = adj.mul_vec3a(target_o) * r;
    let pole = adj.mul_vec3a(load3(&goal.pole)) * r;
    let n = transpose_mul(sx, sy, sz, g) * r;
    // The hinge's sign in start space follows the determinant's.
    let sigma_ss = if det < 0.0 { -sigma } else { sigma };

    let v = e - m;
    let reference = t.cross(pole);
    let l2 = dot4([m, v, t, n], [m, v, t, n]);
    let (a2, b2, d0_2, n2) = (l2.x, l2.y, l2.z, l2.w);
    let w2 = dot4([m, reference, pole, k], [v, reference, pole, k]);
    let (mv, ref2, pole2, k2) = (w2.x, w2.y, w2.z, w2.w);
    let ab2 = a2 * b2;
    if !(n2 > 1e-10 * ab2 && d0_2 > 0.0 && ref2 > 1e-12 * d0_2 * pole2 && k2 > 0.0) {
        return None;
    }
    let len = sqrt4(Vec4::new(a2, b2, d0_2, n2));
    let (a, b, d0, n_len) = (len.x, len.y, len.z, len.w);
    let inv = Vec4::ONE / Vec4::new(a, d0, n_len, ref2.sqrt());
    let m_dir = m * inv.x;
    let t_dir = t * inv.y;
    let hinge = n * (sigma_ss * inv.z);
    let p_dir = reference * inv.w;

    // The start turn that takes the mid direction onto the target and the hinge onto
    // the plane normal; the turn about that normal by the triangle's angle at the start
    // follows once the distance is known.
    let q0 = frame_turn(m_dir, hinge, t_dir, p_dir);
    if q0.w < 0.25 {
        return None;
    }
    // p̂ ⊗ q0 (p̂ a pure quaternion), so that (cos, sin)(β/2) combine q0 and it linearly.
    let pq0 = Quat::from_xyzw(p_dir.x, p_dir.y, p_dir.z, 0.0) * Quat::from_vec4(q0);
    let k0_2 = q0.length_squared();

    // Current signed angle θ0 at the middle joint (u = −m, v), as a half-angle pair
    // proportional to (cos, sin)(θ0/2): (ab + u·v, sin·ab) up to 90°, (sin·ab, ab − u·v)
    // beyond.
    let ab = a * b;
    let uv = -mv;
    let sn = sigma_ss * n_len;
    let (h0c, h0s) = if uv >= 0.0 {
        (ab + uv, sn)
    } else {
        (sn, ab - uv)
    };
    let hinge_mid = k * (sigma / k2.sqrt());
    // (cos, sin)(θ1/2 − θ0/2) = C1·(h0c, −h0s) + S1·(h0s, h0c).
    let z1 = (hinge_mid * -h0s).extend(h0c);
    let z2 = (hinge_mid * h0c).extend(h0s);
    let h0_2 = h0c * h0c + h0s * h0s;

    // Softened distance (ozz's 1 − 3⁴/(α + 3)⁴ approach to the full length), branch-free:
    // d = chain − 81·ds⁵ / (d0 − soften_len + 3·ds)⁴.
    let chain = a + b;
    let diff = (a - b).abs();
    let soften_len = chain * settings.soften.clamp(0.0, 1.0);
    let ds = chain - soften_len;
    let x = d0 - soften_len + 3.0 * ds;
    let x2 = x * x;
    let ds2 = ds * ds;
    let softened = chain - 81.0 * ds2 * ds2 * ds / (x2 * x2);
    let d = if d0 > soften_len && ds > 0.0 {
        softened
    } else {
        d0
    };
    let reached = d0 <= soften_len && d0 > diff && goal.weight >= 1.0;

    // Half angles from the law of cosines in factored form, each up to the common factor
    // 2·sqrt(ab) (mid) or 2·sqrt(aL) (start) that the final normalization removes:
    // 4ab·cos²(θ1/2) = (a + b)² − d², 4ab·sin²(θ1/2) = d² − (a − b)², and at the start
    // 4aL·cos²(β/2) = (a + L)² − b², 4aL·sin²(β/2) = b² − (a − L)².
    let ab4 = 4.0 * ab;
    let p = ((chain - d) * (chain + d)).max(0.0).min(ab4);
    let q = ((d - diff) * (d + diff)).max(0.0).min(ab4);
    let l = d.max(diff).min(chain);
    let cb = ((a + l - b) * (a + l + b)).max(0.0);
    let sb = ((b - a + l) * (b + a - l)).max(0.0);
    let half = sqrt4(Vec4::new(p, q, cb, sb));
    let norm = Vec4::ONE / sqrt4(Vec4::new((p + q) * h0_2, (cb + sb) * k0_2, 1.0, 1.0));
    let mid_rot = Quat::from_vec4((z1 * half.x + z2 * half.y) * norm.x);
    let mut start_rot = Quat::from_vec4((q0 * half.z + Vec4::from(pq0) * half.w) * norm.y);
    if !(norm.x > 0.0 && norm.y > 0.0 && norm.x.max(norm.y) < f32::INFINITY) {
        return None;
    }
    if goal.twist_rad != 0.0 {
        start_rot = Quat::from_axis_angle(Vec3::from(t_dir), goal.twist_rad) * start_rot;
    }
    Some(TwoBoneCorrection {
        start: weighted(start_rot, goal.weight),
        mid: weighted(mid_rot, goal.weight),
        reached,
    })
}

/// Every case, degenerate ones included: the chain solved in the start joint's space
/// from full inverses.
#[cold]
#[inline(never)]
fn solve_general(
    start: &Mat4,
    mid: &Mat4,
    end: &Mat4,
    settings: &TwoBoneSettings,
    goal: &TwoBoneGoal,
) -> TwoBoneCorrection {
    if !goal.target.is_finite() || !goal.pole.is_finite() {
        return TwoBoneCorrection::NONE;
    }
    let start = affine(start);
    let mid = affine(mid);
    let Some(inv_start) = inverse(&start) else {
        return TwoBoneCorrection::NONE;
    };
    let Some(inv_mid3) = inverse3(&mid.matrix3) else {
        return TwoBoneCorrection::NONE;
    };
    let end_pos = Vec3A::from_vec4(end.w_axis);
    solve_ss(&start, &mid, &inv_start, &inv_mid3, end_pos, settings, goal)
}

/// The solve in start space (`_ss`); `inv_mid3` maps model-space directions into the
/// middle joint's space.
#[inline(always)]
fn solve_ss(
    start: &Affine3A,
    mid: &Affine3A,
    inv_start: &Affine3A,
    inv_mid3: &glam::Mat3A,
    end_pos: Vec3A,
    settings: &TwoBoneSettings,
    goal: &TwoBoneGoal,
) -> TwoBoneCorrection {
    let mid_ss = inv_start.transform_point3a(mid.translation);
    let end_ss = inv_start.transform_point3a(end_pos);
    let target_ss = inv_start.transform_point3a(Vec3A::from(goal.target));
    let pole_ss = inv_start.transform_vector3a(Vec3A::from(goal.pole));
    // The mid axis in start space: the mid joint's frame into model, then into start.
    let axis_ss = inv_start
        .matrix3
        .mul_vec3a(mid.matrix3.mul_vec3a(Vec3A::from(settings.mid_axis)));

    // Bones: u = mid → start, v = mid → end.
    let u = -mid_ss;
    let v = end_ss - mid_ss;
    let (a2, b2) = (u.length_squared(), v.length_squared());
    let ab2 = a2 * b2;
    let n = u.cross(v);
    let n2 = n.length_squared();
    let d0_2 = target_ss.length_squared();
    let (a, b, d0, n_len) = (a2.sqrt(), b2.sqrt(), d0_2.sqrt(), n2.sqrt());
    let ab = a * b;
    let chain = a + b;

    // Softened target distance (ozz's 1 − 3⁴/(α + 3)⁴ approach to the full length).
    let soften_len = chain * settings.soften.clamp(0.0, 1.0);
    let ds = chain - soften_len;
    let (target_ss, d) = if d0 > soften_len && d0 > 0.0 && ds > 0.0 {
        let alpha = (d0 - soften_len) / ds;
        let op = alpha + 3.0;
        let op2 = op * op;
        let ratio = 81.0 / (op2 * op2);
        let d = soften_len + ds - ds * ratio;
        (target_ss * (d / d0), d)
    } else {
        (target_ss, d0)
    };
    let reached = d0 <= soften_len && d0 > (a - b).abs() && goal.weight >= 1.0;

    // Middle joint: from its current signed angle θ0 (about the hinge h) to the angle θ1
    // the law of cosines gives for distance d.
    let (hinge, c0, s0, c1, s1) = if ab2 > 0.0 {
        let hinge = if n2 > 1e-10 * ab2 {
            let sign = if n.dot(axis_ss) < 0.0 { -1.0 } else { 1.0 };
            n * (sign / n_len)
        } else {
            axis_ss.normalize_or_zero()
        };
        let inv_2ab = 0.5 / ab;
        let c0 = u.dot(v) / ab;
        let s0 = hinge.dot(n) / ab;
        // 1 + cos θ1 = ((a + b)² − d²) / 2ab and 1 − cos θ1 = (d² − (a − b)²) / 2ab: the
        // factored forms keep sin θ1 exact near a straight or folded chain.
        let one_plus = ((chain - d) * (chain + d) * inv_2ab).clamp(0.0, 2.0);
        let diff = (a - b).abs();
        let one_minus = ((d - diff) * (d + diff) * inv_2ab).clamp(0.0, 2.0);
        // cos θ1 from whichever of the two is smaller (the exact one).
        let c1 = if one_plus <= one_minus {
            one_plus - 1.0
        } else {
            1.0 - one_minus
        };
        let s1 = (one_plus * one_minus).max(0.0).sqrt();
        (hinge, c0, s0, c1, s1)
    } else {
        (Vec3A::ZERO, 1.0, 0.0, 1.0, 0.0)
    };
    // Δ = θ1 − θ0.
    let cos_d = c1 * c0 + s1 * s0;
    let sin_d = s1 * c0 - c1 * s0;
    let hinge_ms = inv_mid3
        .mul_vec3a(start.matrix3.mul_vec3a(hinge))
        .normalize_or_zero();
    let mid_rot = if hinge_ms == Vec3A::ZERO {
        Quat::IDENTITY
    } else {
        axis_cos_sin(hinge_ms, cos_d, sin_d)
    };
    let end_final_ss = mid_ss + rotate_cos_sin(hinge, cos_d, sin_d, v);

    // Start joint: the end onto the target, then the chain's plane about start → target
    // so that its normal is target × pole (the middle joint on the pole's side).
    // |end_final| is d where the triangle closes, else the nearest of |a − b|, a + b.
    let end_len = d.clamp((a - b).abs(), chain);
    let to_target = arc_with_len(end_final_ss, target_ss, end_len * d, hinge);
    let mut start_rot = to_target;
    let t2 = target_ss.length_squared();
    if t2 > 0.0 {
        let t_axis = target_ss * (1.0 / t2.sqrt());
        let normal = to_target * hinge;
        let reference = target_ss.cross(pole_ss);
        if reference.length_squared() > 1e-12 * t2 * pole_ss.length_squared() {
            start_rot = turn_about(t_axis, normal, reference) * start_rot;
        }
        if goal.twist_rad != 0.0 {
            start_rot = Quat::from_axis_angle(Vec3::from(t_axis), goal.twist_rad) * start_rot;
        }
    }
    TwoBoneCorrection {
        start: weighted(start_rot, goal.weight),
        mid: weighted(mid_rot, goal.weight),
        reached,
    }
}
