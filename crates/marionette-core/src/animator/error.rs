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
    /// A model clip cannot be played (e.g. a non-finite or negative duration).
    Clip {
        /// Clip index in the model.
        clip: usize,
        /// What is wrong with it.
        reason: String,
    },
    #[error("no clip or motion {0}")]
    /// No clip or motion has this name or id; holds it (`'name'` or `#id`).
    UnknownMotion(String),
    #[error("layer {0} does not exist")]
    /// A layer index past the animator's layers; holds the index.
    UnknownLayer(usize),
    #[error("skin {0} does not exist")]
    /// A skin index past the model's skins; holds the index.
    UnknownSkin(usize),
    #[error("{what}: {value} is not a finite number")]
    /// A rate, time, weight or other number is NaN or infinite.
    NotFinite {
        /// Which value.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    #[error("{what}: {value} is outside {range}")]
    /// A number lies outside its allowed range.
    OutOfRange {
        /// Which value.
        what: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, as text (e.g. `[0, 1]`).
        range: &'static str,
    },
    #[error("root motion: {0}")]
    /// Root-motion settings do not fit the skeleton (joint out of range, an ancestor with non-uniform scale).
    RootMotion(String),
    #[error("blend: {0}")]
    /// Blend weights were rejected (wrong count, negative, all 0), or a [`BlendError`]'s message.
    Blend(String),
    #[error("{0}")]
    /// A setup or command that does not fit the animator's state (no layers, a layer that plays nothing, …).
    Invalid(String),
    #[error(transparent)]
    /// A clip could not be laid out in the runtime (SoA) format.
    Layout(#[from] SoaClipError),
    #[error(transparent)]
    /// A playback was rejected.
    Playback(#[from] PlaybackError),
    #[error(transparent)]
    /// An event track was rejected.
    Events(#[from] EventError),
    #[error(transparent)]
    /// Sync markers, a sync group or a blend space were rejected.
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

/// `value` if finite and `>= 0` (a duration in seconds).
pub(crate) fn non_negative_secs(what: &'static str, value: f64) -> Result<f64, AnimatorError> {
    within(what, value, 0.0, f64::MAX, "[0, ∞) s")
}
