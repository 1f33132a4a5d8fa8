//! Which instruction set the SoA kernels use: SSE2 (the x86_64 baseline; NEON or scalar
//! elsewhere through `glam`) or AVX2 + FMA, detected at run time.

/// Instruction sets the SoA kernels can run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdLevel {
    /// `glam::Vec4` operations: SSE2 on x86_64, NEON on aarch64, scalar elsewhere.
    Baseline,
    /// 256-bit AVX2 with fused multiply-add (x86_64 only), two matrix columns per
    /// instruction.
    Avx2Fma,
}

impl SimdLevel {
    /// The level the kernels use: the best this CPU supports, unless the environment
    /// variable `MARIONETTE_SIMD=baseline` asks for the baseline (to compare the two, or for
    /// tools such as valgrind that lack some AVX instructions). Decided once per process.
    #[inline]
    #[must_use]
    pub fn detect() -> SimdLevel {
        static LEVEL: std::sync::OnceLock<SimdLevel> = std::sync::OnceLock::new();
        *LEVEL.get_or_init(|| {
            if std::env::var("MARIONETTE_SIMD").is_ok_and(|v| v.eq_ignore_ascii_case("baseline")) {
                SimdLevel::Baseline
            } else {
                SimdLevel::cpu_best()
            }
        })
    }

    /// The best level this CPU supports.
    #[must_use]
    pub fn cpu_best() -> SimdLevel {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return SimdLevel::Avx2Fma;
            }
        }
        SimdLevel::Baseline
    }

    /// `self` if this CPU supports it, else [`SimdLevel::Baseline`].
    #[must_use]
    pub fn supported_or_baseline(self) -> SimdLevel {
        match self {
            SimdLevel::Avx2Fma if SimdLevel::cpu_best() == SimdLevel::Avx2Fma => self,
            _ => SimdLevel::Baseline,
        }
    }
}
