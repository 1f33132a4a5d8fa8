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
