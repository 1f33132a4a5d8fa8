//! Bad BVH input: every failure is a typed error that names the line; nothing panics.

use marionette_bvh::{parse, parse_bytes, BvhError};
use proptest::prelude::*;
use std::path::PathBuf;

const GOOD: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0 90
1 2 3 90 0 0 0 0 0
";

fn err(text: &str) -> BvhError {
    match parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn the_reference_text_parses() {
    assert!(parse(GOOD).is_ok());
}

#[test]
fn truncated_hierarchy_names_the_open_joint() {
    let text: String = GOOD.lines().take(9).collect::<Vec<_>>().join("\n");
    let e = err(&text);
    assert!(matches!(e, BvhError::Truncated { line: 9, .. }), "{e}");
    assert!(e.to_string().contains("'Spine' (opened at line 6)"), "{e}");
    let e = err("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0");
    assert!(matches!(e, BvhError::Truncated { line: 4, .. }), "{e}");
    assert!(matches!(err(""), BvhError::Truncated { .. }));
}

#[test]
fn truncated_motion_reports_missing_frames() {
    let text = GOOD.replace("Frames: 2", "Frames: 5");
    let e = err(&text);
    assert!(
        matches!(
            e,
            BvhError::MissingFrames {
                line: 20,
                declared: 5,
                found: 2
            }
        ),
        "{e}"
    );
    let cut = GOOD.rsplit_once("1 2 3 90").unwrap().0;
    let e = err(cut);
    assert!(
        matches!(
            e,
            BvhError::MissingFrames {
                declared: 2,
                found: 1,
                ..
            }
        ),
        "{e}"
    );
    let e = err(&GOOD.replace("Frames: 2", "Frames: 1"));
    assert!(
        matches!(
            e,
            BvhError::ExtraFrames {
                line: 20,
                declared: 1
            }
        ),
        "{e}"
    );
}

#[test]
fn row_width_disagreeing_with_channels() {
    let e = err(&GOOD.replace("1 2 3 90 0 0 0 0 0", "1 2 3 90 0 0 0 0"));
    assert!(
        matches!(
            e,
            BvhError::RowWidth {
                line: 20,
                frame: 1,
                expected: 9,
                got: 8
            }
        ),
        "{e}"
    );
    let e = err(&GOOD.replace("1 2 3 90 0 0 0 0 0", "1 2 3 90 0 0 0 0 0 7"));
    assert!(matches!(e, BvhError::RowWidth { got: 10, .. }), "{e}");
    // A CHANNELS count that disagrees with the rows.
    let e = err(&GOOD.replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 2 Zrotation Xrotation",
    ));
    assert!(
        matches!(
            e,
            BvhError::RowWidth {
                line: 19,
                expected: 8,
                got: 9,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn non_numeric_and_non_finite_values_name_the_channel() {
    let e = err(&GOOD.replace("1 2 3 90 0 0 0 0 0", "1 2 3 90 0 0 0 x 0"));
    assert!(matches!(e, BvhError::NotANumber { line: 20, .. }), "{e}");
    assert!(e.to_string().contains("joint 'Spine' Xrotation"), "{e}");
    let e = err(&GOOD.replace("1 2 3 90 0 0 0 0 0", "1 2 3 NaN 0 0 0 0 0"));
    assert!(matches!(e, BvhError::NonFinite { line: 20, .. }), "{e}");
    let e = err(&GOOD.replace("OFFSET 0 1 0\n    CHANNELS", "OFFSET 0 one 0\n    CHANNELS"));
    assert!(matches!(e, BvhError::NotANumber { line: 8, .. }), "{e}");
    let e = err(&GOOD.replace("Frames: 2", "Frames: two"));
    assert!(matches!(e, BvhError::BadFrameCount { line: 17, .. }), "{e}");
    let e = err(&GOOD.replace("CHANNELS 3", "CHANNELS three"));
    assert!(
        matches!(e, BvhError::BadChannelCount { line: 9, .. }),
        "{e}"
    );
    let e = err(&GOOD.replace(
        "Zrotation Xrotation Yrotation\n  JOINT",
        "Zrotation Xrotation Wrotation\n  JOINT",
    ));
    assert!(matches!(e, BvhError::UnknownChannel { line: 5, .. }), "{e}");
}

#[test]
fn zero_or_negative_frame_time() {
    for bad in ["0", "-0.01", "0.0"] {
        let e = err(&GOOD.replace("Frame Time: 0.5", &format!("Frame Time: {bad}")));
        assert!(
            matches!(e, BvhError::BadFrameTime { line: 18, .. }),
            "{bad}: {e}"
        );
    }
    let e = err(&GOOD.replace("Frame Time: 0.5", "Frame Time: inf"));
    assert!(matches!(e, BvhError::NonFinite { line: 18, .. }), "{e}");
}

#[test]
fn structural_errors() {
    let e = err(&GOOD.replace("    OFFSET 0 1 0\n    CHANNELS", "    CHANNELS"));
    assert!(matches!(e, BvhError::MissingOffset { line: 13, .. }), "{e}");
    let e = err(&GOOD.replace(
        "      OFFSET 0 1 0\n",
        "      OFFSET 0 1 0\n      CHANNELS 1 Xrotation\n",
    ));
    assert!(
        matches!(e, BvhError::EndSiteContent { line: 13, .. }),
        "{e}"
    );
    let e = err(&GOOD.replace("ROOT Hips", "ROOT"));
    assert!(matches!(e, BvhError::MissingName { line: 2, .. }), "{e}");
    let e = err("HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 1\n");
    assert!(matches!(e, BvhError::NoJoints { line: 2 }), "{e}");
    let e = err(&GOOD.replace("JOINT Spine", "JIONT Spine"));
    assert!(matches!(e, BvhError::Unexpected { line: 6, .. }), "{e}");
    assert!(matches!(
        parse_bytes(b"HIERARCHY\n\xff"),
        Err(BvhError::NotUtf8 { line: 2 })
    ));
}

#[test]
fn zero_frames_is_a_model_without_clips() {
    let text = GOOD.split("Frames: 2").next().unwrap().to_string() + "Frames: 0\nFrame Time: 0.1\n";
    let b = parse(&text).unwrap();
    let m = b.to_model("empty").unwrap();
    assert!(m.clips.is_empty());
    assert_eq!(m.skeleton.joint_count(), 3);
}

/// 100 000 nested joints: no recursion anywhere, so no stack overflow.
#[test]
fn very_deep_hierarchy_does_not_overflow() {
    let depth = 100_000;
    let mut text = String::from("HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n");
    for i in 1..depth {
        text.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\n"));
    }
    for _ in 0..depth {
        text.push_str("}\n");
    }
    text.push_str("MOTION\nFrames: 1\nFrame Time: 0.1\n5\n");
    let b = parse(&text).unwrap();
    assert_eq!(b.joints.len(), depth);
    assert_eq!(b.joints[depth - 1].parent, Some(depth - 2));
    let m = b.to_model("deep").unwrap();
    assert_eq!(m.skeleton.joint_count(), depth);
    // Unclosed: a clear error, not a crash.
    let cut = text.split("}\n").next().unwrap();
    assert!(matches!(parse(cut), Err(BvhError::Truncated { .. })));
}

fn real_file() -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/bvh/131_01.bvh");
    let bytes = std::fs::read(path).unwrap();
    // The hierarchy and the first ~40 frames keep each case fast.
    let text = String::from_utf8(bytes).unwrap();
    let keep: Vec<&str> = text.split_inclusive('\n').take(187 + 37).collect();
    keep.concat()
        .replace("Frames: 994", "Frames: 37")
        .into_bytes()
}

const INTERESTING: &[u8] = b"{}\n\r\t .-e0123456789xX#JOINTEnd:\xff\x00";

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Random truncations and byte mutations of a real file: parse and build never panic.
    #[test]
    fn random_truncations_and_mutations_never_panic(
        cut in 0usize..=100_000,
        edits in proptest::collection::vec((0usize..100_000, 0usize..INTERESTING.len(), 0u8..3), 0..6),
    ) {
        let mut bytes = real_file();
        prop_assume!(parse_bytes(&bytes).is_ok());
        for (at, byte, op) in edits {
            let at = at % bytes.len().max(1);
            match op {
                0 => bytes[at] = INTERESTING[byte],
                1 => bytes.insert(at, INTERESTING[byte]),
                _ => { bytes.remove(at); }
            }
        }
        bytes.truncate(cut % (bytes.len() + 1));
        if let Ok(b) = parse_bytes(&bytes) {
            let _ = b.to_model("fuzz");
        }
    }
}
