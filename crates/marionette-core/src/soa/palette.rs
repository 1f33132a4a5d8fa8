//! Skinning palettes with affine products: `palette[k] = model[joints[k]] · inverse_bind[k]`.

use super::local_to_model::mul_affine;
use super::SimdLevel;
use crate::local_to_model::{check_len, JobError};
use crate::skin::Skin;
use glam::{Mat4, Vec4};

/// True when every inverse bind matrix of `skin` is affine (last row exactly 0, 0, 0, 1),
/// so [`AffinePalette`] gives the same result as the 4×4 products of
/// [`Skin::skinning_matrices`] with a quarter fewer operations.
#[must_use]
pub fn inverse_binds_are_affine(skin: &Skin) -> bool {
    skin.inverse_bind.iter().all(|m| m.row(3) == Vec4::W)
}

/// [`Skin::skinning_matrices`] with affine products, for a skin whose inverse binds are
/// affine. The skin is checked once in [`AffinePalette::new`]; each run checks two lengths.
#[derive(Clone, Copy, Debug)]
pub struct AffinePalette<'a> {
    skin: &'a Skin,
    /// Model matrices needed: the largest skin joint + 1.
    model_len: usize,
}

impl<'a> AffinePalette<'a> {
    /// Accepts `skin` when every inverse bind matrix is affine.
    pub fn new(skin: &'a Skin) -> Result<Self, JobError> {
        if !inverse_binds_are_affine(skin) {
            return Err(JobError::Invalid {
                what: "affine palette",
                reason: format!("skin '{}' has a non-affine inverse bind matrix", skin.name),
            });
        }
        let model_len = skin.joints.iter().max().map_or(0, |&j| j as usize + 1);
        Ok(AffinePalette { skin, model_len })
    }

    /// `palette[k] = model[joints[k]] · inverse_bind[k]`; `model` holds affine joint
    /// matrices (last rows 0, 0, 0, 1, as local-to-model makes them).
    pub fn run(&self, model: &[Mat4], palette: &mut [Mat4]) -> Result<(), JobError> {
        check_len("skinning palette", self.skin.joints.len(), palette.len())?;
        check_len("skinning model matrices", self.model_len, model.len())?;
        affine_palette_kernel(&self.skin.joints, &self.skin.inverse_bind, model, palette);
        Ok(())
    }
}

/// The kernel of [`AffinePalette::run`] (sizes and affinity checked by the caller), on the
/// best [`SimdLevel`] of this CPU.
#[inline]
pub fn affine_palette_kernel(
    joints: &[u32],
    inverse_bind: &[Mat4],
    model: &[Mat4],
    palette: &mut [Mat4],
) {
    affine_palette_at(SimdLevel::detect(), joints, inverse_bind, model, palette);
}

/// [`affine_palette_kernel`] on a chosen level (unsupported levels fall back to baseline).
pub fn affine_palette_at(
    level: SimdLevel,
    joints: &[u32],
    inverse_bind: &[Mat4],
    model: &[Mat4],
    palette: &mut [Mat4],
) {
    #[cfg(target_arch = "x86_64")]
    if super::simd::runs_avx2_fma(level) {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above).
        unsafe { super::avx::affine_palette_avx(joints, inverse_bind, model, palette) };
        return;
    }
    let _ = level;
    for ((out, &j), ibm) in palette.iter_mut().zip(joints).zip(inverse_bind) {
        *out = mul_affine(
            &model[j as usize],
            ibm.x_axis,
            ibm.y_axis,
            ibm.z_axis,
            ibm.w_axis,
        );
    }
}
