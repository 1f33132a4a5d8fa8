//! Cross-fades: moving the blend weight from one playing clip to another over a duration.
//!
//! A [`CrossFade`] only computes the weight of the *target* clip at a global time (the
//! source gets `1 − w`); the caller blends the two sampled poses with
//! [`crate::blend::lerp_poses`] or a [`crate::blend::BlendJob`]. For clips that must stay
//! in step (walk ↔ run) either start the target at the source's phase
//! ([`phase_matched_start_secs`]) — which keeps them in step only while their rates agree —
//! or run both in a [`crate::sync::SyncGroup`] with weights `(1 − w, w)`, which keeps them in
//! step for the whole fade.

use crate::playback::{Playback, PlaybackError};
use crate::time::{check_finite, TimeError};

/// Shape of the weight over the fade, `x ∈ [0, 1]` the elapsed fraction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum FadeCurve {
    /// `w = x`.
    #[default]
    Linear,
    /// `w = 3x² − 2x³`: zero slope at both ends, so the blend starts and ends without a kink.
    SmoothStep,
}

impl FadeCurve {
    /// The weight at elapsed fraction `x` (clamped to `[0, 1]`).
    #[must_use]
    pub fn weight(self, x: f64) -> f64 {
        let x = x.clamp(0.0, 1.0);
        match self {
            FadeCurve::Linear => x,
            FadeCurve::SmoothStep => x * x * (3.0 - 2.0 * x),
        }
    }
}

impl std::str::FromStr for FadeCurve {
    type Err = CrossFadeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "linear" => Ok(FadeCurve::Linear),
            "smoothstep" | "smooth-step" | "smooth" => Ok(FadeCurve::SmoothStep),
            other => Err(CrossFadeError::UnknownCurve(other.to_string())),
        }
    }
}

/// Why a cross-fade was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CrossFadeError {
    #[error("cross-fade duration {0} must be finite and >= 0")]
    /// The fade duration is not finite or negative; holds the duration, seconds.
    BadDuration(f64),
    #[error("unknown fade curve '{0}' (expected linear or smoothstep)")]
    /// A fade curve name other than `linear` or `smoothstep`; holds the name.
    UnknownCurve(String),
    #[error(transparent)]
    /// A clock time or step was rejected.
    Time(#[from] TimeError),
    #[error(transparent)]
    /// A playback of one side of the fade was rejected.
    Playback(#[from] PlaybackError),
}

/// A fade from a source clip to a target clip starting at `start_secs` (global) and lasting
/// `duration_secs`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrossFade {
    start_secs: f64,
    duration_secs: f64,
    curve: FadeCurve,
}

impl CrossFade {
    /// A fade starting at global `start_secs` lasting `duration_secs` (finite, `>= 0`; 0 cuts).
    pub fn new(
        start_secs: f64,
        duration_secs: f64,
        curve: FadeCurve,
    ) -> Result<Self, CrossFadeError> {
        check_finite("cross-fade start", start_secs)?;
        if !duration_secs.is_finite() || duration_secs < 0.0 {
            return Err(CrossFadeError::BadDuration(duration_secs));
        }
        Ok(CrossFade {
            start_secs,
            duration_secs,
            curve,
        })
    }

    /// Global start time, seconds.
    #[must_use]
    pub fn start_secs(&self) -> f64 {
        self.start_secs
    }

    /// Global end time, seconds.
    #[must_use]
    pub fn end_secs(&self) -> f64 {
        self.start_secs + self.duration_secs
    }

    /// Weight of the target at global time `t`: 0 before the start, 1 from the end on.
    pub fn target_weight(&self, global_secs: f64) -> Result<f64, CrossFadeError> {
        let t = check_finite("cross-fade time", global_secs)?;
        if t >= self.end_secs() {
            return Ok(1.0);
        }
        if t <= self.start_secs {
            return Ok(0.0);
        }
        Ok(self
            .curve
            .weight((t - self.start_secs) / self.duration_secs))
    }

    /// True from the end of the fade on (the source may be dropped).
    #[must_use]
    pub fn is_done(&self, global_secs: f64) -> bool {
        global_secs >= self.end_secs()
    }
}

/// The global start time for a repeating `target` playback (of `target_duration_secs`, at
/// `target_rate`) such that at `at_secs` it has the same phase as `source`.
pub fn phase_matched_start_secs(
    source: &Playback,
    at_secs: f64,
    target_duration_secs: f64,
    target_rate: f64,
) -> Result<f64, CrossFadeError> {
    let ratio = source.ratio(at_secs)?;
    if !target_rate.is_finite() {
        return Err(PlaybackError::RateNotFinite(target_rate).into());
    }
    if target_rate == 0.0 {
        return Ok(at_secs);
    }
    let offset = if target_rate > 0.0 {
        ratio
    } else {
        1.0 - ratio
    };
    Ok(at_secs - offset * target_duration_secs / target_rate.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::playback::LoopMode;

    #[test]
    fn curves_hit_the_ends_and_the_middle() {
        for c in [FadeCurve::Linear, FadeCurve::SmoothStep] {
            assert_eq!(c.weight(0.0), 0.0);
            assert_eq!(c.weight(1.0), 1.0);
            assert_eq!(c.weight(0.5), 0.5);
            assert_eq!(c.weight(-3.0), 0.0);
            assert_eq!(c.weight(7.0), 1.0);
        }
        assert_eq!(FadeCurve::Linear.weight(0.25), 0.25);
        assert_eq!(FadeCurve::SmoothStep.weight(0.25), 0.15625);
        // Smooth-step has zero slope at the ends.
        let h = 1e-6;
        assert!(FadeCurve::SmoothStep.weight(h) / h < 1e-5);
    }

    #[test]
    fn fade_weight_over_time() {
        let f = CrossFade::new(2.0, 0.5, FadeCurve::Linear).unwrap();
        assert_eq!(f.target_weight(1.0).unwrap(), 0.0);
        assert_eq!(f.target_weight(2.0).unwrap(), 0.0);
        assert_eq!(f.target_weight(2.25).unwrap(), 0.5);
        assert_eq!(f.target_weight(2.5).unwrap(), 1.0);
        assert!(f.is_done(2.5) && !f.is_done(2.49));
        let cut = CrossFade::new(2.0, 0.0, FadeCurve::SmoothStep).unwrap();
        assert_eq!(cut.target_weight(2.0).unwrap(), 1.0);
        assert_eq!(cut.target_weight(1.999).unwrap(), 0.0);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        assert!(CrossFade::new(f64::NAN, 1.0, FadeCurve::Linear).is_err());
        assert!(matches!(
            CrossFade::new(0.0, f64::INFINITY, FadeCurve::Linear),
            Err(CrossFadeError::BadDuration(_))
        ));
        assert!(CrossFade::new(0.0, -1.0, FadeCurve::Linear).is_err());
        let f = CrossFade::new(0.0, 1.0, FadeCurve::Linear).unwrap();
        assert!(f.target_weight(f64::NAN).is_err());
        assert!("cubic".parse::<FadeCurve>().is_err());
    }

    #[test]
    fn phase_matched_target_starts_in_step() {
        let walk = Playback::new(0.708, 0.0, 1.0, LoopMode::Repeat, None).unwrap();
        let at = 5.3;
        let start = phase_matched_start_secs(&walk, at, 1.16, 1.0).unwrap();
        let run = Playback::new(1.16, start, 1.0, LoopMode::Repeat, None).unwrap();
        assert!((run.ratio(at).unwrap() - walk.ratio(at).unwrap()).abs() < 1e-12);
        let rev = phase_matched_start_secs(&walk, at, 1.16, -2.0).unwrap();
        let run = Playback::new(1.16, rev, -2.0, LoopMode::Repeat, None).unwrap();
        assert!((run.ratio(at).unwrap() - walk.ratio(at).unwrap()).abs() < 1e-12);
    }
}
