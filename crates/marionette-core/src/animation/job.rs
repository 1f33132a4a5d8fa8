//! The error of the jobs (sampling, local-to-model, blending into caller buffers): what
//! they report when given buffers or inputs they cannot use.

/// Why a job refused to run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum JobError {
    #[error("{what}: needs at least {needed} elements, got {got}")]
    /// A caller-owned buffer holds fewer elements than the job needs.
    BufferTooSmall {
        /// Which buffer.
        what: &'static str,
        /// Elements needed.
        needed: usize,
        /// Elements it holds.
        got: usize,
    },
    #[error("{what}: {reason}")]
    /// An argument is invalid (e.g. an index out of range, mismatched inputs).
    Invalid {
        /// The argument or job concerned.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// Checks that a buffer holds at least `needed` elements.
pub(crate) fn check_len(what: &'static str, needed: usize, got: usize) -> Result<(), JobError> {
    if got < needed {
        Err(JobError::BufferTooSmall { what, needed, got })
    } else {
        Ok(())
    }
}
