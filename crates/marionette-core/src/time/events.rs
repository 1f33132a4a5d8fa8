//! Events (notifies) at clip-local times: foot plants, sound cues, hit frames, the edges of
//! a quick-time-event window.
//!
//! For a global time step `t0 → t1` a playback reports every event whose occurrence lies in
//! the half-open span `(t0, t1]` (for a backward step, `[t1, t0)`, reported in the order
//! crossed). Adjacent steps `(t0, t1]`, `(t1, t2]` partition the timeline, so each
//! occurrence is reported **exactly once**, in order, across loop wraps, reverse play,
//! ping-pong turns and steps that span several passes.
//!
//! The test is made in *progress* space (see [`crate::playback`]): an event at local time
//! `e` occurs on pass `k` at progress `k·d + e` (forward pass) or `k·d + (d − e)` (reversed
//! pass). Both bounds of a step are mapped with the same function, so no rounding can make
//! an occurrence fall in two steps or in none. An event at local 0 on the first pass occurs
//! at the start time itself: step from a time before the start (the previous frame) to see
//! it. With [`crate::LoopMode::Repeat`], events at local `d` and at local 0 both occur at a
//! pass boundary, the one ending the old pass first; a ping-pong turn point is touched once,
//! so an event there occurs once (on the pass that ends there).

use crate::playback::{Playback, PlaybackError};

/// One event on a clip's local timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipEvent {
    /// The event's name, reported when it fires.
    pub name: String,
    /// Clip-local time, seconds, in `[0, duration]`.
    pub time_secs: f64,
}

/// Why an event track or query was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EventError {
    #[error("event {index} ('{name}'): time {time_secs} is not finite")]
    /// An event time is NaN or infinite.
    TimeNotFinite {
        /// Event index in the track.
        index: usize,
        /// Event name.
        name: String,
        /// The time given, seconds.
        time_secs: f64,
    },
    #[error(
        "event {index} ('{name}'): time {time_secs} s is outside the clip [0, {duration_secs}] s"
    )]
    /// An event time lies outside `[0, duration]`.
    OutOfClip {
        /// Event index in the track.
        index: usize,
        /// Event name.
        name: String,
        /// The time given, seconds.
        time_secs: f64,
        /// The clip duration, seconds.
        duration_secs: f64,
    },
    #[error("clip duration {0} must be finite and >= 0")]
    /// The clip duration is not finite or negative; holds it, seconds.
    BadDuration(f64),
    #[error("step spans {passes} passes, more than the limit of {limit}")]
    /// A query step would cross more clip passes than the limit (a huge step on a short clip).
    TooManyPasses {
        /// Passes the step spans.
        passes: f64,
        /// The most passes one query may cover.
        limit: u64,
    },
    #[error(transparent)]
    /// The playback the query uses was rejected.
    Playback(#[from] PlaybackError),
}

/// Events of one clip, sorted by local time (stable for equal times).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EventTrack {
    events: Vec<ClipEvent>,
    duration_secs: f64,
}

/// An event occurrence found by [`EventTrack::crossed`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FiredEvent {
    /// Index into [`EventTrack::events`].
    pub event: usize,
    /// Clip-local time of the event, seconds.
    pub local_secs: f64,
    /// The pass it occurred on (0-based).
    pub pass: u64,
    /// Global time of the occurrence, seconds (`None` for a rate-0 playback).
    pub global_secs: Option<f64>,
}

/// Most passes one step may span (a guard against a runaway step on a tiny clip).
pub const MAX_PASSES_PER_STEP: u64 = 1 << 20;

impl EventTrack {
    /// Validates and sorts events for a clip of `duration_secs`.
    pub fn new(duration_secs: f64, mut events: Vec<ClipEvent>) -> Result<Self, EventError> {
        if !duration_secs.is_finite() || duration_secs < 0.0 {
            return Err(EventError::BadDuration(duration_secs));
        }
        for (index, e) in events.iter().enumerate() {
            if !e.time_secs.is_finite() {
                return Err(EventError::TimeNotFinite {
                    index,
                    name: e.name.clone(),
                    time_secs: e.time_secs,
                });
            }
            if e.time_secs < 0.0 || e.time_secs > duration_secs {
                return Err(EventError::OutOfClip {
                    index,
                    name: e.name.clone(),
                    time_secs: e.time_secs,
                    duration_secs,
                });
            }
        }
        events.sort_by(|a, b| a.time_secs.total_cmp(&b.time_secs));
        Ok(EventTrack {
            events,
            duration_secs,
        })
    }

    /// The events, sorted by local time.
    #[must_use]
    pub fn events(&self) -> &[ClipEvent] {
        &self.events
    }

    /// Index of the first event called `name`.
    #[must_use]
    pub fn find(&self, name: &str) -> Option<usize> {
        self.events.iter().position(|e| e.name == name)
    }

    /// Calls `fire` for every event occurrence crossed by the step `from_secs → to_secs`
    /// (global seconds) of `playback`, in the order crossed. Allocates nothing.
    ///
    /// `playback` should be made for the same clip duration as the track.
    pub fn crossed(
        &self,
        playback: &Playback,
        from_secs: f64,
        to_secs: f64,
        mut fire: impl FnMut(FiredEvent),
    ) -> Result<(), EventError> {
        let r0 = playback.raw_progress_secs(from_secs)?;
        let r1 = playback.raw_progress_secs(to_secs)?;
        if self.events.is_empty() || r0 == r1 {
            return Ok(());
        }
        let forward = r1 > r0;
        let (lo, hi) = if forward { (r0, r1) } else { (r1, r0) };
        let step = Step { lo, hi, forward };
        let d = self.duration_secs;
        if d <= 0.0 {
            // Every event is at 0 and occurs once, at progress 0.
            self.fire_pass(playback, 0, playback.pass_reversed(0), step, &mut fire);
            return Ok(());
        }
        // Occurrences lie in [0, total]; pass k's in [k·d, (k+1)·d].
        let lo_c = lo.max(0.0);
        let hi_c = playback
            .total_progress_secs()
            .map_or(hi, |total| hi.min(total));
        if hi_c < lo_c {
            return Ok(());
        }
        let span = (hi_c - lo_c) / d;
        if span > MAX_PASSES_PER_STEP as f64 {
            return Err(EventError::TooManyPasses {
                passes: span,
                limit: MAX_PASSES_PER_STEP,
            });
        }
        let first = (lo_c / d).floor() as u64;
        let mut last = (hi_c / d).floor() as u64;
        if let Some(n) = playback.passes() {
            last = last.min(n - 1);
        }
        if first > last {
            return Ok(());
        }
        if forward {
            for k in first..=last {
                self.fire_pass(playback, k, playback.pass_reversed(k), step, &mut fire);
            }
        } else {
            for k in (first..=last).rev() {
                self.fire_pass(playback, k, playback.pass_reversed(k), step, &mut fire);
            }
        }
        Ok(())
    }

    /// Collects [`Self::crossed`] into `out` (cleared first).
    pub fn crossed_into(
        &self,
        playback: &Playback,
        from_secs: f64,
        to_secs: f64,
        out: &mut Vec<FiredEvent>,
    ) -> Result<(), EventError> {
        out.clear();
        self.crossed(playback, from_secs, to_secs, |e| out.push(e))
    }

    /// Fires the events of pass `k` that lie inside the step, in crossing order.
    fn fire_pass(
        &self,
        playback: &Playback,
        k: u64,
        reversed: bool,
        step: Step,
        fire: &mut impl FnMut(FiredEvent),
    ) {
        let d = self.duration_secs;
        let base = k as f64 * d;
        let n = self.events.len();
        // A forward pass meets events by ascending local time, a reversed pass by
        // descending local time; a backward step meets them the other way round.
        let ascending = step.forward != reversed;
        for i in 0..n {
            let index = if ascending { i } else { n - 1 - i };
            let e = &self.events[index];
            let progress = if reversed {
                base + (d - e.time_secs)
            } else {
                base + e.time_secs
            };
            // A ping-pong turn point is touched once: it belongs to the pass it ends.
            let turn = k > 0
                && playback.loop_mode() == crate::playback::LoopMode::PingPong
                && progress == base;
            if !turn && step.contains(progress) {
                fire(FiredEvent {
                    event: index,
                    local_secs: e.time_secs,
                    pass: k,
                    global_secs: playback.global_secs_at_progress(progress),
                });
            }
        }
    }
}

/// A step in progress space: `(lo, hi]` forward, `[lo, hi)` backward.
#[derive(Clone, Copy)]
struct Step {
    lo: f64,
    hi: f64,
    forward: bool,
}

impl Step {
    #[inline]
    fn contains(self, x: f64) -> bool {
        if self.forward {
            self.lo < x && x <= self.hi
        } else {
            self.lo <= x && x < self.hi
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::playback::LoopMode;

    fn track(d: f64, events: &[(&str, f64)]) -> EventTrack {
        EventTrack::new(
            d,
            events
                .iter()
                .map(|&(name, time_secs)| ClipEvent {
                    name: name.into(),
                    time_secs,
                })
                .collect(),
        )
        .unwrap()
    }

    fn names(track: &EventTrack, pb: &Playback, t0: f64, t1: f64) -> Vec<(String, u64)> {
        let mut out = Vec::new();
        track.crossed_into(pb, t0, t1, &mut out).unwrap();
        out.iter()
            .map(|f| (track.events()[f.event].name.clone(), f.pass))
            .collect()
    }

    fn n(v: &[(&str, u64)]) -> Vec<(String, u64)> {
        v.iter().map(|&(s, k)| (s.to_string(), k)).collect()
    }

    fn feet() -> EventTrack {
        track(1.0, &[("right", 0.75), ("left", 0.25)])
    }

    #[test]
    fn forward_steps_fire_each_event_once() {
        let t = feet();
        let pb = Playback::repeat(1.0, 0.0).unwrap();
        assert_eq!(names(&t, &pb, 0.0, 0.25), n(&[("left", 0)]));
        assert_eq!(names(&t, &pb, 0.25, 0.5), n(&[]), "(t0, t1]: not twice");
        assert_eq!(
            names(&t, &pb, 0.5, 1.3),
            n(&[("right", 0), ("left", 1)]),
            "across the wrap"
        );
        assert_eq!(
            names(&t, &pb, 0.1, 3.1),
            n(&[
                ("left", 0),
                ("right", 0),
                ("left", 1),
                ("right", 1),
                ("left", 2),
                ("right", 2)
            ]),
            "one step spanning several loops"
        );
    }

    #[test]
    fn global_time_of_each_occurrence() {
        let t = feet();
        let pb = Playback::new(1.0, 10.0, 2.0, LoopMode::Repeat, None).unwrap();
        let mut out = Vec::new();
        t.crossed_into(&pb, 10.0, 11.0, &mut out).unwrap();
        let times: Vec<f64> = out.iter().map(|f| f.global_secs.unwrap()).collect();
        assert_eq!(times, vec![10.125, 10.375, 10.625, 10.875]);
    }

    #[test]
    fn reverse_play_meets_events_backwards() {
        let t = feet();
        let pb = Playback::new(1.0, 0.0, -1.0, LoopMode::Repeat, None).unwrap();
        // Local time runs 1 → 0: right (0.75) at t = 0.25, left (0.25) at t = 0.75.
        assert_eq!(names(&t, &pb, 0.0, 0.25), n(&[("right", 0)]));
        assert_eq!(
            names(&t, &pb, 0.5, 1.5),
            n(&[("left", 0), ("right", 1)]),
            "reverse across 0"
        );
    }

    #[test]
    fn ping_pong_alternates_order_and_turn_points_fire_once() {
        let t = track(1.0, &[("start", 0.0), ("mid", 0.5), ("end", 1.0)]);
        let pb = Playback::new(1.0, 0.0, 1.0, LoopMode::PingPong, None).unwrap();
        assert_eq!(
            names(&t, &pb, -0.1, 3.0),
            n(&[
                ("start", 0),
                ("mid", 0),
                ("end", 0), // turn point: once, not again as pass 1 starts
                ("mid", 1),
                ("start", 1),
                ("mid", 2),
                ("end", 2),
            ])
        );
        // Split exactly at the turn point: same occurrences, none lost or doubled.
        let mut split = names(&t, &pb, -0.1, 1.0);
        split.extend(names(&t, &pb, 1.0, 3.0));
        assert_eq!(split, names(&t, &pb, -0.1, 3.0));
    }

    #[test]
    fn once_and_loop_count_stop_firing() {
        let t = feet();
        let once = Playback::once(1.0).unwrap();
        assert_eq!(names(&t, &once, 0.0, 10.0), n(&[("left", 0), ("right", 0)]));
        assert_eq!(names(&t, &once, 1.0, 10.0), n(&[]));
        let twice = Playback::new(1.0, 0.0, 1.0, LoopMode::Repeat, Some(2)).unwrap();
        assert_eq!(names(&t, &twice, 0.0, 10.0).len(), 4);
        let end = track(1.0, &[("end", 1.0)]);
        assert_eq!(
            names(&end, &once, 0.5, 1.0),
            n(&[("end", 0)]),
            "exactly at the end"
        );
        assert_eq!(names(&end, &once, 1.0, 2.0), n(&[]));
    }

    #[test]
    fn event_at_zero_fires_when_stepping_onto_the_start() {
        let t = track(1.0, &[("go", 0.0)]);
        let pb = Playback::new(1.0, 5.0, 1.0, LoopMode::Repeat, None).unwrap();
        assert_eq!(names(&t, &pb, 4.9, 5.0), n(&[("go", 0)]));
        assert_eq!(names(&t, &pb, 5.0, 5.9), n(&[]));
        assert_eq!(names(&t, &pb, 5.9, 6.0), n(&[("go", 1)]), "repeat boundary");
    }

    #[test]
    fn backward_step_reports_in_crossing_order() {
        let t = feet();
        let pb = Playback::repeat(1.0, 0.0).unwrap();
        assert_eq!(names(&t, &pb, 1.3, 0.5), n(&[("left", 1), ("right", 0)]));
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let err = EventTrack::new(
            1.0,
            vec![ClipEvent {
                name: "x".into(),
                time_secs: 2.0,
            }],
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "event 0 ('x'): time 2 s is outside the clip [0, 1] s"
        );
        assert!(EventTrack::new(
            1.0,
            vec![ClipEvent {
                name: "n".into(),
                time_secs: f64::NAN
            }]
        )
        .is_err());
        let pb = Playback::repeat(1.0, 0.0).unwrap();
        assert!(feet().crossed(&pb, 0.0, f64::NAN, |_| {}).is_err());
        let tiny = Playback::repeat(1e-6, 0.0).unwrap();
        let t = track(1e-6, &[("x", 0.0)]);
        assert!(matches!(
            t.crossed(&tiny, 0.0, 1e6, |_| {}),
            Err(EventError::TooManyPasses { .. })
        ));
    }

    proptest::proptest! {
        /// Splitting a step anywhere never loses or doubles an occurrence.
        #[test]
        fn steps_partition_occurrences(
            d in 0.05f64..3.0,
            rate in -4.0f64..4.0,
            mode in 0u8..3,
            count in proptest::option::of(1u32..5),
            cuts in proptest::collection::vec(-2.0f64..20.0, 2..12),
            evs in proptest::collection::vec(0.0f64..1.0, 1..5),
        ) {
            let mode = [LoopMode::Once, LoopMode::Repeat, LoopMode::PingPong][mode as usize];
            let pb = Playback::new(d, 0.0, rate, mode, count).unwrap();
            let events: Vec<(String, f64)> =
                evs.iter().enumerate().map(|(i, &u)| (format!("e{i}"), u * d)).collect();
            let refs: Vec<(&str, f64)> = events.iter().map(|(s, t)| (s.as_str(), *t)).collect();
            let t = track(d, &refs);
            let mut cuts = cuts;
            cuts.sort_by(f64::total_cmp);
            let whole = names(&t, &pb, cuts[0], *cuts.last().unwrap());
            let mut pieces = Vec::new();
            for w in cuts.windows(2) {
                pieces.extend(names(&t, &pb, w[0], w[1]));
            }
            proptest::prop_assert_eq!(&pieces, &whole);
        }

        /// Every occurrence's local time is what the playback shows at its global time.
        #[test]
        fn occurrence_times_match_playback(
            d in 0.1f64..3.0,
            rate in proptest::sample::select(vec![-2.0, -1.0, -0.5, 0.5, 1.0, 1.5]),
            mode in 0u8..3,
            t1 in 0.0f64..20.0,
        ) {
            let mode = [LoopMode::Once, LoopMode::Repeat, LoopMode::PingPong][mode as usize];
            let pb = Playback::new(d, 0.0, rate, mode, None).unwrap();
            let t = track(d, &[("a", 0.3 * d), ("b", 0.8 * d)]);
            let mut out = Vec::new();
            t.crossed_into(&pb, -1.0, t1, &mut out).unwrap();
            let mut prev = f64::NEG_INFINITY;
            for f in &out {
                let g = f.global_secs.unwrap();
                proptest::prop_assert!(g >= prev, "in order");
                prev = g;
                let shown = pb.local_secs(g).unwrap();
                proptest::prop_assert!((shown - f.local_secs).abs() < 1e-9, "{} vs {}", shown, f.local_secs);
            }
        }
    }
}
