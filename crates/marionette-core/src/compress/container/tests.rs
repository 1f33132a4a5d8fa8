//! Container round trips, errors and hostile bytes.

use super::*;
use crate::clip::{Clip, Interpolation, MorphWeightsTrack, RotationTrack, Vec3Track};
use crate::compress::CompressionSettings;
use crate::compress::DecompressionJob;
use crate::skeleton::JointDef;
use crate::transform::Transform;
use glam::{Quat, Vec3};
use proptest::prelude::*;

/// A 3-joint chain with a morph slot on the tip, a clip driving all of it.
fn sample_asset() -> CompressedAsset {
    let joint = |name: &str, parent, y| JointDef {
        name: name.into(),
        parent,
        rest: Transform {
            translation: Vec3::new(0.0, y, 0.0),
            ..Transform::default()
        },
    };
    let (skeleton, _) = Skeleton::new(&[
        joint("root", None, 0.0),
        joint("mid", Some(0), 0.3),
        joint("tip", Some(1), 0.3),
    ])
    .unwrap();
    let n = 31;
    let times: Vec<f32> = (0..n).map(|i| i as f32 / 30.0).collect();
    let rot = RotationTrack::new_rotation(
        "r",
        1,
        Interpolation::Linear,
        times.clone(),
        times
            .iter()
            .map(|t| Quat::from_rotation_z(t * 2.0))
            .collect(),
    )
    .unwrap();
    let tr = Vec3Track::new(
        "t",
        0,
        Interpolation::Linear,
        times.clone(),
        times.iter().map(|t| Vec3::new(t.sin(), 0.0, *t)).collect(),
        1,
    )
    .unwrap();
    let w = MorphWeightsTrack::new(
        "w",
        0,
        Interpolation::Linear,
        times.clone(),
        times.iter().flat_map(|t| [*t, 1.0 - t]).collect(),
        2,
    )
    .unwrap();
    let wave = Clip::new("wave", vec![tr.clone()], vec![rot], vec![], vec![w]);
    // A second clip: the root translation only, over a shorter time.
    let mut slide = Clip::new("slide", vec![tr], vec![], vec![], vec![]);
    slide.translations[0]
        .times
        .iter_mut()
        .for_each(|t| *t *= 0.5);
    slide.duration *= 0.5;
    let model = Model::new(
        skeleton,
        Vec::new(),
        Vec::new(),
        Vec::new(),
        vec![MorphSlot {
            joint: 2,
            offset: 0,
            count: 2,
        }],
        vec![0.25, 0.5],
        vec![wave, slide],
    )
    .unwrap();
    let (asset, reports) =
        CompressedAsset::compress_model(&model, None, &CompressionSettings::default(), "test")
            .unwrap();
    assert_eq!(reports.len(), 2);
    asset
}

#[test]
fn round_trips() {
    let a = sample_asset();
    let bytes = a.to_bytes();
    let b = CompressedAsset::from_bytes(&bytes).unwrap();
    assert_eq!(b.to_bytes(), bytes);
    assert_eq!(b.skeleton.names(), a.skeleton.names());
    assert_eq!(b.skeleton.parents(), a.skeleton.parents());
    assert_eq!(b.skeleton.rest_pose(), a.skeleton.rest_pose());
    assert_eq!(b.morph_slots, a.morph_slots);
    assert_eq!(b.rest_weights, a.rest_weights);
    assert_eq!(b.info, a.info);
    assert_eq!(b.clips.len(), 2);
    for (x, y) in b.clips.iter().zip(&a.clips) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.clip.as_bytes(), y.clip.as_bytes());
        assert_eq!(
            (x.max_error_cm, x.p99_error_cm),
            (y.max_error_cm, y.p99_error_cm)
        );
        assert_eq!(
            (x.raw_bytes, x.source_key_bytes),
            (y.raw_bytes, y.source_key_bytes)
        );
    }
    assert_eq!(b.clips[0].name, "wave");
    assert_eq!(b.find_clip("slide"), Some(1));
    assert_eq!(b.find_clip("1"), Some(1));
    assert_eq!(b.find_clip("2"), None);
    // 31 keys on each of 3 tracks: 3 times, then 3 + 4 + 2 components per key (T, R, weights).
    assert_eq!(b.clips[0].source_key_bytes, Some(4 * 31 * (3 + 3 + 4 + 2)));
}

#[test]
fn decoded_clip_matches_the_compressed_sampler() {
    let a = sample_asset();
    let model = a.to_model().unwrap();
    assert_eq!(model.clips.len(), 2);
    for (index, clip) in model.clips.iter().enumerate() {
        let compressed = &a.clips[index].clip;
        assert_eq!(clip.duration, compressed.duration_secs());
        let mut buffers = model.pose_buffers();
        let mut ctx = crate::SamplingContext::new(clip);
        let mut local = a.skeleton.rest_pose().to_vec();
        let mut weights = a.rest_weights.clone();
        for k in 0..=97 {
            let t = k as f32 * clip.duration / 97.0;
            model
                .evaluate_clip(index, &mut ctx, t, &mut buffers)
                .unwrap();
            DecompressionJob {
                clip: compressed,
                time: t,
                local: &mut local,
                weights: &mut weights,
                weight_offsets: &[0],
            }
            .run()
            .unwrap();
            for (x, y) in buffers.local.iter().zip(&local) {
                assert!((x.translation - y.translation).length() < 1e-5, "t {t}");
                assert!(x.rotation.dot(y.rotation).abs() > 1.0 - 1e-6, "t {t}");
            }
            for (x, y) in buffers.weights.iter().zip(&weights) {
                assert!((x - y).abs() < 1e-5, "t {t}");
            }
        }
    }
}

#[test]
fn buffers_are_aligned_and_the_layout_is_canonical() {
    let bytes = sample_asset().to_bytes();
    let a = CompressedAsset::from_bytes(&bytes).unwrap();
    let mut starts = Vec::new();
    for c in &a.clips {
        let b = c.clip.as_bytes();
        let at = bytes.windows(b.len()).position(|w| w == b).unwrap();
        assert_eq!(at % BUFFER_ALIGN, 0);
        starts.push(at);
    }
    assert!(starts[0] < starts[1]);
    // A non-zero padding byte before the second buffer is refused (with the checksum fixed).
    let mut bad = bytes.clone();
    let pad = starts[1] - 1;
    if bad[pad] == 0 && pad > starts[0] + a.clips[0].clip.as_bytes().len() - 1 {
        bad[pad] = 7;
        let sum = checksum(&bad[16..]);
        bad[12..16].copy_from_slice(&sum.to_le_bytes());
        let e = CompressedAsset::from_bytes(&bad).unwrap_err().to_string();
        assert!(e.contains("padding"), "{e}");
    }
}

#[test]
fn a_model_without_clips_or_a_bad_index_is_refused() {
    let a = sample_asset();
    let model = a.to_model().unwrap();
    let s = CompressionSettings::default();
    let e = CompressedAsset::compress_model(&model, Some(&[]), &s, "test").unwrap_err();
    assert!(e.to_string().contains("no clips"), "{e}");
    let e = CompressedAsset::compress_model(&model, Some(&[5]), &s, "test").unwrap_err();
    assert!(
        matches!(e, CompressModelError::NoClip { index: 5, clips: 2 }),
        "{e}"
    );
}

#[test]
fn errors_name_the_problem() {
    let bytes = sample_asset().to_bytes();
    let e = CompressedAsset::from_bytes(&bytes[..bytes.len() - 10]).unwrap_err();
    assert!(matches!(e, ContainerError::Length { .. }), "{e}");
    let e = CompressedAsset::from_bytes(&bytes[..10]).unwrap_err();
    assert!(e.to_string().contains("truncated in the header"), "{e}");
    let mut bad = bytes.clone();
    bad[60] ^= 0x40;
    let e = CompressedAsset::from_bytes(&bad).unwrap_err();
    assert!(e.to_string().contains("corrupted"), "{e}");
    let mut bad = bytes.clone();
    bad[0] = b'X';
    assert!(matches!(
        CompressedAsset::from_bytes(&bad).unwrap_err(),
        ContainerError::BadMagic { .. }
    ));
    // A structurally bad file with a valid checksum: the joint count says 1000.
    let mut bad = bytes.clone();
    bad[16..20].copy_from_slice(&1000u32.to_le_bytes());
    let sum = checksum(&bad[16..]);
    bad[12..16].copy_from_slice(&sum.to_le_bytes());
    let e = CompressedAsset::from_bytes(&bad).unwrap_err();
    assert!(e.to_string().contains("joint table"), "{e}");
    // An unknown version names the range read.
    let mut bad = bytes.clone();
    bad[4..6].copy_from_slice(&9u16.to_le_bytes());
    let e = CompressedAsset::from_bytes(&bad).unwrap_err().to_string();
    assert!(e.contains("version 9") && e.contains("1 to 2"), "{e}");
    // A clip count the file cannot hold is refused before allocating.
    let mut bad = bytes.clone();
    bad[24..28].copy_from_slice(&u32::MAX.to_le_bytes());
    let sum = checksum(&bad[16..]);
    bad[12..16].copy_from_slice(&sum.to_le_bytes());
    let e = CompressedAsset::from_bytes(&bad).unwrap_err().to_string();
    assert!(e.contains("clip table"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// Truncating or corrupting a file anywhere gives an error (or, for a corruption
    /// the checksum happens to miss, a valid asset), never a panic.
    #[test]
    fn truncation_and_corruption_never_panic(
        edits in proptest::collection::vec((0usize..4096, any::<u8>()), 0..6),
        cut in proptest::option::of(0usize..4096),
        fix_header in any::<bool>(),
    ) {
        let mut bytes = sample_asset().to_bytes();
        for (at, v) in edits {
            let n = bytes.len();
            bytes[at % n] ^= v | 1;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut % (bytes.len() + 1));
        }
        if fix_header && bytes.len() >= 16 {
            // Make length and checksum agree so that the structural checks run too.
            let n = bytes.len() as u32;
            bytes[8..12].copy_from_slice(&n.to_le_bytes());
            let sum = checksum(&bytes[16..]);
            bytes[12..16].copy_from_slice(&sum.to_le_bytes());
        }
        if let Ok(asset) = CompressedAsset::from_bytes(&bytes) {
            // What reads also decodes (or says why not), without panicking.
            let _ = asset.to_model();
        } else {
            let e = CompressedAsset::from_bytes(&bytes).unwrap_err().to_string();
            prop_assert!(e.starts_with("compressed clip file:"));
            prop_assert!(!e.contains('\n'));
        }
    }
}
