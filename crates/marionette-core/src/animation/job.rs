//! The error of the jobs (sampling, local-to-model, blending into caller buffers): what
//! they report when given buffers or inputs they cannot use.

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
