//! The animator's one error type: everything that can be wrong is caught where data enters
//! (building a [`super::Rig`] or an [`super::Animator`], starting a motion, setting a
//! rate or a weight), so per-frame calls return no `Result`.

use crate::blend::BlendError;
use crate::events::EventError;
use crate::playback::PlaybackError;
use crate::soa::SoaClipError;
use crate::sync::SyncError;

/// Why the animator refused a setup or a command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnimatorError {
    #[error("clip {clip}: {reason}")]
    Clip { clip: usize, reason: String },
    #[error("no clip or motion {0}")]
    UnknownMotion(String),
    #[error("layer {0} does not exist")]
    UnknownLayer(usize),
    #[error("skin {0} does not exist")]
    UnknownSkin(usize),
    #[error("{what}: {value} is not a finite number")]
    NotFinite { what: &'static str, value: f64 },
    #[error("{what}: {value} is outside {range}")]
    OutOfRange {
        what: &'static str,
        value: f64,
        range: &'static str,
    },
    #[error("root motion: {0}")]
    RootMotion(String),
    #[error("blend: {0}")]
    Blend(String),
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Layout(#[from] SoaClipError),
    #[error(transparent)]
    Playback(#[from] PlaybackError),
    #[error(transparent)]
    Events(#[from] EventError),
    #[error(transparent)]
    Sync(#[from] SyncError),
}

impl From<BlendError> for AnimatorError {
    fn from(e: BlendError) -> Self {
        AnimatorError::Blend(e.to_string())
    }
}

/// `value` if finite, else [`AnimatorError::NotFinite`].
pub(crate) fn finite(what: &'static str, value: f64) -> Result<f64, AnimatorError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(AnimatorError::NotFinite { what, value })
    }
}

/// `value` if finite and within `[lo, hi]`.
pub(crate) fn within(
    what: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    range: &'static str,
) -> Result<f64, AnimatorError> {
    let v = finite(what, value)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(AnimatorError::OutOfRange {
            what,
            value: v,
            range,
        })
    }
}
