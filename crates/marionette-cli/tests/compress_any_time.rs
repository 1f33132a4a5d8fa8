//! glTF clips with key times off any detected frame rate (Fox Run) and on one (CesiumMan,
//! RobotExpressive): the compressed clip sampled at random times stays within the stated
//! error of the raw clip, to the `f32` noise of the evaluation itself.

use marionette_core::compress::{compress, CompressionSettings, ErrorEvaluator};
use std::path::PathBuf;

fn asset(name: &str) -> marionette_gltf::GltfAsset {
    marionette_gltf::load(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/gltf")
            .join(name),
    )
    .unwrap()
}

/// Worst error (cm) over `count` random times and the duration's ends: `(lossy, lossless)`,
/// where "lossless" is the same clip compressed at a 1e-6 cm threshold (raw `f32` keys on the
/// same grid), i.e. the evaluation's own `f32` rounding at those times.
fn worst_at_random_times(file: &str, clip_name: &str, count: usize) -> (f32, f32, f32) {
    let a = asset(file);
    let m = &a.model;
    let clip = &m.clips[m.find_clip(clip_name).unwrap()];
    let settings = CompressionSettings::default();
    let (lossy, report) = compress(clip, &m.skeleton, &settings).unwrap();
    assert!(
        report.error.max_cm <= settings.error_threshold_cm,
        "{report:?}"
    );
    let tight = CompressionSettings {
        error_threshold_cm: 1e-6,
        ..settings
    };
    let (lossless, _) = compress(clip, &m.skeleton, &tight).unwrap();
    let mut a = ErrorEvaluator::new(clip, &m.skeleton, &lossy, &settings).unwrap();
    let mut b = ErrorEvaluator::new(clip, &m.skeleton, &lossless, &settings).unwrap();
    let mut state = 0x2545_F491u32;
    let (mut worst, mut noise) = (0.0f32, 0.0f32);
    for k in 0..count + 2 {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        let t = match k {
            0 => 0.0,
            1 => clip.duration,
            _ => (state as f32 / u32::MAX as f32) * clip.duration,
        };
        worst = worst.max(a.max_error_cm_at(t).unwrap());
        noise = noise.max(b.max_error_cm_at(t).unwrap());
    }
    eprintln!(
        "{file} {clip_name}: {} Hz grid, worst {worst:.5} cm, lossless {noise:.5} cm over {count} random times",
        lossy.sample_rate_hz()
    );
    (worst, noise, settings.error_threshold_cm)
}

const TIMES: usize = if cfg!(debug_assertions) { 400 } else { 4000 };

#[test]
fn fox_run_stays_within_the_error_between_its_irregular_keys() {
    // Run's keys are 24 Hz with one 0.2 s gap: the grid is the 120 Hz lattice holding them.
    let (worst, noise, bound) = worst_at_random_times("Fox.glb", "Run", TIMES);
    assert!(worst <= bound + noise, "{worst} cm (noise {noise} cm)");
    // Before the grid held the keys, this was ~200 cm.
    assert!(worst < 2.0 * bound, "{worst} cm");
}

#[test]
fn keyed_at_24_hz_clips_stay_within_the_error_at_random_times() {
    for (file, clip) in [
        ("Fox.glb", "Walk"),
        ("CesiumMan.glb", "0"),
        ("RobotExpressive.glb", "Wave"),
        ("RobotExpressive.glb", "Running"),
    ] {
        let (worst, noise, bound) = worst_at_random_times(file, clip, TIMES / 2);
        assert!(
            worst <= bound + noise,
            "{file} {clip}: {worst} cm (noise {noise} cm)"
        );
    }
}
