//! The SIMD runtime path: SoA poses, the frame-major [`SoaClip`] format, and SoA sampling,
//! blending and local-to-model.
//!
//! Four joints share each `glam::Vec4` (SSE2 on x86_64, NEON on aarch64, scalar elsewhere;
//! stable Rust). Where the CPU has AVX2 and FMA ([`SimdLevel::detect`], overridden by
//! `MARIONETTE_SIMD=baseline`), palettes, blends and local-to-model process two columns
//! or two groups per 256-bit register with fused multiply-adds (`std::arch`, the only
//! `unsafe` here). Every kernel has a scalar counterpart that tests hold it to, within 1e-6
//! relative (the baseline's sampling, blending and local-to-model give its very bits): [`sample_soa_reference`],
//! [`crate::blend::lerp_poses`], [`crate::local_to_model::local_to_model`],
//! [`crate::Skin::skinning_matrices`].
//!
//! Layers run on SoA poses too: N-way weighted blends ([`accumulate_soa`], then
//! [`finish_accum_soa`]), [`override_soa`] and [`additive_soa`], held to the scalar
//! [`crate::blend::BlendJob`] within 1e-6.
//!
//! [`SoaClip::quantized`] stores 16-bit keys where the compression module's error metric
//! allows (half the bytes, sampling 1.3× slower).
//!
//! ```text
//! Clip ──SoaClip::from_clip──▶ SoaClip ──sample_soa──▶ [SoaTransform] ──lerp_soa_poses──▶
//!      ──soa_local_to_model──▶ [Mat4] model ──AffinePalette──▶ palette
//! ```
//!
//! Per playing clip a character keeps one [`SoaCursor`] (4 bytes); a sampled pose is
//! `4 × 40` bytes per four joints.

#[cfg(target_arch = "x86_64")]
mod avx;
mod blend;
mod clip;
mod layers;
mod local_to_model;
mod palette;
mod pose;
mod quantize;
mod sample;
pub(crate) mod simd;
mod simd_level;
#[cfg(test)]
mod tests;

pub use blend::{lerp_soa_at, lerp_soa_kernel, lerp_soa_poses};
pub use clip::{
    SoaClip, SoaClipError, SoaCursor, CUBIC_TOLERANCE, MAX_CUBIC_PIECES, MAX_SOA_BYTES,
    MAX_SOA_SAMPLES,
};
pub(crate) use clip::{NLERP_COS, POLY_COS};
pub use layers::{
    accumulate_soa, additive_soa, finish_accum_soa, lerp_weights, override_soa, soa_mask, SoaAccum,
};
pub use local_to_model::{soa_local_to_model, soa_local_to_model_at, SoaLocalToModelJob};
pub use palette::{
    affine_palette_at, affine_palette_kernel, inverse_binds_are_affine, AffinePalette,
};
pub use pose::{from_soa, group_count, to_soa, SoaQuat, SoaTransform, SoaVec3, LANES};
pub use quantize::QuantizationReport;
pub(crate) use sample::{nlerp4, polynomial_slerp4, trigonometric_slerp4, SlerpCoefficients};
pub use sample::{sample_soa, sample_soa_reference, SoaSamplingJob};
pub use simd_level::SimdLevel;
