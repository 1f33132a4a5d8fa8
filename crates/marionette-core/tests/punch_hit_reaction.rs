//! The seed's punch / hit-reaction game loop (see `examples/punch_hit_reaction.rs`).

#[path = "../examples/punch_hit_reaction.rs"]
mod example;

use example::{lag_frames, simulate, Clocks, CONTACT_SECS, DT_SECS, PUNCH_FRAME};

#[test]
fn local_clocks_start_the_reaction_one_frame_late() {
    let frames = simulate(Clocks::PerClipLocal, 20);
    let lag = lag_frames(&frames);
    assert!(lag.len() > 5, "{frames:?}");
    for l in &lag {
        assert!((l - 1.0).abs() < 1e-6, "lag {l} frames: {lag:?}");
    }
}

#[test]
fn a_shared_global_clock_keeps_them_frame_exact() {
    let frames = simulate(Clocks::SharedGlobal, 20);
    let lag = lag_frames(&frames);
    assert!(lag.len() > 5, "{frames:?}");
    for l in &lag {
        assert!(l.abs() * DT_SECS < 1e-9, "lag {l} frames: {lag:?}");
    }
    // The reaction is first seen on the frame after the contact (the AI runs first), already
    // advanced to where it would be had it started at the contact.
    let first = frames.iter().find(|f| f.reaction_secs.is_some()).unwrap();
    let contact_frame = PUNCH_FRAME + (CONTACT_SECS / DT_SECS).ceil() as u64;
    assert_eq!(first.frame, contact_frame + 1);
    assert!(first.reaction_secs.unwrap() > 0.0);
}

#[test]
fn the_contact_event_fires_exactly_once() {
    for clocks in [Clocks::PerClipLocal, Clocks::SharedGlobal] {
        let frames = simulate(clocks, 60);
        let started = frames
            .windows(2)
            .filter(|w| w[0].reaction_secs.is_none() && w[1].reaction_secs.is_some())
            .count();
        assert_eq!(started, 1, "{clocks:?}");
        // Never restarted: the reaction time only grows (until it holds at its end).
        let times: Vec<f64> = frames.iter().filter_map(|f| f.reaction_secs).collect();
        assert!(
            times.windows(2).all(|w| w[1] >= w[0]),
            "{clocks:?}: {times:?}"
        );
    }
}
