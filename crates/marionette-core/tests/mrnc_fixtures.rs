//! Every buffer version this build reads has a committed fixture: each is read, sampled and
//! compared with the values its own encoder sampled when it was written; a flipped byte in
//! any of them is refused with a one-line error, never a panic.

use marionette_core::compress::{BufferVersion, CompressedClip, DecompressionJob, TrackKind};
use marionette_core::Transform;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/mrnc")
        .join(name)
}

/// One expected sample: time, joint, translation, rotation (x, y, z, w).
struct Expected {
    time_secs: f32,
    joint: usize,
    translation: [f32; 3],
    rotation: [f32; 4],
}

/// The `samples` lines of a fixture's JSON file (one object per line, numbers in a fixed
/// order: time, joint, translation, rotation).
fn expected(name: &str) -> (u16, Vec<Expected>) {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let version = text
        .lines()
        .find(|l| l.contains("\"version\""))
        .and_then(|l| l.split(':').nth(1))
        .map(|v| v.trim().trim_end_matches(',').parse().unwrap())
        .unwrap();
    let samples = text
        .lines()
        .filter(|l| l.contains("\"time_secs\""))
        .map(|l| {
            let numbers: Vec<f32> = l
                .split(|c: char| !(c.is_ascii_digit() || "-.e".contains(c)))
                .filter(|s| s.chars().any(|c| c.is_ascii_digit()))
                .map(|s| s.parse().unwrap())
                .collect();
            assert_eq!(numbers.len(), 9, "{l}");
            Expected {
                time_secs: numbers[0],
                joint: numbers[1] as usize,
                translation: [numbers[2], numbers[3], numbers[4]],
                rotation: [numbers[5], numbers[6], numbers[7], numbers[8]],
            }
        })
        .collect();
    (version, samples)
}

/// Reads a fixture and checks its samples: every value within `tolerance` (the encoder that
/// wrote it and this decoder compute in `f32`; conversion of old versions keeps every key bit
/// for bit, so they agree to rounding).
fn check(buffer: &str, values: &str, version: BufferVersion, tolerance: f32) {
    let bytes = std::fs::read(fixture(buffer)).unwrap();
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), version as u16);
    let (stored_version, samples) = expected(values);
    assert_eq!(stored_version, version as u16);
    assert!(samples.len() >= 20, "{} samples", samples.len());
    let clip = CompressedClip::from_bytes(bytes.clone()).unwrap();
    let mut worst = 0.0f32;
    let mut checked = 0;
    for e in &samples {
        // Joints the clip does not animate keep this value.
        let mut pose = vec![Transform::IDENTITY; clip.joint_count() as usize];
        DecompressionJob {
            clip: &clip,
            time: e.time_secs,
            local: &mut pose,
            weights: &mut [],
            weight_offsets: &[],
        }
        .run()
        .unwrap();
        let p = pose[e.joint];
        // Only what the clip drives: the rest of the stored pose is the skeleton's.
        for t in clip.tracks().iter().filter(|t| t.joint as usize == e.joint) {
            let (got, want): (Vec<f32>, &[f32]) = match t.kind {
                TrackKind::Translation => (p.translation.to_array().to_vec(), &e.translation),
                TrackKind::Rotation => (p.rotation.to_array().to_vec(), &e.rotation),
                TrackKind::Scale => continue,
            };
            for (g, w) in got.iter().zip(want) {
                worst = worst.max((g - w).abs());
            }
            checked += 1;
        }
    }
    assert!(checked >= 20, "{checked} tracks sampled");
    assert!(worst <= tolerance, "{buffer}: worst difference {worst}");
    // Every flipped byte is refused (the checksum or a field check), with one line.
    for at in (0..bytes.len())
        .step_by(7)
        .chain([4, 5, 8, 12, bytes.len() - 1])
    {
        let mut bad = bytes.clone();
        bad[at] ^= 0x5A;
        let Err(err) = CompressedClip::from_bytes(bad) else {
            panic!("{buffer}: a flipped byte at {at} was accepted");
        };
        let message = err.to_string();
        assert!(!message.contains('\n'), "{message}");
        assert!(message.starts_with("compressed clip"), "{message}");
    }
    // Truncated buffers too.
    for len in [0, 3, 15, 47, bytes.len() / 2, bytes.len() - 1] {
        assert!(CompressedClip::from_bytes(bytes[..len].to_vec()).is_err());
    }
}

#[test]
fn version_2_fixture_samples_as_written() {
    check(
        "v2_131_01_120.mrnc",
        "v2_131_01_120.json",
        BufferVersion::V2,
        1e-5,
    );
}

#[test]
fn version_1_fixture_samples_as_written() {
    check(
        "v1_131_01_120.mrnc",
        "v1_131_01_120.json",
        BufferVersion::V1,
        1e-5,
    );
}

#[test]
fn version_3_fixture_samples_as_written() {
    check(
        "v3_131_01_120.mrnc",
        "v3_131_01_120.json",
        BufferVersion::V3,
        1e-6,
    );
    // The fixture exercises the version's features: segments, a basis, sub-ranges.
    let clip =
        CompressedClip::from_bytes(std::fs::read(fixture("v3_131_01_120.mrnc")).unwrap()).unwrap();
    assert!(clip.segment_count() > 1);
    assert!(clip
        .tracks()
        .iter()
        .any(|t| t.basis != marionette_core::glam::Quat::IDENTITY));
}

#[test]
fn version_2_reads_as_the_current_version() {
    let bytes = std::fs::read(fixture("v2_131_01_120.mrnc")).unwrap();
    let clip = CompressedClip::from_bytes(bytes).unwrap();
    assert_eq!(
        u16::from_le_bytes([clip.as_bytes()[4], clip.as_bytes()[5]]),
        BufferVersion::CURRENT as u16
    );
    // Converted buffers read back as they are.
    let again = CompressedClip::from_bytes(clip.as_bytes().to_vec()).unwrap();
    assert_eq!(again.as_bytes(), clip.as_bytes());
    assert_eq!(again.tracks(), clip.tracks());
}

#[test]
fn version_numbers_are_never_renumbered() {
    assert_eq!(BufferVersion::V1 as u16, 1);
    assert_eq!(BufferVersion::V2 as u16, 2);
    assert_eq!(BufferVersion::V3 as u16, 3);
    assert_eq!(BufferVersion::CURRENT, BufferVersion::V3);
    for v in 1..=3 {
        assert_eq!(BufferVersion::from_u16(v).map(|v| v as u16), Some(v));
    }
    assert_eq!(BufferVersion::from_u16(0), None);
    assert_eq!(BufferVersion::from_u16(4), None);
}
