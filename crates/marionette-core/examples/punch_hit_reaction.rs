//! The seed's game loop: a player punches an NPC, and the NPC's AI starts a hit reaction
//! when the punch's `contact` event fires. The NPC is updated *before* the player.
//!
//! - With **per-clip local clocks** each clip's counter starts at 0 when its subsystem
//!   starts it. The AI only learns of the contact on the next frame's NPC update, so the
//!   reaction starts one frame late, and stays late.
//! - With a **shared global clock** the event carries the global time of the contact, and
//!   the AI starts the reaction *at that global time*: its local time is a function of the
//!   shared clock, so on the very next sample it is exactly in step with the punch.
//!
//! Run with `cargo run -p marionette-core --example punch_hit_reaction`.

use marionette_core::{ClipEvent, EventTrack, LocalClock, LoopMode, MasterClock, Playback};

/// Frame step, seconds (32 Hz: exact in binary, so the contact lands exactly on frame 8 of
/// the punch and the lag is a whole number of frames).
pub const DT_SECS: f64 = 1.0 / 32.0;
/// Punch clip length and contact time, seconds.
pub const PUNCH_SECS: f64 = 0.6;
pub const CONTACT_SECS: f64 = 0.25;
/// Hit-reaction clip length, seconds.
pub const REACTION_SECS: f64 = 0.8;
/// Frame on which the player presses punch.
pub const PUNCH_FRAME: u64 = 3;

/// Which clocks drive the clips.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clocks {
    PerClipLocal,
    SharedGlobal,
}

/// What was on screen at the end of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub frame: u64,
    /// Punch clip-local time, seconds (`None` before the punch).
    pub punch_secs: Option<f64>,
    /// Reaction clip-local time, seconds (`None` before the reaction).
    pub reaction_secs: Option<f64>,
}

/// A message from the player subsystem to the AI subsystem, read on the AI's next update.
struct HitMessage {
    /// Global time of the contact (global-clock mode only).
    contact_global_secs: Option<f64>,
}

/// Runs `frames` frames of the game loop.
pub fn simulate(clocks: Clocks, frames: u64) -> Vec<Frame> {
    let punch_events = EventTrack::new(
        PUNCH_SECS,
        vec![ClipEvent {
            name: "contact".into(),
            time_secs: CONTACT_SECS,
        }],
    )
    .expect("valid events");
    let mut master = MasterClock::new();
    let mut inbox: Vec<HitMessage> = Vec::new();
    // Global-clock state: playbacks placed on the master timeline.
    let mut punch: Option<Playback> = None;
    let mut reaction: Option<Playback> = None;
    // Local-clock state.
    let mut punch_clock: Option<LocalClock> = None;
    let mut reaction_clock: Option<LocalClock> = None;
    let mut out = Vec::new();
    for frame in 0..frames {
        let before = master.now_secs();
        let now = master.advance(DT_SECS).expect("finite step");

        // 1. NPC / AI subsystem (runs first).
        if let Some(c) = reaction_clock.as_mut() {
            c.advance(DT_SECS).expect("finite step");
        }
        for msg in inbox.drain(..) {
            match clocks {
                Clocks::PerClipLocal => reaction_clock = Some(LocalClock::new()),
                Clocks::SharedGlobal => {
                    let start = msg.contact_global_secs.expect("global mode");
                    reaction = Some(
                        Playback::new(REACTION_SECS, start, 1.0, LoopMode::Once, None)
                            .expect("valid playback"),
                    );
                }
            }
        }

        // 2. Player subsystem.
        match clocks {
            Clocks::PerClipLocal => {
                let prev = punch_clock.map(|c| c.elapsed_secs());
                if let Some(c) = punch_clock.as_mut() {
                    c.advance(DT_SECS).expect("finite step");
                }
                if frame == PUNCH_FRAME {
                    punch_clock = Some(LocalClock::new());
                }
                if let Some(c) = punch_clock {
                    // The punch's local step, as a playback starting at local time 0.
                    let pb = Playback::once(PUNCH_SECS).expect("valid playback");
                    let from = prev.unwrap_or(-DT_SECS);
                    punch_events
                        .crossed(&pb, from, c.elapsed_secs(), |_| {
                            inbox.push(HitMessage {
                                contact_global_secs: None,
                            })
                        })
                        .expect("finite times");
                }
            }
            Clocks::SharedGlobal => {
                if frame == PUNCH_FRAME {
                    punch = Some(
                        Playback::new(PUNCH_SECS, now, 1.0, LoopMode::Once, None)
                            .expect("valid playback"),
                    );
                }
                if let Some(pb) = &punch {
                    punch_events
                        .crossed(pb, before, now, |e| {
                            inbox.push(HitMessage {
                                contact_global_secs: e.global_secs,
                            })
                        })
                        .expect("finite times");
                }
            }
        }

        // 3. Render: sample both clips at this frame.
        let (punch_secs, reaction_secs) = match clocks {
            Clocks::PerClipLocal => (
                punch_clock.map(|c| c.elapsed_secs().min(PUNCH_SECS)),
                reaction_clock.map(|c| c.elapsed_secs().min(REACTION_SECS)),
            ),
            Clocks::SharedGlobal => (
                punch.map(|p| p.local_secs(now).expect("finite time")),
                reaction.map(|p| p.local_secs(now).expect("finite time")),
            ),
        };
        out.push(Frame {
            frame,
            punch_secs,
            reaction_secs,
        });
    }
    out
}

/// Frames by which the reaction lags the contact: `(punch − contact − reaction) / dt`,
/// for frames where both play and neither has ended.
pub fn lag_frames(frames: &[Frame]) -> Vec<f64> {
    frames
        .iter()
        .filter_map(|f| match (f.punch_secs, f.reaction_secs) {
            (Some(p), Some(r)) if p < PUNCH_SECS && r < REACTION_SECS => {
                Some((p - CONTACT_SECS - r) / DT_SECS)
            }
            _ => None,
        })
        .collect()
}

#[allow(dead_code)]
fn main() {
    for clocks in [Clocks::PerClipLocal, Clocks::SharedGlobal] {
        println!("{clocks:?}:");
        let frames = simulate(clocks, 16);
        for f in &frames {
            let fmt = |t: Option<f64>| t.map_or("   -  ".to_string(), |t| format!("{t:.4}"));
            println!(
                "  frame {:>2}: punch {}  reaction {}",
                f.frame,
                fmt(f.punch_secs),
                fmt(f.reaction_secs)
            );
        }
        let lag = lag_frames(&frames);
        println!(
            "  reaction lag behind the contact: {:?} frames",
            lag.first()
        );
    }
}
