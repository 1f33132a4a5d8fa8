//! Small rotation helpers shared by the IK jobs: no trigonometry, robust at the
//! degenerate cases (zero vectors, opposite vectors, singular matrices).

use glam::{Affine3A, Mat3A, Mat4, Quat, Vec3A};

/// The affine part of a model matrix (its last row is (0, 0, 0, 1) for every joint).
#[inline(always)]
pub(crate) fn affine(m: &Mat4) -> Affine3A {
    Affine3A {
        matrix3: Mat3A::from_cols(
            Vec3A::from_vec4(m.x_axis),
            Vec3A::from_vec4(m.y_axis),
            Vec3A::from_vec4(m.z_axis),
        ),
        translation: Vec3A::from_vec4(m.w_axis),
    }
}

/// The inverse of `m`, or `None` where it is singular (zero scale) or not finite
/// (cofactors computed once for the determinant and the inverse).
#[inline(always)]
pub(crate) fn inverse(m: &Affine3A) -> Option<Affine3A> {
    let inv3 = inverse3(&m.matrix3)?;
    Some(Affine3A {
        matrix3: inv3,
        translation: -(inv3 * m.translation),
    })
}

/// The inverse of a 3×3 matrix, or `None` where it is singular.
#[inline(always)]
pub(crate) fn inverse3(m: &Mat3A) -> Option<Mat3A> {
    let (x, y, z) = (m.x_axis, m.y_axis, m.z_axis);
    let c0 = y.cross(z);
    let det = x.dot(c0);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let r = 1.0 / det;
    // Rows of the inverse are the cofactor columns over the determinant.
    Some(Mat3A::from_cols(c0 * r, z.cross(x) * r, x.cross(y) * r).transpose())
}

/// The shortest rotation taking the direction of `from` onto the direction of `to`
/// (neither need be unit length); identity where either is zero. Exactly opposite vectors
/// turn half a turn about `fallback_axis` made perpendicular to `from` (any perpendicular
/// axis where that is parallel to `from`).
///
/// Half-angle forms without trigonometry: `(from × to, |from||to| + from·to)` for angles up
/// to 90°; beyond, where that sum cancels, the same rotation as a half turn composed with
/// the small remaining angle, `(k·(|from||to| − from·to), |from × to|)` with `k` the unit
/// axis made exactly perpendicular to `from` — accurate to f32 rounding up to opposite
/// vectors.
#[inline(always)]
pub(crate) fn arc(from: Vec3A, to: Vec3A, fallback_axis: Vec3A) -> Quat {
    let l2 = from.length_squared() * to.length_squared();
    arc_with_len(from, to, l2.sqrt(), fallback_axis)
}

/// [`arc`] where the caller knows `l = |from| · |to|` (one square root fewer).
#[inline(always)]
pub(crate) fn arc_with_len(from: Vec3A, to: Vec3A, l: f32, fallback_axis: Vec3A) -> Quat {
    let f2 = from.length_squared();
    let l2 = l * l;
    if l == 0.0 || f2 == 0.0 || !l2.is_finite() {
        return Quat::IDENTITY;
    }
    let dot = from.dot(to);
    let c = from.cross(to);
    if dot >= 0.0 {
        return Quat::from_xyzw(c.x, c.y, c.z, l + dot).normalize();
    }
    let k = c - from * (c.dot(from) / f2);
    let k2 = k.length_squared();
    if k2 <= 1e-14 * l2 {
        // Opposite within f32 rounding.
        let a = fallback_axis - from * (fallback_axis.dot(from) / f2);
        let a = if a.length_squared() > 1e-12 * fallback_axis.length_squared() && a != Vec3A::ZERO {
            a.normalize()
        } else {
            Vec3A::from(glam::Vec3::from(from).any_orthonormal_vector())
        };
        return Quat::from_xyzw(a.x, a.y, a.z, 0.0);
    }
    let kn = k2.sqrt();
    let v = k * ((l - dot) / kn);
    Quat::from_xyzw(v.x, v.y, v.z, kn).normalize()
}

/// The rotation about unit `axis` by the angle of cosine `cos` and sine `sin` (the pair
/// need only be proportional to them): half-angle form `(axis·sin, r + cos)` up to 90°,
/// `(axis·(r − cos), sin)` beyond (the same rotation, without the cancellation of
/// `r + cos` near a half turn).
#[inline(always)]
pub(crate) fn axis_cos_sin(axis: Vec3A, cos: f32, sin: f32) -> Quat {
    let r = (cos * cos + sin * sin).sqrt();
    if r == 0.0 {
        return Quat::IDENTITY;
    }
    if cos >= 0.0 {
        let v = axis * sin;
        Quat::from_xyzw(v.x, v.y, v.z, r + cos).normalize()
    } else {
        let v = axis * (r - cos);
        Quat::from_xyzw(v.x, v.y, v.z, sin).normalize()
    }
}

/// The rotation about unit `axis` that turns `from` onto the direction of `to`, both
/// perpendicular to `axis` (identity where either is zero).
#[inline(always)]
pub(crate) fn turn_about(axis: Vec3A, from: Vec3A, to: Vec3A) -> Quat {
    axis_cos_sin(axis, from.dot(to), axis.dot(from.cross(to)))
}

/// `q` with a non-negative `w` (the same rotation), so that a blend with identity takes the
/// short way.
#[inline(always)]
pub(crate) fn positive_w(q: Quat) -> Quat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// `identity → q` by `weight` (normalized lerp on the short way); `weight` ≥ 1 gives `q`,
/// ≤ 0 (or NaN) identity.
#[inline(always)]
pub(crate) fn weighted(q: Quat, weight: f32) -> Quat {
    let q = positive_w(q);
    if weight >= 1.0 {
        q
    } else if weight > 0.0 {
        Quat::IDENTITY.lerp(q, weight)
    } else {
        Quat::IDENTITY
    }
}

/// Rotates `v` about unit `axis` by the angle of cosine `cos` and sine `sin` (Rodrigues).
#[inline(always)]
pub(crate) fn rotate_cos_sin(axis: Vec3A, cos: f32, sin: f32, v: Vec3A) -> Vec3A {
    v * cos + axis.cross(v) * sin + axis * (axis.dot(v) * (1.0 - cos))
}
