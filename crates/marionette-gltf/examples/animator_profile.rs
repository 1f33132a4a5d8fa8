//! Runs one animator of ozz's arnaud (two layers, a synced fade in flight, a masked
//! additive layer) for N updates: a target for `perf` / cachegrind.
//!
//! `cargo run --release -p marionette-gltf --example animator_profile -- 100000`

use std::sync::Arc;

use marionette_core::animator::{Animator, LayerSpec, MotionId, Play, Rig, SyncMode, Transition};
use marionette_core::JointMask;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100_000);
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let model = Arc::new(
        marionette_gltf::load(dir.join("peer/arnaud.glb"))
            .unwrap()
            .model,
    );
    let spine = model
        .skeleton
        .names()
        .iter()
        .position(|n| n.contains("pine"))
        .unwrap_or(1);
    let mask = JointMask::subtree(&model.skeleton, spine as u32, 1.0, 0.0).unwrap();
    let rig = Arc::new(Rig::new(model.clone()).unwrap());
    let mut a = Animator::new(
        rig,
        &[
            LayerSpec::base("base"),
            LayerSpec::additive("upper", 0.5, Some(mask)),
        ],
    )
    .unwrap();
    let clip_b = if model.clips.len() > 1 { 1 } else { 0 };
    a.play(0, MotionId(0), &Play::repeat(1.0)).unwrap();
    a.play(1, MotionId(0), &Play::repeat(1.0)).unwrap();
    let fade = Transition::cross_fade(1e6).synced(SyncMode::Phase);
    a.transition(0, MotionId(clip_b as u32), &Play::repeat(1.0), &fade)
        .unwrap();
    a.update(5e5);
    let start = std::time::Instant::now();
    for _ in 0..n {
        a.update(1.0 / 60.0);
    }
    let ns = start.elapsed().as_nanos() as f64 / n as f64;
    println!(
        "{ns:.0} ns per update; palette[0] = {:?}",
        a.palette(0)[0].w_axis
    );
}
