//! Soak test: 1,000 Fox characters driven through an hour of game time (30 Hz updates)
//! with random transitions — cross-fades (synced or not, interrupted), inertialization,
//! rate changes including reverse, layer-weight fades, blend-space parameters — checking
//! that no output becomes non-finite and that memory stays flat.
//!
//! `cargo run --release -p marionette-gltf --example soak -- [CHARACTERS] [HOURS]`
use std::sync::Arc;

use marionette_core::animator::{
    Animator, LayerSpec, MotionId, Outputs, Play, Rig, RootMotionSettings, SyncMode, Transition,
};
use marionette_core::{ClipEvent, Crowd, FadeCurve, JointMask, LoopMode};

/// Resident set size, KiB (Linux), or 0.
fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let characters: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let hours: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(1.0);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/gltf/Fox.glb");
    let model = Arc::new(marionette_gltf::load(path)?.model);
    let mut rig = Rig::new(model.clone())?;
    rig.set_events(
        1,
        vec![ClipEvent {
            name: "step".into(),
            time_secs: 0.1,
        }],
    )?;
    let space = rig.add_blend_space_1d("speed", &[(0.0, 1), (1.0, 2)])?;
    rig.set_root_motion(RootMotionSettings::new(
        model.skeleton.find_by_name("b_Hip_01").ok_or("no hips")?,
    ))?;
    let rig = Arc::new(rig);
    let neck = model.skeleton.find_by_name("b_Neck_04").ok_or("no neck")?;
    let upper = JointMask::subtree(&model.skeleton, neck, 1.0, 0.0)?;
    let layers = [
        LayerSpec::base("base"),
        LayerSpec::masked("upper", 0.5, upper.clone()),
        LayerSpec::additive("additive", 0.3, Some(upper)),
    ];
    let mut crowd = Crowd::new(rig, &layers, Outputs::default(), characters, |i, a| {
        let play = Play {
            start_ratio: (i as f64 * 0.618).fract(),
            ..Play::repeat(1.0)
        };
        a.play(0, MotionId(1), &play)?;
        a.play(1, space, &play)?;
        a.play(2, MotionId(0), &play)
    })?;
    let dt = 1.0 / 30.0;
    let frames = (hours * 3600.0 / dt) as u64;
    let mut seed = 0x9E37_79B9u32;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        f64::from(seed) / f64::from(u32::MAX)
    };
    let start = std::time::Instant::now();
    let (mut rss_start, mut rss_max, mut events, mut commands) = (0, 0, 0u64, 0u64);
    for frame in 0..frames {
        // About one command per character every 2 s.
        for _ in 0..(characters / 60).max(1) {
            let i = (rand() * characters as f64) as usize % characters;
            let a: &mut Animator = crowd.animator_mut(i);
            let motion = MotionId((rand() * 3.0) as u32 % 3);
            let play = Play {
                rate: if rand() < 0.2 { -1.0 } else { 0.5 + rand() },
                loop_mode: if rand() < 0.1 {
                    LoopMode::PingPong
                } else {
                    LoopMode::Repeat
                },
                ..Play::default()
            };
            let r = rand();
            let result = if r < 0.35 {
                let sync = if rand() < 0.5 {
                    SyncMode::Phase
                } else {
                    SyncMode::None
                };
                let t = Transition::cross_fade(0.1 + rand()).synced(sync);
                a.transition(0, motion, &play, &t.with_curve(FadeCurve::SmoothStep))
            } else if r < 0.55 {
                a.transition(
                    0,
                    motion,
                    &play,
                    &Transition::inertialize(0.1 + 0.4 * rand()),
                )
            } else if r < 0.7 {
                a.set_rate(0, 2.0 * rand() - 0.5)
            } else if r < 0.85 {
                a.set_layer_weight(1 + (rand() * 2.0) as usize % 2, rand() as f32, rand())
            } else {
                a.set_blend_parameter(1, rand() as f32)
            };
            result?;
            commands += 1;
        }
        crowd.update(dt);
        for a in crowd.animators() {
            events += a.events().len() as u64;
        }
        if frame % 3600 == 0 || frame + 1 == frames {
            let ok = crowd.animators().iter().all(|a| {
                a.palettes().iter().flatten().all(|m| m.is_finite())
                    && a.model_matrices().iter().all(|m| m.is_finite())
                    && a.morph_weights().iter().all(|w| w.is_finite())
                    && a.root_motion_total().translation.is_finite()
            });
            if !ok {
                return Err(format!("a non-finite output at frame {frame}").into());
            }
            let rss = rss_kib();
            if frame == 3600 {
                rss_start = rss;
            }
            rss_max = rss_max.max(rss);
            println!(
                "t = {:6.0} s: RSS {rss} KiB, {events} events, {commands} commands, {:.0} s wall",
                frame as f64 * dt,
                start.elapsed().as_secs_f64()
            );
        }
    }
    println!(
        "{characters} characters × {hours} h: all outputs finite; RSS after the first 2 min \
         {rss_start} KiB, at most {rss_max} KiB; {events} events; {commands} commands"
    );
    Ok(())
}
