//! AVX2 + FMA versions of the affine products (x86_64 only; callers check
//! [`SimdLevel::detect`](super::SimdLevel::detect) first).
//!
//! A 256-bit register holds two matrix columns; `P · L` takes six in-lane broadcasts and six
//! fused multiply-adds for the four columns, where SSE2 takes twelve shuffles, twelve
//! multiplies and nine adds. Every helper carries the target features itself (rather than
//! being a closure), so that it inlines into its AVX2 callers.

use glam::{Mat4, Vec4};
use std::arch::x86_64::*;

/// Columns `(lo, hi)` in one register.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn pair(lo: Vec4, hi: Vec4) -> __m256 {
    _mm256_insertf128_ps(_mm256_castps128_ps256(lo.into()), hi.into(), 1)
}

/// `px·c.x + py·c.y + pz·c.z` for the two columns in `c`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn linear_part(px: __m256, py: __m256, pz: __m256, c: __m256) -> __m256 {
    let x = _mm256_permute_ps(c, 0b00_00_00_00);
    let y = _mm256_permute_ps(c, 0b01_01_01_01);
    let z = _mm256_permute_ps(c, 0b10_10_10_10);
    _mm256_fmadd_ps(px, x, _mm256_fmadd_ps(py, y, _mm256_mul_ps(pz, z)))
}

/// `p · (c01 c23)` for affine matrices (last rows 0, 0, 0, 1), written to `out`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn mul_affine_avx(p: &Mat4, c01: __m256, c23: __m256, out: &mut Mat4) {
    let px = pair(p.x_axis, p.x_axis);
    let py = pair(p.y_axis, p.y_axis);
    let pz = pair(p.z_axis, p.z_axis);
    let o01 = linear_part(px, py, pz, c01);
    // The translation column adds p's; the third column adds nothing.
    let o23 = _mm256_add_ps(linear_part(px, py, pz, c23), pair(Vec4::ZERO, p.w_axis));
    let dst: &mut [f32; 16] = out.as_mut();
    _mm256_storeu_ps(dst.as_mut_ptr(), o01);
    _mm256_storeu_ps(dst.as_mut_ptr().add(8), o23);
}

/// Loads a matrix's columns as two pairs.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load_pairs(m: &Mat4) -> (__m256, __m256) {
    let src: &[f32; 16] = m.as_ref();
    (
        _mm256_loadu_ps(src.as_ptr()),
        _mm256_loadu_ps(src.as_ptr().add(8)),
    )
}

/// [`super::affine_palette_kernel`] with AVX2 + FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA. (Indexing is checked: a bad joint panics.)
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn affine_palette_avx(
    joints: &[u32],
    inverse_bind: &[Mat4],
    model: &[Mat4],
    palette: &mut [Mat4],
) {
    for ((out, &j), ibm) in palette.iter_mut().zip(joints).zip(inverse_bind) {
        let (c01, c23) = load_pairs(ibm);
        mul_affine_avx(&model[j as usize], c01, c23, out);
    }
}
