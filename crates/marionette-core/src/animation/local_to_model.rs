//! Local (parent-relative) poses to model-space matrices.

use crate::skeleton::{Skeleton, NO_PARENT};
use crate::transform::Transform;
use glam::{Affine3A, Mat3A, Mat4, Vec3A};

pub(crate) use super::job::check_len;
pub use super::job::JobError;

/// Computes `model[i] = model[parent(i)] * local[i]` in one parent-first pass.
///
/// Roots are multiplied by `root` (usually identity: the scene root). The output slice is
/// caller-owned and must hold at least `joint_count` matrices; nothing is allocated.
pub struct LocalToModelJob<'a> {
    /// The skeleton whose hierarchy is walked (parents before children).
    pub skeleton: &'a Skeleton,
    /// Local pose, one transform per joint.
    pub local: &'a [Transform],
    /// Transform of the skeleton's frame in the output space (affine: last row 0, 0, 0, 1).
    pub root: Mat4,
    /// Output: model-space matrix per joint.
    pub output: &'a mut [Mat4],
}

impl LocalToModelJob<'_> {
    /// Checks buffer sizes.
    pub fn validate(&self) -> Result<(), JobError> {
        let n = self.skeleton.joint_count();
        check_len("local-to-model input", n, self.local.len())?;
        check_len("local-to-model output", n, self.output.len())
    }

    /// Validates, then runs.
    pub fn run(&mut self) -> Result<(), JobError> {
        self.validate()?;
        local_to_model(self.skeleton.parents(), self.local, self.root, self.output);
        Ok(())
    }
}

/// The kernel: `parents[i] < i` for non-roots (guaranteed by [`Skeleton`]); `root` affine.
pub fn local_to_model(parents: &[u32], local: &[Transform], root: Mat4, output: &mut [Mat4]) {
    let n = parents.len();
    let (local, output) = (&local[..n], &mut output[..n]);
    for i in 0..n {
        let t = &local[i];
        // Affine products (3×4): a quarter fewer operations than 4×4; joints are affine.
        let m = Affine3A::from_scale_rotation_translation(t.scale, t.rotation, t.translation);
        let p = parents[i];
        output[i] = if p == NO_PARENT {
            root * Mat4::from(m)
        } else {
            Mat4::from(affine_of(&output[p as usize]) * m)
        };
    }
}

/// The affine part of a model matrix (its last row is (0, 0, 0, 1) for every joint).
#[inline(always)]
fn affine_of(m: &Mat4) -> Affine3A {
    Affine3A {
        matrix3: Mat3A::from_cols(
            Vec3A::from_vec4(m.x_axis),
            Vec3A::from_vec4(m.y_axis),
            Vec3A::from_vec4(m.z_axis),
        ),
        translation: Vec3A::from_vec4(m.w_axis),
    }
}
