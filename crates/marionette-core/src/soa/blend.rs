//! Two-pose blending on SoA poses: [`crate::blend::lerp_poses`], four joints per instruction.

use super::pose::{SoaQuat, SoaTransform, SoaVec3};
use super::simd::{flip_sign_where_negative, sqrt4};
use super::SimdLevel;
use crate::blend::BlendError;
use glam::Vec4;

/// `out = lerp(a, b, weight_b)` per joint: translation and scale lerp, rotation nlerp in
/// `a`'s hemisphere (normalized; `a`'s rotation where the sum vanishes) — the same
/// operations as [`crate::blend::lerp_poses`]. `weight_b` is finite and in `[0, 1]`.
pub fn lerp_soa_poses(
    a: &[SoaTransform],
    b: &[SoaTransform],
    weight_b: f32,
    out: &mut [SoaTransform],
) -> Result<(), BlendError> {
    if !(weight_b.is_finite() && (0.0..=1.0).contains(&weight_b)) {
        return Err(BlendError::BadLerpWeight(weight_b));
    }
    crate::local_to_model::check_len("SoA lerp second pose", a.len(), b.len())?;
    crate::local_to_model::check_len("SoA lerp output", a.len(), out.len())?;
    lerp_soa_kernel(a, b, weight_b, out);
    Ok(())
}

/// The kernel of [`lerp_soa_poses`] (weight checked by the caller; extra groups ignored),
/// on this CPU's best [`SimdLevel`].
#[inline]
pub fn lerp_soa_kernel(
    a: &[SoaTransform],
    b: &[SoaTransform],
    weight_b: f32,
    out: &mut [SoaTransform],
) {
    lerp_soa_at(SimdLevel::detect(), a, b, weight_b, out);
}

/// [`lerp_soa_kernel`] on a chosen level (unsupported levels fall back to the baseline).
/// The baseline gives [`crate::blend::lerp_poses`]'s bits; AVX2 + FMA rounds its fused
/// products and reciprocal length differently (within 1e-6 relative in the tests).
pub fn lerp_soa_at(
    level: SimdLevel,
    a: &[SoaTransform],
    b: &[SoaTransform],
    weight_b: f32,
    out: &mut [SoaTransform],
) {
    if weight_b == 0.0 {
        out[..a.len()].copy_from_slice(a);
        return;
    }
    if weight_b == 1.0 {
        out[..a.len()].copy_from_slice(&b[..a.len()]);
        return;
    }
    let n = a.len().min(b.len()).min(out.len());
    let (a, b, out) = (&a[..n], &b[..n], &mut out[..n]);
    #[cfg(target_arch = "x86_64")]
    let (a, b, out) = if super::simd::runs_avx2_fma(level) {
        // Pairs of groups eight lanes at a time; an odd last group below.
        let pairs = n / 2 * 2;
        // SAFETY: the CPU supports AVX2 (detected); the slices hold `pairs` groups each.
        unsafe {
            super::avx::lerp_pairs_avx(&a[..pairs], &b[..pairs], weight_b, &mut out[..pairs])
        };
        (&a[pairs..], &b[pairs..], &mut out[pairs..])
    } else {
        (a, b, out)
    };
    let _ = level;
    let (wa, wb) = (Vec4::splat(1.0 - weight_b), Vec4::splat(weight_b));
    let lerp3 = |x: &SoaVec3, y: &SoaVec3| SoaVec3 {
        x: x.x * wa + y.x * wb,
        y: x.y * wa + y.y * wb,
        z: x.z * wa + y.z * wb,
    };
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        let (qa, qb) = (&x.rotation, &y.rotation);
        // Flip b's lanes into a's hemisphere (by the sign bit of the dot product; −0 flips
        // too, which changes nothing).
        let d = qa.dot(qb);
        let neg = |v: Vec4| flip_sign_where_negative(v, d);
        let q = SoaQuat {
            x: qa.x * wa + neg(qb.x) * wb,
            y: qa.y * wa + neg(qb.y) * wb,
            z: qa.z * wa + neg(qb.z) * wb,
            w: qa.w * wa + neg(qb.w) * wb,
        };
        let len = sqrt4(q.dot(&q));
        o.rotation = SoaQuat {
            x: q.x / len,
            y: q.y / len,
            z: q.z / len,
            w: q.w / len,
        };
        // Unit inputs in one hemisphere never come near zero length (|q| ≥ √½); anything
        // else takes `lerp_poses`'s fallback to `a`, lane by lane.
        if !(len.cmpgt(Vec4::splat(1e-12)) & len.is_finite_mask()).all() {
            degenerate_rotations(qa, len, &mut o.rotation);
        }
        o.translation = lerp3(&x.translation, &y.translation);
        o.scale = lerp3(&x.scale, &y.scale);
    }
}

/// Lanes whose blended rotation has (near) zero or non-finite length keep `a`'s rotation.
#[cold]
fn degenerate_rotations(qa: &SoaQuat, len: Vec4, out: &mut SoaQuat) {
    for i in 0..4 {
        if !(len[i] > 1e-12 && len[i].is_finite()) {
            out.set_lane(i, qa.lane(i));
        }
    }
}
