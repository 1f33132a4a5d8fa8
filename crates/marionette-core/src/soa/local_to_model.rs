//! Local-to-model from SoA poses: each group's four local matrices are built at once
//! (quaternion → matrix in SIMD lanes), then each joint is multiplied by its parent's model
//! matrix (affine 3×4 product) in parent-first order.

use super::pose::{SoaTransform, LANES};
use crate::local_to_model::{check_len, JobError};
use crate::skeleton::{Skeleton, NO_PARENT};
use glam::{Mat4, Vec4, Vec4Swizzles};

/// [`crate::LocalToModelJob`] over an SoA local pose.
pub struct SoaLocalToModelJob<'a> {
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

/// `parent · local` for affine matrices (last rows (0, 0, 0, 1)), in the operation order of
/// glam's `Affine3A` product.
#[inline(always)]
pub(crate) fn mul_affine(p: &Mat4, c0: Vec4, c1: Vec4, c2: Vec4, c3: Vec4) -> Mat4 {
    // Swizzles broadcast a lane in one shuffle (`shufps`), without a trip through a scalar.
    let col = |c: Vec4| p.x_axis * c.xxxx() + p.y_axis * c.yyyy() + p.z_axis * c.zzzz();
    Mat4::from_cols(col(c0), col(c1), col(c2), col(c3) + p.w_axis)
}

/// The kernel: `parents[i] < i` for non-roots (guaranteed by [`Skeleton`]); `local` holds
/// `parents.len().div_ceil(4)` groups and `output` `parents.len()` matrices.
pub fn soa_local_to_model(
    parents: &[u32],
    local: &[SoaTransform],
    root: Mat4,
    output: &mut [Mat4],
) {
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
        // Per joint: the four columns (transpose of each column's lanes).
        let cols = m.map(|[r0, r1, r2]| Mat4::from_cols(r0, r1, r2, Vec4::ZERO).transpose());
        for i in 0..LANES {
            let j = g * LANES + i;
            if j >= n {
                break;
            }
            let c = |k: usize| cols[k].col(i);
            let p = parents[j];
            output[j] = if p == NO_PARENT {
                let w = c(3) + Vec4::W;
                root * Mat4::from_cols(c(0), c(1), c(2), w)
            } else {
                let pm = output[p as usize];
                mul_affine(&pm, c(0), c(1), c(2), c(3))
            };
        }
    }
}
