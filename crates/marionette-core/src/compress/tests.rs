//! Compression on a synthetic clip: buffer round trip, corrupted buffers, weights, error bound.

use super::*;
use crate::clip::{Clip, Interpolation, MorphWeightsTrack, RotationTrack, Vec3Track};
use crate::skeleton::{JointDef, Skeleton};
use glam::Vec3;
use proptest::prelude::*;

/// A 4-joint chain (metres), 2 s at 30 Hz: a swinging chain, a moving root, one static joint,
/// and a morph-weight track.
fn chain() -> (Skeleton, Clip) {
    let defs: Vec<JointDef> = (0..4usize)
        .map(|i| JointDef {
            name: format!("j{i}"),
            parent: i.checked_sub(1),
            rest: Transform {
                translation: Vec3::new(0.0, if i == 0 { 0.0 } else { 0.3 }, 0.0),
                ..Transform::IDENTITY
            },
        })
        .collect();
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let times: Vec<f32> = (0..=60).map(|i| i as f32 / 30.0).collect();
    let rot = |j: u32, speed: f32| {
        let values = times
            .iter()
            .map(|&t| {
                Quat::from_rotation_z((t * speed).sin() * 0.8) * Quat::from_rotation_x(t * 0.3)
            })
            .collect();
        RotationTrack::new_rotation("r", j, Interpolation::Linear, times.clone(), values).unwrap()
    };
    let root_t = Vec3Track::new(
        "t",
        0,
        Interpolation::Linear,
        times.clone(),
        times
            .iter()
            .map(|&t| Vec3::new(t * 1.5, (t * 4.0).sin() * 0.05, 0.0))
            .collect(),
        1,
    )
    .unwrap();
    // Joint 3's rotation track is the rest pose throughout: a default track.
    let still = RotationTrack::new_rotation(
        "still",
        3,
        Interpolation::Linear,
        vec![0.0, 2.0],
        vec![Quat::IDENTITY; 2],
    )
    .unwrap();
    let weights = MorphWeightsTrack::new(
        "w",
        0,
        Interpolation::Linear,
        times.clone(),
        times
            .iter()
            .flat_map(|&t| [t / 2.0, 1.0 - t / 2.0])
            .collect(),
        2,
    )
    .unwrap();
    let clip = Clip::new(
        "swing",
        vec![root_t],
        vec![rot(1, 3.0), rot(2, 5.0), still],
        vec![],
        vec![weights],
    );
    (skeleton, clip)
}

fn compressed() -> (Skeleton, Clip, CompressedClip, CompressionReport) {
    let (skeleton, clip) = chain();
    let (c, report) = compress(&clip, &skeleton, &CompressionSettings::default()).unwrap();
    (skeleton, clip, c, report)
}

#[test]
fn meets_the_threshold_and_strips_the_default_track() {
    let (_, _, c, report) = compressed();
    assert!(report.error.max_cm <= 0.01, "{report:?}");
    assert_eq!(report.default_tracks, 1, "{report:?}");
    assert_eq!(c.tracks().len(), 3);
    assert_eq!(c.sample_count(), 61);
    assert!(report.compressed_bytes < report.raw_bytes);
}

#[test]
fn samples_weights_linearly() {
    let (_, _, c, _) = compressed();
    let mut pose = vec![Transform::IDENTITY; 4];
    let mut weights = [0.0f32; 2];
    DecompressionJob {
        clip: &c,
        time: 1.0,
        local: &mut pose,
        weights: &mut weights,
        weight_offsets: &[0],
    }
    .run()
    .unwrap();
    assert!(
        (weights[0] - 0.5).abs() < 1e-6 && (weights[1] - 0.5).abs() < 1e-6,
        "{weights:?}"
    );
    let err = DecompressionJob {
        clip: &c,
        time: 1.0,
        local: &mut pose,
        weights: &mut [],
        weight_offsets: &[0],
    }
    .run()
    .unwrap_err();
    assert!(matches!(err, JobError::BufferTooSmall { .. }), "{err}");
    let err = DecompressionJob {
        clip: &c,
        time: f32::NAN,
        local: &mut pose,
        weights: &mut weights,
        weight_offsets: &[0],
    }
    .run()
    .unwrap_err();
    assert!(matches!(err, JobError::Invalid { .. }));
}

#[test]
fn round_trips_through_bytes() {
    let (_, _, c, _) = compressed();
    let back = CompressedClip::from_bytes(c.as_bytes().to_vec()).unwrap();
    assert_eq!(back.as_bytes(), c.as_bytes());
    assert_eq!(back.tracks(), c.tracks());
    assert_eq!(back.weight_tracks(), c.weight_tracks());
    assert_eq!(back.name(), "swing");
}

#[test]
fn header_errors_are_specific() {
    let (_, _, c, _) = compressed();
    let good = c.as_bytes().to_vec();
    let mut bad = good.clone();
    bad[0] = b'X';
    assert!(matches!(
        CompressedClip::from_bytes(bad),
        Err(FormatError::BadMagic { .. })
    ));
    let mut bad = good.clone();
    bad[4] = 9;
    assert!(matches!(
        CompressedClip::from_bytes(bad),
        Err(FormatError::Version { found: 9, .. })
    ));
    let bad = good[..good.len() - 1].to_vec();
    assert!(matches!(
        CompressedClip::from_bytes(bad),
        Err(FormatError::Length { .. })
    ));
    let mut bad = good.clone();
    let last = bad.len() - 5;
    bad[last] ^= 1;
    assert!(matches!(
        CompressedClip::from_bytes(bad),
        Err(FormatError::Checksum { .. })
    ));
    assert!(matches!(
        CompressedClip::from_bytes(vec![]),
        Err(FormatError::Truncated { .. })
    ));
}

/// Rewrites the checksum so that corruption reaches the structural checks.
fn reseal(bytes: &mut [u8]) {
    if bytes.len() >= 16 {
        let sum = buffer::checksum(&bytes[16..]);
        bytes[12..16].copy_from_slice(&sum.to_le_bytes());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    /// Corrupted (checksum re-sealed) and truncated buffers: an error or a clip that samples
    /// without panicking, never a panic.
    #[test]
    fn corrupted_buffers_never_panic(
        edits in proptest::collection::vec((0usize..4096, any::<u8>()), 1..6),
        cut in proptest::option::of(0usize..4096),
        seal in any::<bool>(),
    ) {
        let (_, _, c, _) = compressed();
        let mut bytes = c.as_bytes().to_vec();
        for (at, v) in edits {
            let at = at % bytes.len();
            bytes[at] = v;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut % (bytes.len() + 1));
            if bytes.len() >= 12 {
                let len = bytes.len() as u32;
                bytes[8..12].copy_from_slice(&len.to_le_bytes());
            }
        }
        if seal {
            reseal(&mut bytes);
        }
        if let Ok(clip) = CompressedClip::from_bytes(bytes) {
            let mut pose = vec![Transform::IDENTITY; clip.joint_count() as usize];
            let mut weights = vec![0.0f32; 64];
            let offsets = vec![0u32; 64];
            for t in [-1.0, 0.0, 0.5, 1.7, 99.0] {
                let _ = DecompressionJob { clip: &clip, time: t, local: &mut pose, weights: &mut weights, weight_offsets: &offsets }.run();
            }
            // The SoA sampler too, through one cursor, forward, back and across segments.
            let rest = vec![Transform::IDENTITY; clip.joint_count() as usize];
            let sampler = super::CompressedSampler::new(&clip, &rest).unwrap();
            let mut cursor = sampler.cursor();
            let mut soa = vec![crate::soa::SoaTransform::IDENTITY; sampler.group_count()];
            for t in [-1.0, 0.0, 0.01, 0.5, 0.49, 1.7, 0.2, 99.0, 1e9, f32::NAN, f32::INFINITY, 0.3, f32::NEG_INFINITY] {
                sampler.sample(&mut cursor, t, &mut soa);
            }
        }
    }

    /// At random times the compressed chain stays within the threshold (to f32 rounding).
    #[test]
    fn stays_within_the_error_at_random_times(ratio in 0.0f32..=1.0) {
        let (skeleton, clip, c, _) = compressed();
        let settings = CompressionSettings::default();
        let mut eval = ErrorEvaluator::new(&clip, &skeleton, &c, &settings).unwrap();
        let e = eval.max_error_cm_at(ratio * clip.duration).unwrap();
        prop_assert!(e <= settings.error_threshold_cm * 1.001, "{e} cm");
    }
}

/// A 2-joint clip with irregular key times (no frame rate; on a 40 Hz lattice): a STEP root
/// translation and a CUBICSPLINE rotation.
fn step_and_cubic() -> (Skeleton, Clip) {
    let defs: Vec<JointDef> = (0..2usize)
        .map(|i| JointDef {
            name: format!("j{i}"),
            parent: i.checked_sub(1),
            rest: Transform {
                translation: Vec3::new(0.0, 0.3 * i as f32, 0.0),
                ..Transform::IDENTITY
            },
        })
        .collect();
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let times = vec![0.0, 0.375, 0.45, 1.025, 1.5];
    let step = Vec3Track::new(
        "t",
        0,
        Interpolation::Step,
        times.clone(),
        vec![
            Vec3::ZERO,
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::new(0.5, 0.2, 0.0),
            Vec3::new(-0.3, 0.2, 0.1),
            Vec3::new(0.0, 0.0, 0.4),
        ],
        1,
    )
    .unwrap();
    let mut values = Vec::new();
    for (k, _) in times.iter().enumerate() {
        let q = Quat::from_rotation_z(0.6 * k as f32) * Quat::from_rotation_x(0.2 * k as f32);
        let tangent = Quat::from_xyzw(0.3, -0.2, 0.4, 0.0);
        values.extend([tangent, q, tangent]);
    }
    let cubic =
        RotationTrack::new_rotation("r", 1, Interpolation::CubicSpline, times, values).unwrap();
    let clip = Clip::new("steps", vec![step], vec![cubic], vec![], vec![]);
    (skeleton, clip)
}

#[test]
fn step_and_cubic_tracks_stay_within_the_error_between_samples() {
    let (skeleton, clip) = step_and_cubic();
    assert_eq!(clip.frame_rate_hz, None);
    let settings = CompressionSettings::default();
    let (c, report) = compress(&clip, &skeleton, &settings).unwrap();
    assert!(report.error.max_cm <= 0.01, "{report:?}");
    // The grid holds every key (40 Hz lattice), raised for the cubic: a multiple of 40 Hz.
    let rate = c.sample_rate_hz();
    assert!(
        (rate / 40.0 - (rate / 40.0).round()).abs() < 1e-3,
        "{rate} Hz"
    );
    assert!(rate > 40.0, "{rate} Hz: the cubic needs a finer grid");
    assert!(
        c.tracks().iter().any(|t| t.step),
        "the STEP track is stored as STEP"
    );
    let back = CompressedClip::from_bytes(c.as_bytes().to_vec()).unwrap();
    assert_eq!(back.tracks(), c.tracks());
    let mut eval = ErrorEvaluator::new(&clip, &skeleton, &c, &settings).unwrap();
    // Dense times, and just after each STEP key.
    let mut worst = 0.0f32;
    for i in 0..=3000 {
        worst = worst.max(eval.max_error_cm_at(1.5 * i as f32 / 3000.0).unwrap());
    }
    for t in [0.375f32, 0.45, 1.025, 1.5] {
        worst = worst.max(eval.max_error_cm_at(t).unwrap());
        worst = worst.max(eval.max_error_cm_at(t + 1e-3).unwrap());
    }
    assert!(worst <= 0.01 * 1.001, "{worst} cm");
    // The error report covers key times and times between samples: measuring again agrees.
    assert_eq!(
        measure_error(&clip, &skeleton, &c, &settings).unwrap(),
        report.error
    );
}

/// Every pass is linear in joints: a 20,000-joint chain (depth 20,000) compresses, within the
/// bound. With per-joint ancestor walks this was 2 × 10⁸ distance evaluations per sample, and
/// a search step per track (each measuring every joint) 4 × 10⁸ more.
#[test]
fn deep_chains_compress_in_linear_work() {
    const JOINTS: usize = 20_000;
    let defs: Vec<JointDef> = (0..JOINTS)
        .map(|i| JointDef {
            name: format!("j{i}"),
            parent: i.checked_sub(1),
            rest: Transform {
                translation: Vec3::new(0.0, if i == 0 { 0.0 } else { 0.001 }, 0.0),
                ..Transform::IDENTITY
            },
        })
        .collect();
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let times: Vec<f32> = (0..4).map(|i| i as f32 / 30.0).collect();
    // Every joint animated: far more tracks than the search can revisit one by one.
    let rotations = (0..JOINTS as u32)
        .map(|j| {
            let values = times
                .iter()
                .map(|&t| Quat::from_rotation_z(t * 0.01 * (j % 7) as f32))
                .collect();
            RotationTrack::new_rotation("r", j, Interpolation::Linear, times.clone(), values)
                .unwrap()
        })
        .collect();
    let clip = Clip::new("deep", vec![], rotations, vec![], vec![]);
    let settings = CompressionSettings::default();
    let (_, report) = compress(&clip, &skeleton, &settings).unwrap();
    assert!(
        report.error.max_cm <= settings.error_threshold_cm,
        "{:?}",
        report.error
    );
}

/// Per-joint errors: their largest is the evaluator's maximum at every time, each is within
/// the threshold, and a short output buffer is an error.
#[test]
fn joint_errors_peak_at_the_maximum_error() {
    let (skeleton, clip, c, _) = compressed();
    let settings = CompressionSettings::default();
    let mut eval = ErrorEvaluator::new(&clip, &skeleton, &c, &settings).unwrap();
    let mut errors = vec![f32::NAN; skeleton.joint_count()];
    let mut any_nonzero = false;
    for i in 0..=40 {
        let t = clip.duration * i as f32 / 40.0;
        eval.joint_errors_cm_at(t, &mut errors).unwrap();
        let max = errors.iter().copied().fold(0.0f32, f32::max);
        assert_eq!(max, eval.max_error_cm_at(t).unwrap(), "at {t} s");
        assert!(errors
            .iter()
            .all(|e| (0.0..=settings.error_threshold_cm * 1.001).contains(e)));
        any_nonzero |= max > 0.0;
    }
    assert!(any_nonzero, "lossy keys give some error");
    let mut short = vec![0.0; skeleton.joint_count() - 1];
    assert!(eval.joint_errors_cm_at(0.0, &mut short).is_err());
}
