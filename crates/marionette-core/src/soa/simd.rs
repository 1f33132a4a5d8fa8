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
