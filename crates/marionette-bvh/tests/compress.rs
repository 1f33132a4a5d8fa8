//! Compression of the real BVH takes under ACL's metric (3 cm shell, 0.01 cm threshold).

use marionette_bvh::load_model;
use marionette_core::compress::{
    compress, measure_error, CompressedClip, CompressionSettings, DecompressionJob, ErrorEvaluator,
    UNITS_PER_CM_CENTIMETRES, UNITS_PER_CM_CMU,
};
use marionette_core::{Model, Transform};
use proptest::prelude::*;
use std::path::PathBuf;
use std::sync::OnceLock;

fn model(name: &str) -> Model {
    load_model(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/bvh")
            .join(name),
    )
    .unwrap()
}

fn settings(units_per_cm: f32) -> CompressionSettings {
    CompressionSettings {
        units_per_cm,
        ..CompressionSettings::default()
    }
}

struct Fixture {
    model: Model,
    compressed: CompressedClip,
    settings: CompressionSettings,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let model = model("131_03.bvh");
        let settings = settings(UNITS_PER_CM_CMU);
        let (compressed, report) = compress(&model.clips[0], &model.skeleton, &settings).unwrap();
        eprintln!("131_03: {report:?}");
        Fixture {
            model,
            compressed,
            settings,
        }
    })
}

/// Slack for `f32` rounding: the bound is enforced at the key times, the grid samples and
/// a quarter, half and three quarters of the way between them; at other times the error may
/// exceed it only by evaluation noise (a lossless encoding of 131_03 errs by far less).
const BETWEEN_SAMPLES_SLACK: f32 = 1.01;

#[test]
fn every_take_meets_the_threshold_at_every_sample() {
    for (file, units) in [
        ("131_01.bvh", UNITS_PER_CM_CMU),
        ("pirouette.bvh", UNITS_PER_CM_CENTIMETRES),
    ] {
        let m = model(file);
        let s = settings(units);
        let (compressed, report) = compress(&m.clips[0], &m.skeleton, &s).unwrap();
        eprintln!(
            "{file}: ratio {:.2}, max {:.5} cm, p99 {:.5} cm",
            report.ratio, report.error.max_cm, report.error.p99_cm
        );
        assert!(
            report.error.max_cm <= s.error_threshold_cm,
            "{file}: {report:?}"
        );
        assert_eq!(report.error.share_under_threshold, 1.0);
        assert!(report.ratio > 5.0, "{file}: ratio {}", report.ratio);
        // The report's error is what an independent measurement finds.
        let again = measure_error(&m.clips[0], &m.skeleton, &compressed, &s).unwrap();
        assert_eq!(again, report.error);
    }
}

#[test]
fn buffer_round_trips_and_samples_identically() {
    let f = fixture();
    let bytes = f.compressed.as_bytes().to_vec();
    let back = CompressedClip::from_bytes(bytes.clone()).unwrap();
    assert_eq!(back.as_bytes(), &bytes[..]);
    assert_eq!(back.tracks(), f.compressed.tracks());
    let rest = f.model.rest_local();
    let (mut a, mut b) = (rest.to_vec(), rest.to_vec());
    for t in [0.0, 0.37, 4.2, f.compressed.duration_secs()] {
        for (clip, out) in [(&f.compressed, &mut a), (&back, &mut b)] {
            DecompressionJob {
                clip,
                time: t,
                local: out,
                weights: &mut [],
                weight_offsets: &[],
            }
            .run()
            .unwrap();
        }
        assert_eq!(a, b);
    }
}

#[test]
fn forward_backward_and_random_playback_agree() {
    let f = fixture();
    let c = &f.compressed;
    let n = 200;
    let times: Vec<f32> = (0..n)
        .map(|i| c.duration_secs() * i as f32 / (n - 1) as f32)
        .collect();
    let sample = |t: f32| {
        let mut pose: Vec<Transform> = f.model.rest_local().to_vec();
        DecompressionJob {
            clip: c,
            time: t,
            local: &mut pose,
            weights: &mut [],
            weight_offsets: &[],
        }
        .run()
        .unwrap();
        pose
    };
    let forward: Vec<_> = times.iter().map(|&t| sample(t)).collect();
    let backward: Vec<_> = times.iter().rev().map(|&t| sample(t)).collect();
    for (i, pose) in backward.iter().rev().enumerate() {
        assert_eq!(pose, &forward[i]);
    }
    assert_eq!(sample(times[57]), forward[57]);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// At any time, on or between samples, the compressed clip stays within the stated error
    /// of the raw clip (to `f32` rounding).
    #[test]
    fn compressed_clip_stays_within_the_error_at_random_times(ratio in 0.0f32..=1.0) {
        let f = fixture();
        let clip = &f.model.clips[0];
        let mut eval = ErrorEvaluator::new(clip, &f.model.skeleton, &f.compressed, &f.settings).unwrap();
        let t = ratio * clip.duration;
        let e = eval.max_error_cm_at(t).unwrap();
        prop_assert!(e <= f.settings.error_threshold_cm * BETWEEN_SAMPLES_SLACK, "t = {t}: {e} cm");
    }
}

#[test]
fn measured_excess_between_samples() {
    let f = fixture();
    let clip = &f.model.clips[0];
    let mut eval =
        ErrorEvaluator::new(clip, &f.model.skeleton, &f.compressed, &f.settings).unwrap();
    let mut worst = 0.0f32;
    let mut state = 0x1234_5678u32;
    for _ in 0..4000 {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        let t = (state as f32 / u32::MAX as f32) * clip.duration;
        worst = worst.max(eval.max_error_cm_at(t).unwrap());
    }
    eprintln!("worst error over 4000 random times: {worst} cm");
    assert!(worst <= f.settings.error_threshold_cm * BETWEEN_SAMPLES_SLACK);
}

/// The other CMU takes and the centimetre dance, at random times (a subset in debug builds).
#[test]
fn other_takes_stay_within_the_error_at_random_times() {
    let times = if cfg!(debug_assertions) { 150 } else { 2000 };
    for (file, units) in [
        ("131_01.bvh", UNITS_PER_CM_CMU),
        ("pirouette.bvh", UNITS_PER_CM_CENTIMETRES),
    ] {
        let m = model(file);
        let s = settings(units);
        let (compressed, _) = compress(&m.clips[0], &m.skeleton, &s).unwrap();
        let clip = &m.clips[0];
        let mut eval = ErrorEvaluator::new(clip, &m.skeleton, &compressed, &s).unwrap();
        let mut state = 0x9E37_79B9u32;
        let mut worst = 0.0f32;
        for _ in 0..times {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let t = (state as f32 / u32::MAX as f32) * clip.duration;
            worst = worst.max(eval.max_error_cm_at(t).unwrap());
        }
        eprintln!("{file}: worst error over {times} random times: {worst} cm");
        assert!(
            worst <= s.error_threshold_cm * BETWEEN_SAMPLES_SLACK,
            "{file}: {worst} cm"
        );
    }
}

/// The shipped SoA sampler (`CompressedSampler`) against the scalar reference on a 120 Hz
/// mocap take: forward at 60 Hz, backward at 50 Hz and at random times through one cursor;
/// 2e-6 per quaternion component, 1e-6 relative per vector component.
#[test]
fn soa_sampler_matches_the_reference_on_a_mocap_take() {
    use marionette_core::compress::CompressedSampler;
    use marionette_core::soa::{from_soa, SoaTransform};
    let f = fixture();
    let c = &f.compressed;
    let rest = f.model.rest_local();
    let sampler = CompressedSampler::new(c, rest).unwrap();
    let mut cursor = sampler.cursor();
    let mut soa = vec![SoaTransform::IDENTITY; sampler.group_count()];
    let mut got = rest.to_vec();
    let d = c.duration_secs();
    let mut seed = 5u32;
    let times = (0..(d * 60.0) as usize)
        .map(|i| i as f32 / 60.0)
        .chain((0..(d * 50.0) as usize).map(|i| d - i as f32 / 50.0))
        .chain((0..500).map(|_| {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 * d
        }));
    for t in times {
        sampler.sample(&mut cursor, t, &mut soa);
        from_soa(&soa, &mut got);
        let mut want = rest.to_vec();
        DecompressionJob {
            clip: c,
            time: t,
            local: &mut want,
            weights: &mut [],
            weight_offsets: &[],
        }
        .run()
        .unwrap();
        for (j, (g, w)) in got.iter().zip(&want).enumerate() {
            let q = (glam::Vec4::from(g.rotation) - glam::Vec4::from(w.rotation))
                .abs()
                .max_element();
            let scale = w.translation.abs().max_element().max(1.0);
            let v = (g.translation - w.translation).abs().max_element() / scale;
            assert!(q <= 2e-6 && v <= 1e-6, "t = {t}, joint {j}: {g:?} vs {w:?}");
        }
    }
}
