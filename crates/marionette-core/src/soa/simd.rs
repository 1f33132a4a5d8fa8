//! The few lane operations `glam::Vec4` lacks.

use glam::Vec4;

/// Per-lane square root (`sqrtps` on x86_64, correctly rounded like `f32::sqrt`).
#[inline(always)]
pub(crate) fn sqrt4(v: Vec4) -> Vec4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        use std::arch::x86_64::_mm_sqrt_ps;
        // SAFETY: SSE2 (which includes SSE) is enabled at compile time (cfg above); the
        // intrinsic reads and writes registers only.
        #[allow(unused_unsafe)]
        Vec4::from(unsafe { _mm_sqrt_ps(v.into()) })
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        Vec4::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt(), v.w.sqrt())
    }
}

/// `b` with its sign flipped on lanes where `flip` has its sign bit set (`xorps` with the
/// sign bits of `flip`, on x86_64): a branch-free `select(flip < 0, −b, b)`.
#[inline(always)]
pub(crate) fn flip_sign_where_negative(b: Vec4, flip: Vec4) -> Vec4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        use std::arch::x86_64::{_mm_and_ps, _mm_set1_ps, _mm_xor_ps};
        // SAFETY: SSE is enabled at compile time (cfg above); register-only intrinsics.
        #[allow(unused_unsafe)]
        unsafe {
            let sign = _mm_and_ps(flip.into(), _mm_set1_ps(-0.0));
            Vec4::from(_mm_xor_ps(b.into(), sign))
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        Vec4::select(flip.cmplt(Vec4::ZERO), -b, b)
    }
}
/// Copies `src` into `dst` with non-temporal (streaming) stores on x86_64: written once per
/// frame and read by someone else later (a GPU upload), crowd palettes need not displace
/// the worker's cache, nor be read for ownership first. Call [`store_fence`] before the
/// data is handed to another thread.
#[inline]
pub(crate) fn stream_copy(dst: &mut [glam::Mat4], src: &[glam::Mat4]) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        use std::arch::x86_64::_mm_stream_ps;
        for (d, s) in dst.iter_mut().zip(src) {
            let d: &mut [f32; 16] = d.as_mut();
            for (k, col) in s.to_cols_array_2d().iter().enumerate() {
                // SAFETY: SSE is enabled (cfg); `Mat4` is 16-byte aligned, so each column's
                // address is too, and `d` is a valid, exclusive 16-float destination.
                #[allow(unused_unsafe)]
                unsafe {
                    _mm_stream_ps(d.as_mut_ptr().add(4 * k), glam::Vec4::from(*col).into())
                };
            }
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    dst.copy_from_slice(&src[..dst.len()]);
}

/// Orders earlier streaming stores before later stores (`sfence`; nothing elsewhere).
#[inline]
pub(crate) fn store_fence() {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    // SAFETY: SSE is enabled (cfg); a fence has no operands.
    #[allow(unused_unsafe)]
    unsafe {
        std::arch::x86_64::_mm_sfence()
    };
}

/// True when `level` is AVX2 + FMA and this CPU supports it (asked once per process): the
/// kernels' dispatch, a load and a compare per call.
#[inline]
pub(crate) fn runs_avx2_fma(level: super::SimdLevel) -> bool {
    static CPU: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    level == super::SimdLevel::Avx2Fma
        && *CPU.get_or_init(|| super::SimdLevel::cpu_best() == super::SimdLevel::Avx2Fma)
}
