//! Events an update crossed, with the layer and clip that fired them.

use crate::events::EventTrack;
use crate::playback::Playback;

/// Most events one update keeps; more are counted in [`super::Animator::events_dropped`].
pub const MAX_EVENTS_PER_UPDATE: usize = 64;

/// An event crossed by the last update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnimatorEvent {
    /// The layer (index in the animator's layer list).
    pub layer: u16,
    /// The clip; `event` indexes [`super::Rig::events`] of that clip.
    pub clip: u32,
    /// Index into [`super::Rig::events`] of `clip`.
    pub event: u32,
    /// Clip-local time of the event, seconds.
    pub local_secs: f64,
    /// The clip's pass it fired on.
    pub pass: u64,
    /// Character time at which it was crossed (interpolated within the update), seconds.
    pub time_secs: f64,
    /// Effective weight of the clip when it fired (layer × transition × blend weight), so a
    /// game can ignore the events of a clip fading out.
    pub weight: f32,
}

/// The per-update event list: capacity reserved once, never grown.
#[derive(Clone, Debug)]
pub(crate) struct EventSink {
    pub events: Vec<AnimatorEvent>,
    pub dropped: usize,
}

impl EventSink {
    pub(crate) fn new() -> Self {
        EventSink {
            events: Vec::with_capacity(MAX_EVENTS_PER_UPDATE),
            dropped: 0,
        }
    }

    pub(crate) fn clear(&mut self) {
        self.events.clear();
        self.dropped = 0;
    }

    /// Collects the events of `track` crossed between member progresses `p0 → p1`
    /// (character times `t0 → t1`).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn collect(
        &mut self,
        track: &EventTrack,
        playback: &Playback,
        p0: f64,
        p1: f64,
        t0: f64,
        t1: f64,
        layer: usize,
        clip: u32,
        weight: f32,
    ) {
        if p0 == p1 {
            return;
        }
        let events = &mut self.events;
        let dropped = &mut self.dropped;
        // The playback runs at rate ±1 from 0, so its "global" time is the progress.
        let result = track.crossed(playback, p0, p1, |fired| {
            if events.len() == events.capacity() {
                *dropped += 1;
                return;
            }
            let at = fired.global_secs.unwrap_or(p1);
            let time_secs = t0 + (t1 - t0) * ((at - p0) / (p1 - p0)).clamp(0.0, 1.0);
            events.push(AnimatorEvent {
                layer: layer as u16,
                clip,
                event: fired.event as u32,
                local_secs: fired.local_secs,
                pass: fired.pass,
                time_secs,
                weight,
            });
        });
        if result.is_err() {
            // A step over more passes than the events module scans: counted, not reported.
            *dropped += 1;
        }
    }
}
