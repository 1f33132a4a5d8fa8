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

/// The inverse of `m`, or `None` where it is singular (zero scale) or not finite.
#[inline(always)]
pub(crate) fn inverse(m: &Affine3A) -> Option<Affine3A> {
    let m3 = &m.matrix3;
    let det = m3.determinant();
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    Some(m.inverse())
}

/// The inverse of a 3×3 matrix, or `None` where it is singular.
#[inline(always)]
pub(crate) fn inverse3(m: &Mat3A) -> Option<Mat3A> {
    let det = m.determinant();
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    Some(m.inverse())
}

/// The shortest rotation taking the direction of `from` onto the direction of `to`
/// (neither need be unit length); identity where either is zero. Opposite vectors turn
/// half a turn about `fallback_axis` when it is perpendicular to `from`, else about any
/// axis perpendicular to `from`.
#[inline(always)]
pub(crate) fn arc(from: Vec3A, to: Vec3A, fallback_axis: Vec3A) -> Quat {
    let l2 = from.length_squared() * to.length_squared();
    if l2 == 0.0 || !l2.is_finite() {
        return Quat::IDENTITY;
    }
    let l = l2.sqrt();
    let w = l + from.dot(to);
    // `w / l` is 1 + cos(angle): below 1e-6 the vectors are opposite within ~1.4e-3 rad and
    // their cross product no longer gives a reliable axis.
    if w <= 1e-6 * l {
        let a = fallback_axis - from * (fallback_axis.dot(from) / from.length_squared());
        let a = if a.length_squared() > 1e-12 * fallback_axis.length_squared().max(1e-30) {
            a.normalize()
        } else {
            Vec3A::from(glam::Vec3::from(from).any_orthonormal_vector())
        };
        return Quat::from_xyzw(a.x, a.y, a.z, 0.0);
    }
    let c = from.cross(to);
    Quat::from_xyzw(c.x, c.y, c.z, w).normalize()
}

/// The rotation about unit `axis` by the angle of cosine `cos` and sine `sin` (the pair
/// need only be proportional to them): half-angle form `(axis·sin, 1 + cos)`, normalized.
#[inline(always)]
pub(crate) fn axis_cos_sin(axis: Vec3A, cos: f32, sin: f32) -> Quat {
    let r = (cos * cos + sin * sin).sqrt();
    if r == 0.0 {
        return Quat::IDENTITY;
    }
    let w = r + cos;
    if w <= 1e-7 * r {
        return Quat::from_xyzw(axis.x, axis.y, axis.z, 0.0);
    }
    let v = axis * sin;
    Quat::from_xyzw(v.x, v.y, v.z, w).normalize()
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
