//! Local-to-model from SoA poses: each group's four local matrices are built at once
//! (quaternion → matrix in SIMD lanes), then each joint is multiplied by its parent's model
//! matrix (affine 3×4 product) in parent-first order.

use super::pose::{SoaTransform, LANES};
use super::SimdLevel;
use crate::local_to_model::{check_len, JobError};
use crate::skeleton::{Skeleton, NO_PARENT};
use glam::{Mat4, Vec4, Vec4Swizzles};

/// [`crate::LocalToModelJob`] over an SoA local pose.
pub struct SoaLocalToModelJob<'a> {
    /// The skeleton whose hierarchy is walked (parents before children).
    pub skeleton: &'a Skeleton,
    /// Local pose, `group_count(joints)` groups.
    pub local: &'a [SoaTransform],
    /// Transform of the skeleton's frame in the output space (affine).
    pub root: Mat4,
    /// Output: model-space matrix per joint (at least `joint_count`).
    pub output: &'a mut [Mat4],
}

impl SoaLocalToModelJob<'_> {
    /// Checks buffer sizes.
    pub fn validate(&self) -> Result<(), JobError> {
        let n = self.skeleton.joint_count();
        check_len(
            "SoA local-to-model input",
            n.div_ceil(LANES),
            self.local.len(),
        )?;
        check_len("SoA local-to-model output", n, self.output.len())
    }

    /// Validates, then runs.
    pub fn run(&mut self) -> Result<(), JobError> {
        self.validate()?;
        soa_local_to_model(self.skeleton.parents(), self.local, self.root, self.output);
        Ok(())
    }
}

/// Lane `I` of every element of `v`, as a vector (one `shufps`).
#[inline(always)]
fn splat_lane<const I: usize>(v: Vec4) -> Vec4 {
    match I {
        0 => v.xxxx(),
        1 => v.yyyy(),
        2 => v.zzzz(),
        _ => v.wwww(),
    }
}

/// Joint `4g + I`'s model matrix from its local elements `m[column][row]` (lane `I`).
#[inline(always)]
fn lane_products<const I: usize>(
    g: usize,
    m: &[[Vec4; 3]; 4],
    parents: &[u32],
    root: Mat4,
    output: &mut [Mat4],
) {
    let j = g * LANES + I;
    if j >= parents.len() {
        return;
    }
    let p = parents[j];
    if p == NO_PARENT {
        let w = |k: usize| if k == 3 { 1.0 } else { 0.0 };
        let col = |k: usize| Vec4::new(m[k][0][I], m[k][1][I], m[k][2][I], w(k));
        output[j] = root * Mat4::from_cols(col(0), col(1), col(2), col(3));
        return;
    }
    let pm = output[p as usize];
    let col = |k: usize| {
        let [r0, r1, r2] = m[k].map(splat_lane::<I>);
        affine_column(&pm, r0, r1, r2)
    };
    output[j] = Mat4::from_cols(col(0), col(1), col(2), col(3) + pm.w_axis);
}

/// `p`'s linear part times a column whose x, y, z are broadcast in `bx, by, bz` (the
/// operation order of glam's `Affine3A` product).
#[inline(always)]
fn affine_column(p: &Mat4, bx: Vec4, by: Vec4, bz: Vec4) -> Vec4 {
    p.x_axis * bx + p.y_axis * by + p.z_axis * bz
}

/// `parent · local` for affine matrices (last rows (0, 0, 0, 1)), in the operation order of
/// glam's `Affine3A` product.
#[inline(always)]
pub(crate) fn mul_affine(p: &Mat4, c0: Vec4, c1: Vec4, c2: Vec4, c3: Vec4) -> Mat4 {
    // Swizzles broadcast a lane in one shuffle (`shufps`), without a trip through a scalar.
    let col = |c: Vec4| affine_column(p, c.xxxx(), c.yyyy(), c.zzzz());
    Mat4::from_cols(col(c0), col(c1), col(c2), col(c3) + p.w_axis)
}

/// The kernel: `parents[i] < i` for non-roots (guaranteed by [`Skeleton`]); `local` holds
/// `parents.len().div_ceil(4)` groups and `output` `parents.len()` matrices. Runs on this
/// CPU's best [`SimdLevel`].
#[inline]
pub fn soa_local_to_model(
    parents: &[u32],
    local: &[SoaTransform],
    root: Mat4,
    output: &mut [Mat4],
) {
    soa_local_to_model_at(SimdLevel::detect(), parents, local, root, output);
}

/// [`soa_local_to_model`] on a chosen level (unsupported levels fall back to the baseline).
/// The baseline gives the scalar reference's bits; AVX2 + FMA rounds its fused products
/// differently (within 1e-6 relative of the reference in the tests).
pub fn soa_local_to_model_at(
    level: SimdLevel,
    parents: &[u32],
    local: &[SoaTransform],
    root: Mat4,
    output: &mut [Mat4],
) {
    #[cfg(target_arch = "x86_64")]
    if super::simd::runs_avx2_fma(level) {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above).
        unsafe { super::avx::local_to_model_avx(parents, local, root, output) };
        return;
    }
    let _ = level;
    let n = parents.len();
    let output = &mut output[..n];
    for (g, t) in local.iter().enumerate().take(n.div_ceil(LANES)) {
        let q = &t.rotation;
        // glam's quaternion → matrix, in lanes.
        let (x2, y2, z2) = (q.x + q.x, q.y + q.y, q.z + q.z);
        let (xx, xy, xz) = (q.x * x2, q.x * y2, q.x * z2);
        let (yy, yz, zz) = (q.y * y2, q.y * z2, q.z * z2);
        let (wx, wy, wz) = (q.w * x2, q.w * y2, q.w * z2);
        let s = &t.scale;
        let one = Vec4::ONE;
        // Rows of each column, four joints per Vec4: m[c][r].
        let m = [
            [(one - (yy + zz)) * s.x, (xy + wz) * s.x, (xz - wy) * s.x],
            [(xy - wz) * s.y, (one - (xx + zz)) * s.y, (yz + wx) * s.y],
            [(xz + wy) * s.z, (yz - wx) * s.z, (one - (xx + yy)) * s.z],
            [t.translation.x, t.translation.y, t.translation.z],
        ];
        // Per joint: its lane of every element, broadcast straight from the SoA rows (one
        // shuffle each, no transposes).
        lane_products::<0>(g, &m, parents, root, output);
        lane_products::<1>(g, &m, parents, root, output);
        lane_products::<2>(g, &m, parents, root, output);
        lane_products::<3>(g, &m, parents, root, output);
    }
}
