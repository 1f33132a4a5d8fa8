//! Local (parent-relative) poses to model-space matrices.

use crate::skeleton::{Skeleton, NO_PARENT};
use crate::transform::Transform;
use glam::Mat4;

/// Why a job refused to run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum JobError {
    #[error("{what}: needs at least {needed} elements, got {got}")]
    BufferTooSmall {
        what: &'static str,
        needed: usize,
        got: usize,
    },
    #[error("{what}: {reason}")]
    Invalid { what: &'static str, reason: String },
}

/// Checks that a buffer holds at least `needed` elements.
pub(crate) fn check_len(what: &'static str, needed: usize, got: usize) -> Result<(), JobError> {
    if got < needed {
        Err(JobError::BufferTooSmall { what, needed, got })
    } else {
        Ok(())
    }
}

/// Computes `model[i] = model[parent(i)] * local[i]` in one parent-first pass.
///
/// Roots are multiplied by `root` (usually identity: the scene root). The output slice is
/// caller-owned and must hold at least `joint_count` matrices; nothing is allocated.
pub struct LocalToModelJob<'a> {
    pub skeleton: &'a Skeleton,
    /// Local pose, one transform per joint.
    pub local: &'a [Transform],
    /// Transform of the skeleton's frame in the output space.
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

/// The kernel: `parents[i] < i` for non-roots (guaranteed by [`Skeleton`]).
pub fn local_to_model(parents: &[u32], local: &[Transform], root: Mat4, output: &mut [Mat4]) {
    let n = parents.len();
    let (local, output) = (&local[..n], &mut output[..n]);
    for i in 0..n {
        let m = local[i].to_mat4();
        let p = parents[i];
        output[i] = if p == NO_PARENT {
            root * m
        } else {
            output[p as usize] * m
        };
    }
}
