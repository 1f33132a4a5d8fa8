//! Clocks: global time in `f64` seconds, a master clock shared by many characters, and
//! per-clip local clocks.
//!
//! ## Why `f64`
//! An `f32` second counter has a resolution of about 8 ms after 24 hours (2^16.4 s), so a
//! 30 Hz clip sampled from it stutters. An `f64` counter has a resolution of about
//! 1.5e-11 s after 24 hours, and a clip-local time derived from it (see
//! [`crate::playback::Playback`]) is exact to well under a microsecond. Clip-local times
//! are converted to `f32` only at the very end, after the subtraction of the start time
//! and the wrap into `[0, duration]`, where `f32` is ample.
//!
//! ## Global vs local clocks
//! With a **global clock** every playing clip is described by the global time it started
//! at (and its rate and loop mode); its local time is a pure function of "now", so two
//! clips started at the same global time stay frame-exact no matter which subsystem
//! started them, or in which order characters are updated. With **local clocks** each clip
//! keeps its own counter, advanced by the frame's time step when its owner is updated; a
//! clip started by a subsystem that runs after its owner was updated gets its first
//! advance one frame late (see `examples/punch_hit_reaction.rs`). Both are offered:
//! [`MasterClock`] + [`CharacterClock`] for the first, [`LocalClock`] for the second.

/// Why a clock refused a time or step.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TimeError {
    #[error("{what}: {value} is not finite")]
    /// A time value is NaN or infinite.
    NotFinite {
        /// Which value (e.g. a step or scale).
        what: &'static str,
        /// The value given.
        value: f64,
    },
    #[error("{what}: {value} is negative")]
    /// A time value that must be >= 0 is negative (master clock scale or step).
    Negative {
        /// Which value (e.g. `"master clock step"`).
        what: &'static str,
        /// The value given.
        value: f64,
    },
}

/// Checks that a time or step is finite.
pub(crate) fn check_finite(what: &'static str, value: f64) -> Result<f64, TimeError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(TimeError::NotFinite { what, value })
    }
}

/// The game's master clock: seconds since it was created (`f64`, accumulated with
/// compensated summation so that millions of small steps do not drift), advanced once per frame,
/// optionally scaled (slow motion) or paused. Shared by reference among every character
/// that follows it; characters never advance it themselves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MasterClock {
    now_secs: f64,
    /// Kahan compensation: the low-order bits lost by the last additions.
    carry_secs: f64,
    /// Multiplies every step: 1 = real time, 0.5 = half speed, 0 = paused. Never negative.
    scale: f64,
    frame: u64,
}

impl Default for MasterClock {
    fn default() -> Self {
        Self::new()
    }
}

impl MasterClock {
    /// A clock at 0 s, scale 1.
    #[must_use]
    pub const fn new() -> Self {
        MasterClock {
            now_secs: 0.0,
            carry_secs: 0.0,
            scale: 1.0,
            frame: 0,
        }
    }

    /// A clock starting at `now_secs`.
    pub fn starting_at(now_secs: f64) -> Result<Self, TimeError> {
        Ok(MasterClock {
            now_secs: check_finite("master clock start", now_secs)?,
            ..Self::new()
        })
    }

    /// Current global time, seconds.
    #[must_use]
    pub fn now_secs(&self) -> f64 {
        self.now_secs
    }

    /// Frames advanced so far.
    #[must_use]
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Time scale (1 = real time).
    #[must_use]
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Sets the time scale; must be finite and `>= 0` (0 pauses).
    pub fn set_scale(&mut self, scale: f64) -> Result<(), TimeError> {
        check_finite("master clock scale", scale)?;
        if scale < 0.0 {
            return Err(TimeError::Negative {
                what: "master clock scale",
                value: scale,
            });
        }
        self.scale = scale;
        Ok(())
    }

    /// Advances by one frame of `real_dt_secs` (finite, `>= 0`) times the scale; returns the
    /// new global time.
    pub fn advance(&mut self, real_dt_secs: f64) -> Result<f64, TimeError> {
        check_finite("master clock step", real_dt_secs)?;
        if real_dt_secs < 0.0 {
            return Err(TimeError::Negative {
                what: "master clock step",
                value: real_dt_secs,
            });
        }
        // Compensated (Kahan) summation: a day of 1/60 s steps accumulates to within one
        // rounding of the exact sum (plain summation drifts by > 1 µs).
        let y = real_dt_secs * self.scale - self.carry_secs;
        let t = self.now_secs + y;
        self.carry_secs = (t - self.now_secs) - y;
        self.now_secs = t;
        self.frame += 1;
        Ok(self.now_secs)
    }
}

/// A character's view of a [`MasterClock`]: the character's timeline starts when it
/// spawns, so its time is `master.now_secs() - spawn_secs`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CharacterClock {
    /// Global time at which the character spawned, seconds.
    pub spawn_secs: f64,
}

impl CharacterClock {
    /// A character spawned at the master clock's current time.
    #[must_use]
    pub fn spawned_now(master: &MasterClock) -> Self {
        CharacterClock {
            spawn_secs: master.now_secs(),
        }
    }

    /// Seconds since spawn on `master` (negative before the spawn).
    #[must_use]
    pub fn time_since_spawn_secs(&self, master: &MasterClock) -> f64 {
        master.now_secs() - self.spawn_secs
    }

    /// Converts a character time (seconds since spawn) to global time.
    #[must_use]
    pub fn to_global_secs(&self, character_secs: f64) -> f64 {
        self.spawn_secs + character_secs
    }
}

/// A per-clip local clock: a counter that starts at 0 when the clip starts and is advanced
/// by the owner's update. Frame-order dependent by nature (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LocalClock {
    elapsed_secs: f64,
}

impl LocalClock {
    /// A clock at 0 s.
    #[must_use]
    pub const fn new() -> Self {
        LocalClock { elapsed_secs: 0.0 }
    }

    /// Seconds accumulated since the clip started.
    #[must_use]
    pub fn elapsed_secs(&self) -> f64 {
        self.elapsed_secs
    }

    /// Adds a step (finite; may be negative to scrub back).
    pub fn advance(&mut self, dt_secs: f64) -> Result<f64, TimeError> {
        self.elapsed_secs += check_finite("local clock step", dt_secs)?;
        Ok(self.elapsed_secs)
    }

    /// Back to 0 s.
    pub fn restart(&mut self) {
        self.elapsed_secs = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn master_clock_scales_and_counts_frames() {
        let mut m = MasterClock::new();
        m.advance(0.5).unwrap();
        m.set_scale(0.5).unwrap();
        m.advance(1.0).unwrap();
        assert_eq!(m.now_secs(), 1.0);
        assert_eq!(m.frame(), 2);
        m.set_scale(0.0).unwrap();
        m.advance(3.0).unwrap();
        assert_eq!(m.now_secs(), 1.0);
    }

    #[test]
    fn clocks_reject_non_finite_and_negative() {
        let mut m = MasterClock::new();
        assert!(matches!(
            m.advance(f64::NAN),
            Err(TimeError::NotFinite { .. })
        ));
        assert!(matches!(m.advance(-1.0), Err(TimeError::Negative { .. })));
        assert!(m.set_scale(f64::INFINITY).is_err());
        assert!(m.set_scale(-2.0).is_err());
        assert!(MasterClock::starting_at(f64::NAN).is_err());
        let mut l = LocalClock::new();
        assert!(l.advance(f64::NEG_INFINITY).is_err());
        assert_eq!(l.elapsed_secs(), 0.0);
        assert_eq!(m.now_secs(), 0.0, "a refused step changes nothing");
    }

    #[test]
    fn character_clock_counts_from_spawn() {
        let mut m = MasterClock::starting_at(10.0).unwrap();
        let c = CharacterClock::spawned_now(&m);
        m.advance(0.25).unwrap();
        assert_eq!(c.time_since_spawn_secs(&m), 0.25);
        assert_eq!(c.to_global_secs(0.25), 10.25);
    }

    #[test]
    fn a_day_of_60hz_frames_keeps_sub_microsecond_resolution() {
        // 24 h of 1/60 s steps, accumulated one by one as a game would.
        let mut m = MasterClock::new();
        let frames = 24 * 3600 * 60;
        for _ in 0..frames {
            m.advance(1.0 / 60.0).unwrap();
        }
        let exact = 86_400.0;
        assert!(
            (m.now_secs() - exact).abs() < 1e-6,
            "{}",
            m.now_secs() - exact
        );
        // The same counter in f32 would be off by far more.
        let mut t32 = 0.0f32;
        for _ in 0..frames {
            t32 += 1.0 / 60.0;
        }
        assert!((f64::from(t32) - exact).abs() > 1.0);
    }
}
