//! Playback: mapping a clip's local timeline onto the global one.
//!
//! A [`Playback`] is pure data — start time, rate, loop mode, loop count, clip duration —
//! and the clip-local time is a pure function of the global time `t` (seconds, `f64`):
//!
//! 1. **Progress** `p = (t − start_secs) · |rate|` local seconds travelled since the start,
//!    clamped to `[0, passes · duration]` (`passes` is 1 for [`LoopMode::Once`], the loop
//!    count, or unbounded). Before its start a clip holds its start pose.
//! 2. **Pass** `k = ⌊p / duration⌋` and offset `f = p − k · duration`. A pass is one
//!    traversal of the clip; looping lays back-to-back copies of the clip on the timeline.
//! 3. **Direction** of pass `k`: forward for `rate >= 0`, reversed for `rate < 0`;
//!    [`LoopMode::PingPong`] flips it on every odd pass.
//! 4. **Local time** `f` on a forward pass, `duration − f` on a reversed one.
//!
//! ### Boundaries (three.js #24609, Bevy #10480)
//! At a pass boundary `p = k · duration` the clip shows the pose that *begins* the next
//! pass: a repeating clip played forward shows its **first** pose (local 0) exactly at
//! `t = start + k · duration / rate`, never its last; one played in reverse shows its
//! last pose (local `duration`), which begins each reversed pass. Ping-pong is continuous:
//! at the turn points it shows the end (`duration`) or the start (0). When a finite loop
//! count (or [`LoopMode::Once`]) is used up, the clip holds the pose that ends its last pass.
//!
//! Normalized time (phase, `ratio`) is `local / duration ∈ [0, 1]`; a zero-length clip has
//! ratio 0 and local time 0 always.

use crate::time::{check_finite, TimeError};

/// What happens at the ends of the clip.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum LoopMode {
    /// Play one pass, then hold the end pose (clamp).
    #[default]
    Once,
    /// Start over at the beginning (or, in reverse, at the end).
    Repeat,
    /// Alternate direction at each end.
    PingPong,
}

impl LoopMode {
    /// The CLI spelling: `once`, `repeat`, `pingpong`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            LoopMode::Once => "once",
            LoopMode::Repeat => "repeat",
            LoopMode::PingPong => "pingpong",
        }
    }
}

impl std::str::FromStr for LoopMode {
    type Err = PlaybackError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "once" => Ok(LoopMode::Once),
            "repeat" | "loop" => Ok(LoopMode::Repeat),
            "pingpong" | "ping-pong" => Ok(LoopMode::PingPong),
            other => Err(PlaybackError::UnknownLoopMode(other.to_string())),
        }
    }
}

/// Why a playback was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaybackError {
    #[error("playback rate {0} is not finite")]
    /// The playback rate is NaN or infinite; holds it.
    RateNotFinite(f64),
    #[error("playback start time {0} is not finite")]
    /// The start time is NaN or infinite; holds it, seconds.
    StartNotFinite(f64),
    #[error("clip duration {0} must be finite and >= 0")]
    /// The clip duration is not finite or negative; holds it, seconds.
    BadDuration(f64),
    #[error("loop count must be at least 1")]
    /// A loop count of 0 (a clip plays at least once).
    ZeroLoopCount,
    #[error("unknown loop mode '{0}' (expected once, repeat or pingpong)")]
    /// A loop mode name other than `once`, `repeat` or `pingpong`; holds the name.
    UnknownLoopMode(String),
    #[error("normalized time {0} is not finite")]
    /// A normalized time is NaN or infinite; holds it.
    RatioNotFinite(f64),
    #[error(transparent)]
    /// A clock time or step was rejected.
    Time(#[from] TimeError),
}

/// A clip's placement on the global timeline. See the module docs for the exact mapping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Playback {
    /// Global time at which the clip starts, seconds.
    start_secs: f64,
    /// Local seconds per global second; negative plays in reverse, 0 holds.
    rate: f64,
    loop_mode: LoopMode,
    /// Passes before the clip holds; `None` = forever (ignored for `Once`, which is 1).
    loop_count: Option<u32>,
    /// Clip length, seconds.
    duration_secs: f64,
    /// Progress already travelled at `start_secs` (non-zero only after [`Self::with_rate_at`]).
    progress_offset_secs: f64,
}

/// Where a playback is at a given global time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaybackState {
    /// Clip-local time, seconds, in `[0, duration]`.
    pub local_secs: f64,
    /// `local_secs / duration` (0 for a zero-length clip).
    pub ratio: f64,
    /// Index of the current pass (0-based).
    pub pass: u64,
    /// True when the current pass runs backwards through the clip.
    pub reversed: bool,
    /// True once a finite playback has used up its passes (it holds its end pose).
    pub finished: bool,
}

impl Playback {
    /// A playback of a clip of `duration_secs` starting at global `start_secs`.
    ///
    /// `rate` must be finite (negative plays in reverse); `loop_count`, where given, must be
    /// at least 1 and bounds the passes of `Repeat` and `PingPong` (a ping-pong leg is one
    /// pass).
    pub fn new(
        duration_secs: f64,
        start_secs: f64,
        rate: f64,
        loop_mode: LoopMode,
        loop_count: Option<u32>,
    ) -> Result<Self, PlaybackError> {
        if !duration_secs.is_finite() || duration_secs < 0.0 {
            return Err(PlaybackError::BadDuration(duration_secs));
        }
        if !start_secs.is_finite() {
            return Err(PlaybackError::StartNotFinite(start_secs));
        }
        if !rate.is_finite() {
            return Err(PlaybackError::RateNotFinite(rate));
        }
        if loop_count == Some(0) {
            return Err(PlaybackError::ZeroLoopCount);
        }
        Ok(Playback {
            start_secs,
            rate,
            loop_mode,
            loop_count,
            duration_secs,
            progress_offset_secs: 0.0,
        })
    }

    /// Forward, rate 1, from global time 0, playing once.
    pub fn once(duration_secs: f64) -> Result<Self, PlaybackError> {
        Self::new(duration_secs, 0.0, 1.0, LoopMode::Once, None)
    }

    /// Forward, rate 1, from `start_secs`, repeating forever.
    pub fn repeat(duration_secs: f64, start_secs: f64) -> Result<Self, PlaybackError> {
        Self::new(duration_secs, start_secs, 1.0, LoopMode::Repeat, None)
    }

    /// Global start time, seconds.
    #[must_use]
    pub fn start_secs(&self) -> f64 {
        self.start_secs
    }
    /// Playback rate.
    #[must_use]
    pub fn rate(&self) -> f64 {
        self.rate
    }
    /// Loop mode.
    #[must_use]
    pub fn loop_mode(&self) -> LoopMode {
        self.loop_mode
    }
    /// Clip duration, seconds.
    #[must_use]
    pub fn duration_secs(&self) -> f64 {
        self.duration_secs
    }

    /// Number of passes before the clip holds (`None` = forever).
    #[must_use]
    pub fn passes(&self) -> Option<u64> {
        match self.loop_mode {
            LoopMode::Once => Some(1),
            _ => self.loop_count.map(u64::from),
        }
    }

    /// Total local progress of a finite playback, seconds (`passes · duration`).
    #[must_use]
    pub fn total_progress_secs(&self) -> Option<f64> {
        self.passes().map(|n| n as f64 * self.duration_secs)
    }

    /// Global time at which a finite playback ends (`None` when it never ends or the rate
    /// is 0).
    #[must_use]
    pub fn end_secs(&self) -> Option<f64> {
        if self.rate == 0.0 {
            return None;
        }
        self.total_progress_secs()
            .and_then(|p| self.global_secs_at_progress(p))
    }

    /// Unclamped progress `(t − start) · |rate|` local seconds (negative before the start;
    /// plus the progress carried over by [`Self::with_rate_at`]).
    pub fn raw_progress_secs(&self, global_secs: f64) -> Result<f64, PlaybackError> {
        let t = check_finite("global time", global_secs)?;
        Ok(self.progress_offset_secs + (t - self.start_secs) * self.rate.abs())
    }

    /// Progress clamped to `[0, total]`.
    #[must_use]
    pub(crate) fn clamp_progress(&self, p: f64) -> f64 {
        let p = p.max(0.0);
        match self.total_progress_secs() {
            Some(total) => p.min(total),
            None => p,
        }
    }

    /// True when pass `k` runs backwards through the clip.
    #[must_use]
    pub fn pass_reversed(&self, pass: u64) -> bool {
        let base = self.rate < 0.0;
        match self.loop_mode {
            LoopMode::PingPong => base ^ (pass % 2 == 1),
            _ => base,
        }
    }

    /// State at clamped progress `p` (local seconds travelled).
    #[must_use]
    pub fn state_at_progress(&self, p: f64) -> PlaybackState {
        let d = self.duration_secs;
        let p = self.clamp_progress(p);
        if d <= 0.0 {
            return PlaybackState {
                local_secs: 0.0,
                ratio: 0.0,
                pass: 0,
                reversed: self.pass_reversed(0),
                finished: self.total_progress_secs().is_some(),
            };
        }
        let finished = self.total_progress_secs().is_some_and(|total| p >= total);
        let (pass, offset) = if finished {
            // Hold the pose that ends the last pass.
            (self.passes().unwrap_or(1) - 1, d)
        } else {
            let k = (p / d).floor();
            let mut f = p - k * d;
            let mut k = k as u64;
            // Guard rounding: keep f in [0, d).
            if f >= d {
                f -= d;
                k += 1;
            }
            (k, f.max(0.0))
        };
        let reversed = self.pass_reversed(pass);
        let local = if reversed { d - offset } else { offset };
        PlaybackState {
            local_secs: local,
            ratio: local / d,
            pass,
            reversed,
            finished,
        }
    }

    /// State at global time `global_secs`.
    pub fn state(&self, global_secs: f64) -> Result<PlaybackState, PlaybackError> {
        Ok(self.state_at_progress(self.raw_progress_secs(global_secs)?))
    }

    /// Clip-local time at global time `global_secs`, seconds in `[0, duration]`.
    pub fn local_secs(&self, global_secs: f64) -> Result<f64, PlaybackError> {
        Ok(self.state(global_secs)?.local_secs)
    }

    /// Normalized time at global time `global_secs`, in `[0, 1]`.
    pub fn ratio(&self, global_secs: f64) -> Result<f64, PlaybackError> {
        Ok(self.state(global_secs)?.ratio)
    }

    /// Global time at which progress `p` (local seconds travelled) is reached; `None` when
    /// the rate is 0.
    #[must_use]
    pub fn global_secs_at_progress(&self, p: f64) -> Option<f64> {
        (self.rate != 0.0)
            .then(|| self.start_secs + (p - self.progress_offset_secs) / self.rate.abs())
    }

    /// Returns a copy whose rate changes to `rate` at global time `at_secs` without a jump
    /// in the clip-local time: the playback is re-anchored at `at_secs` on its current pass
    /// (a change of sign turns the current pass around). Rate 0 holds the current pose.
    pub fn with_rate_at(&self, at_secs: f64, rate: f64) -> Result<Self, PlaybackError> {
        if !rate.is_finite() {
            return Err(PlaybackError::RateNotFinite(rate));
        }
        let p = self.clamp_progress(self.raw_progress_secs(at_secs)?);
        let now = self.state_at_progress(p);
        let mut next = *self;
        next.rate = rate;
        next.start_secs = at_secs;
        let d = self.duration_secs;
        next.progress_offset_secs = if d > 0.0 && next.pass_reversed(now.pass) != now.reversed {
            // Same pass, same local time, other direction: offset f becomes d − f.
            let pass_start = now.pass as f64 * d;
            pass_start + (d - (p - pass_start).clamp(0.0, d))
        } else {
            p
        };
        Ok(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pb(d: f64, rate: f64, mode: LoopMode, count: Option<u32>) -> Playback {
        Playback::new(d, 0.0, rate, mode, count).unwrap()
    }

    fn local(p: &Playback, t: f64) -> f64 {
        p.local_secs(t).unwrap()
    }

    #[test]
    fn once_clamps_at_both_ends() {
        let p = pb(2.0, 1.0, LoopMode::Once, None);
        assert_eq!(local(&p, -1.0), 0.0);
        assert_eq!(local(&p, 0.0), 0.0);
        assert_eq!(local(&p, 1.5), 1.5);
        assert_eq!(local(&p, 2.0), 2.0, "exactly at the end: last pose");
        assert_eq!(local(&p, 2.0 - 1e-9), 2.0 - 1e-9);
        assert_eq!(local(&p, 100.0), 2.0);
        assert!(p.state(3.0).unwrap().finished);
        assert!(!p.state(1.0).unwrap().finished);
        assert_eq!(p.end_secs(), Some(2.0));
    }

    #[test]
    fn repeat_shows_first_pose_exactly_at_multiples() {
        let p = pb(2.0, 1.0, LoopMode::Repeat, None);
        for k in 1..10 {
            let t = 2.0 * k as f64;
            assert_eq!(local(&p, t), 0.0, "t = {t}");
            assert_eq!(p.state(t).unwrap().pass, k);
            let before = local(&p, t - 1e-9);
            assert!((before - (2.0 - 1e-9)).abs() < 1e-12, "{before}");
        }
        assert_eq!(local(&p, 5.5), 1.5);
        assert_eq!(p.ratio(5.5).unwrap(), 0.75);
        assert_eq!(p.end_secs(), None);
    }

    #[test]
    fn repeat_with_count_holds_last_pose() {
        let p = pb(2.0, 1.0, LoopMode::Repeat, Some(3));
        assert_eq!(local(&p, 4.0), 0.0);
        assert_eq!(local(&p, 5.0), 1.0);
        assert_eq!(
            local(&p, 6.0),
            2.0,
            "end of the last pass holds the last pose"
        );
        assert_eq!(local(&p, 60.0), 2.0);
        assert_eq!(p.state(60.0).unwrap().pass, 2);
        assert_eq!(p.end_secs(), Some(6.0));
    }

    #[test]
    fn fractional_and_fast_rates_scale_the_timeline() {
        let half = pb(2.0, 0.5, LoopMode::Repeat, None);
        assert_eq!(local(&half, 1.0), 0.5);
        assert_eq!(
            local(&half, 4.0),
            0.0,
            "a 2 s clip at rate 0.5 loops every 4 s"
        );
        let double = pb(2.0, 2.0, LoopMode::Once, None);
        assert_eq!(local(&double, 0.75), 1.5);
        assert_eq!(double.end_secs(), Some(1.0), "occupies 1/R of its length");
        let third = pb(1.0, 1.0 / 3.0, LoopMode::Repeat, None);
        assert!((local(&third, 1.0) - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn reverse_starts_at_end_and_wraps_across_zero() {
        let p = pb(2.0, -1.0, LoopMode::Repeat, None);
        assert_eq!(local(&p, 0.0), 2.0, "reverse pass begins at the clip's end");
        assert_eq!(local(&p, 0.5), 1.5);
        let just_before = local(&p, 2.0 - 1e-9);
        assert!(just_before > 0.0 && just_before < 1e-8, "{just_before}");
        assert_eq!(local(&p, 2.0), 2.0, "across 0 it wraps to the end");
        assert_eq!(local(&p, 2.5), 1.5);
        assert!(p.state(1.0).unwrap().reversed);
        let once = pb(2.0, -2.0, LoopMode::Once, None);
        assert_eq!(local(&once, 0.25), 1.5);
        assert_eq!(
            local(&once, 1.0),
            0.0,
            "reverse once ends on the first pose"
        );
        assert_eq!(local(&once, 9.0), 0.0);
    }

    #[test]
    fn ping_pong_turns_at_both_ends() {
        let p = pb(2.0, 1.0, LoopMode::PingPong, None);
        assert_eq!(local(&p, 1.0), 1.0);
        assert_eq!(local(&p, 2.0), 2.0, "turn point at the end");
        assert!((local(&p, 2.0 - 1e-9) - 2.0).abs() < 1e-8);
        assert_eq!(local(&p, 2.5), 1.5);
        assert_eq!(local(&p, 4.0), 0.0, "turn point at the start");
        assert_eq!(local(&p, 4.5), 0.5);
        assert!(p.state(3.0).unwrap().reversed);
        assert!(!p.state(4.0).unwrap().reversed);
        let rev = pb(2.0, -1.0, LoopMode::PingPong, None);
        assert_eq!(local(&rev, 0.5), 1.5);
        assert_eq!(local(&rev, 2.0), 0.0);
        assert_eq!(local(&rev, 2.5), 0.5);
        let counted = pb(2.0, 1.0, LoopMode::PingPong, Some(2));
        assert_eq!(local(&counted, 3.0), 1.0);
        assert_eq!(local(&counted, 4.0), 0.0, "two legs: back at the start");
        assert_eq!(local(&counted, 40.0), 0.0);
    }

    #[test]
    fn start_time_offsets_the_timeline() {
        let p = Playback::new(1.0, 10.0, 1.0, LoopMode::Repeat, None).unwrap();
        assert_eq!(
            local(&p, 9.0),
            0.0,
            "before the start it holds the start pose"
        );
        assert_eq!(local(&p, 10.25), 0.25);
        assert_eq!(local(&p, 12.0), 0.0);
    }

    #[test]
    fn zero_rate_and_zero_duration() {
        let hold = pb(2.0, 0.0, LoopMode::Repeat, None);
        assert_eq!(local(&hold, 100.0), 0.0);
        assert_eq!(hold.end_secs(), None);
        let empty = pb(0.0, 1.0, LoopMode::Repeat, None);
        assert_eq!(local(&empty, 5.0), 0.0);
        assert_eq!(empty.ratio(5.0).unwrap(), 0.0);
    }

    #[test]
    fn invalid_input_is_a_typed_error() {
        let err = |r: Result<Playback, PlaybackError>| r.unwrap_err();
        assert_eq!(
            err(Playback::new(1.0, 0.0, f64::NAN, LoopMode::Once, None)).to_string(),
            "playback rate NaN is not finite"
        );
        assert!(matches!(
            err(Playback::new(1.0, 0.0, f64::INFINITY, LoopMode::Once, None)),
            PlaybackError::RateNotFinite(_)
        ));
        assert!(matches!(
            err(Playback::new(1.0, f64::NAN, 1.0, LoopMode::Once, None)),
            PlaybackError::StartNotFinite(_)
        ));
        assert!(matches!(
            err(Playback::new(-1.0, 0.0, 1.0, LoopMode::Once, None)),
            PlaybackError::BadDuration(_)
        ));
        assert!(matches!(
            err(Playback::new(1.0, 0.0, 1.0, LoopMode::Repeat, Some(0))),
            PlaybackError::ZeroLoopCount
        ));
        let p = pb(1.0, 1.0, LoopMode::Repeat, None);
        assert!(p.local_secs(f64::NAN).is_err());
        assert!(p.local_secs(f64::NEG_INFINITY).is_err());
        assert!("sideways".parse::<LoopMode>().is_err());
        assert_eq!("pingpong".parse::<LoopMode>().unwrap(), LoopMode::PingPong);
    }

    #[test]
    fn after_24_hours_local_time_is_exact_to_a_nanosecond() {
        let d = 0.708_f64; // Fox Walk
        let p = Playback::new(d, 3.0, 1.0, LoopMode::Repeat, None).unwrap();
        let day = 86_400.0;
        // Global time exactly k cycles + 0.25 s after a start a day ago.
        let k = (day / d).floor();
        let t = 3.0 + k * d + 0.25;
        let l = local(&p, t);
        assert!((l - 0.25).abs() < 1e-9, "error {} s", (l - 0.25).abs());
        // f32 global time cannot even represent that instant to a millisecond.
        let t32 = t as f32;
        assert!((f64::from(t32) - t).abs() > 1e-4);
    }

    #[test]
    fn rate_change_keeps_local_time_continuous() {
        let p = pb(2.0, 1.0, LoopMode::Repeat, None);
        let q = p.with_rate_at(5.5, 2.0).unwrap();
        assert!((local(&q, 5.5) - 1.5).abs() < 1e-12);
        assert!((local(&q, 5.75) - 0.0).abs() < 1e-12);
        let r = p.with_rate_at(5.5, -1.0).unwrap();
        assert!((local(&r, 5.5) - 1.5).abs() < 1e-12);
        assert!((local(&r, 6.0) - 1.0).abs() < 1e-12);
    }

    proptest::proptest! {
        #[test]
        fn local_time_stays_in_range(
            d in 0.01f64..10.0,
            rate in -5.0f64..5.0,
            t in -100.0f64..1000.0,
            mode in 0u8..3,
        ) {
            let mode = [LoopMode::Once, LoopMode::Repeat, LoopMode::PingPong][mode as usize];
            let p = pb(d, rate, mode, None);
            let s = p.state(t).unwrap();
            proptest::prop_assert!(s.local_secs >= 0.0 && s.local_secs <= d);
            proptest::prop_assert!(s.ratio >= 0.0 && s.ratio <= 1.0);
        }

        #[test]
        fn repeat_is_periodic(d in 0.1f64..5.0, t in 0.0f64..100.0, k in 1u32..50) {
            let p = pb(d, 1.0, LoopMode::Repeat, None);
            let a = p.local_secs(t).unwrap();
            let b = p.local_secs(t + f64::from(k) * d).unwrap();
            // Equal up to rounding, or on opposite sides of a wrap.
            let diff = (a - b).abs();
            proptest::prop_assert!(diff < 1e-9 || (d - diff).abs() < 1e-9, "{} vs {}", a, b);
        }
    }
}
