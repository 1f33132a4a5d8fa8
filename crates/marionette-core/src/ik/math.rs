//! Small rotation helpers shared by the IK jobs: no trigonometry, robust at the
//! degenerate cases (zero vectors, opposite vectors, singular matrices).

use glam::{Affine3A, Mat3A, Mat4, Quat, Vec3A, Vec4};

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
    // A multiply by ±1 rather than a branch on a sign that changes from call to call.
    Quat::from_vec4(Vec4::from(q) * 1.0f32.copysign(q.w))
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

/// [`weighted`] for a `q` whose `w` is already non-negative.
#[inline(always)]
pub(crate) fn weighted_nonnegative(q: Quat, weight: f32) -> Quat {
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

/// Four square roots at once (one packed instruction where the target has one).
#[inline(always)]
pub(crate) fn sqrt4(v: Vec4) -> Vec4 {
    Vec4::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt(), v.w.sqrt())
}

/// Four dot products at once: lane `i` is `a[i] · b[i]` (the products transposed and
/// summed, rather than four horizontal sums).
#[inline(always)]
pub(crate) fn dot4(a: [Vec3A; 4], b: [Vec3A; 4]) -> Vec4 {
    let p = Mat4::from_cols(
        (a[0] * b[0]).extend(0.0),
        (a[1] * b[1]).extend(0.0),
        (a[2] * b[2]).extend(0.0),
        (a[3] * b[3]).extend(0.0),
    )
    .transpose();
    p.x_axis + p.y_axis + p.z_axis
}

/// The unit quaternion of the rotation that takes the orthonormal pair (`f0`, `f1`) onto
/// the orthonormal pair (`g0`, `g1`), unnormalized: `4w · q` from the rotation matrix
/// `Σ gₖ fₖᵀ` (frames completed by `f0 × f1`, `g0 × g1`), whose last lane is `1 + trace`.
/// Accurate where that lane is not small (turns well short of a half turn); the caller
/// checks it and divides by the length.
#[inline(always)]
pub(crate) fn frame_turn(f0: Vec3A, f1: Vec3A, g0: Vec3A, g1: Vec3A) -> Vec4 {
    let (f2, g2) = (f0.cross(f1), g0.cross(g1));
    let d = dot4([f0, f1, f2, f2], [g0, g1, g2, g2]);
    let v = f0.cross(g0) + f1.cross(g1) + f2.cross(g2);
    v.extend(1.0 + d.x + d.y + d.z)
}

/// `(x · g, y · g, z · g)`: `g` through the transpose of the matrix of columns `x`, `y`,
/// `z` (products transposed and summed).
#[inline(always)]
pub(crate) fn transpose_mul(x: Vec3A, y: Vec3A, z: Vec3A, g: Vec3A) -> Vec3A {
    let p = Mat3A::from_cols(x * g, y * g, z * g).transpose();
    p.x_axis + p.y_axis + p.z_axis
}

/// Four reciprocal square roots at once, to a relative error below 5e-7: the hardware
/// estimate (SSE `rsqrtps`, within 1.5·2⁻¹² by its specification) refined by one Newton
/// step (error then ≈ 1.5·e², 2e-7, plus rounding); `1 / sqrt` elsewhere.
#[inline(always)]
pub(crate) fn rsqrt4(v: Vec4) -> Vec4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
    {
        use std::arch::x86_64::{__m128, _mm_rsqrt_ps};
        // SAFETY: `[f32; 4]` and `__m128` have the same size, and every bit pattern is
        // valid for both.
        let y: [f32; 4] = unsafe {
            std::mem::transmute::<__m128, [f32; 4]>(_mm_rsqrt_ps(std::mem::transmute::<
                [f32; 4],
                __m128,
            >(v.to_array())))
        };
        let y = Vec4::from_array(y);
        y * (1.5 - 0.5 * v * y * y)
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
    {
        Vec4::ONE / sqrt4(v)
    }
}

/// `v` as a `Vec3A`, read one component at a time. A goal is typically written just
/// before the solve; one 16-byte load spanning the smaller stores that wrote it cannot
/// be forwarded from them and waits for them to reach the cache (tens of cycles at the
/// head of the solve's longest chain), while each 4-byte load is forwarded.
#[inline(always)]
pub(crate) fn load3(v: &glam::Vec3) -> Vec3A {
    // SAFETY: the pointers come from a reference, so they are valid, aligned and
    // initialized; volatile only keeps the three loads from being merged into one.
    unsafe {
        Vec3A::new(
            std::ptr::read_volatile(&v.x),
            std::ptr::read_volatile(&v.y),
            std::ptr::read_volatile(&v.z),
        )
    }
}
