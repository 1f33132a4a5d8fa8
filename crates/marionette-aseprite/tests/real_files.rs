//! The three bundled Aseprite exports, checked against their JSON read independently
//! (serde_json::Value), plus one test per class of bad input and a corruption proptest.

use marionette_aseprite::{load, parse_str, AsepriteError, Layout};
use marionette_core::sprite::{Direction, SpriteError};
use marionette_core::LoopMode;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/sprites")
        .join(name)
}

/// Frames of the JSON in file order, as (name, object): array order for the array layout;
/// for the hash layout the keys sorted by where they occur in the raw text.
fn frames_in_file_order(text: &str, v: &Value) -> Vec<(String, Value)> {
    match &v["frames"] {
        Value::Array(a) => a
            .iter()
            .map(|f| (f["filename"].as_str().unwrap().to_string(), f.clone()))
            .collect(),
        Value::Object(m) => {
            let mut named: Vec<(usize, String, Value)> = m
                .iter()
                .map(|(k, f)| {
                    let at = text.find(&format!("\"{k}\"")).unwrap();
                    (at, k.clone(), f.clone())
                })
                .collect();
            named.sort_by_key(|x| x.0);
            named.into_iter().map(|(_, k, f)| (k, f)).collect()
        }
        other => panic!("frames is {other}"),
    }
}

/// The play order of a tag, written out from the Aseprite rules independently of the
/// library.
fn expected_sequence(from: usize, to: usize, dir: &str) -> Vec<usize> {
    let f: Vec<usize> = (from..=to).collect();
    let r: Vec<usize> = (from..=to).rev().collect();
    match dir {
        "forward" => f,
        "reverse" => r,
        "pingpong" => {
            let mut s = f.clone();
            if f.len() > 2 {
                s.extend(f[1..f.len() - 1].iter().rev());
            }
            s
        }
        other => panic!("direction {other}"),
    }
}

fn check_file(name: &str, layout: Layout, frames: usize, tags: usize) {
    let path = asset(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    let a = load(&path).unwrap();
    assert_eq!(a.layout, layout);
    let sheet = &a.sheet;
    let size = (
        v["meta"]["size"]["w"].as_u64().unwrap() as u32,
        v["meta"]["size"]["h"].as_u64().unwrap() as u32,
    );
    assert_eq!(sheet.image_size(), size, "{name}: meta.size");
    let expected = frames_in_file_order(&text, &v);
    assert_eq!(expected.len(), frames, "{name}: frame count in the JSON");
    assert_eq!(sheet.frames().len(), frames, "{name}");
    for (i, ((ename, ef), f)) in expected.iter().zip(sheet.frames()).enumerate() {
        assert_eq!(&f.name, ename, "{name} frame {i}: name / order");
        let r = &ef["frame"];
        let rect = [&r["x"], &r["y"], &r["w"], &r["h"]].map(|x| x.as_u64().unwrap() as u32);
        assert_eq!(f.rect.to_array(), rect, "{name} frame {i}: rect");
        let d_ms = ef["duration"].as_f64().unwrap();
        assert_eq!(f.duration_secs, d_ms / 1000.0, "{name} frame {i}: duration");
        let s = &ef["spriteSourceSize"];
        let src = [&s["x"], &s["y"], &s["w"], &s["h"]].map(|x| x.as_u64().unwrap() as u32);
        assert_eq!(f.source_rect.to_array(), src, "{name} frame {i}");
        let ss = &ef["sourceSize"];
        assert_eq!(
            f.source_size,
            (
                ss["w"].as_u64().unwrap() as u32,
                ss["h"].as_u64().unwrap() as u32
            )
        );
        assert_eq!(f.is_trimmed(), ef["trimmed"].as_bool().unwrap());
        let uv = sheet.uv_rect(i).unwrap();
        assert_eq!(uv[0], rect[0] as f32 / size.0 as f32);
        assert_eq!(uv[3], (rect[1] + rect[3]) as f32 / size.1 as f32);
    }
    let jtags = v["meta"]["frameTags"].as_array().unwrap();
    assert_eq!(jtags.len(), tags, "{name}: tags in the JSON");
    assert_eq!(sheet.tags().len(), tags);
    for (t, jt) in sheet.tags().iter().zip(jtags) {
        let (from, to) = (
            jt["from"].as_u64().unwrap() as usize,
            jt["to"].as_u64().unwrap() as usize,
        );
        let dir = jt["direction"].as_str().unwrap();
        assert_eq!(t.name, jt["name"].as_str().unwrap());
        assert_eq!((t.from, t.to), (from, to), "{name} tag {}", t.name);
        assert_eq!(t.direction.as_str(), dir, "{name} tag {}", t.name);
        // Play the tag, repeating, and check the frame at the middle of every step of two
        // loops against the independently unrolled sequence and the JSON durations.
        let seq = expected_sequence(from, to, dir);
        let clip = sheet.clip(Some(&t.name)).unwrap();
        let dur_ms = |f: usize| expected[f].1["duration"].as_f64().unwrap();
        let total: f64 = seq.iter().map(|&f| dur_ms(f)).sum::<f64>() / 1000.0;
        assert!(
            (clip.duration_secs() - total).abs() < 1e-12,
            "{name} tag {}",
            t.name
        );
        let pb = clip.playback(0.0, 1.0, LoopMode::Repeat, None).unwrap();
        let mut start = 0.0;
        for lap in 0..2 {
            for &f in &seq {
                let d = dur_ms(f) / 1000.0;
                for t_in in [start + 0.5 * d, start] {
                    let s = clip.sample(&pb, t_in).unwrap();
                    assert_eq!(s.frame, f, "{name} tag {} lap {lap} at {t_in} s", t.name);
                }
                start += d;
            }
        }
    }
}

#[test]
fn man_hash_layout_8_forward_tags() {
    check_file("man.json", Layout::Hash, 12, 8);
    let a = load(&asset("man.json")).unwrap();
    assert!(a
        .sheet
        .tags()
        .iter()
        .all(|t| t.direction == Direction::Forward));
    // Single-frame tags are that frame at any time.
    let idle = a.sheet.clip(Some("IdleUp")).unwrap();
    assert_eq!(idle.sequence(), [3]);
    assert!(a.warnings.is_empty(), "{:?}", a.warnings);
}

#[test]
fn count_and_colours_array_layout_mixed_durations() {
    check_file("countAndColours.json", Layout::Array, 19, 4);
    let a = load(&asset("countAndColours.json")).unwrap();
    // meta.image is "examples/countAndColours.png": found beside the JSON by file name.
    assert_eq!(
        a.image_declared.as_deref(),
        Some("examples/countAndColours.png")
    );
    assert_eq!(
        a.image_path.unwrap().file_name().unwrap(),
        "countAndColours.png"
    );
    assert_eq!(a.warnings.len(), 1, "{:?}", a.warnings);
    let pp = a.sheet.clip(Some("PingPong")).unwrap();
    assert_eq!(pp.sequence(), [15, 16, 17, 18, 17, 16]);
    let down = a.sheet.clip(Some("NumbersDown")).unwrap();
    assert_eq!(down.sequence(), [14, 13, 12, 11]);
    let mut durations: Vec<u64> = a
        .sheet
        .frames()
        .iter()
        .map(|f| (f.duration_secs * 1000.0).round() as u64)
        .collect();
    durations.sort_unstable();
    durations.dedup();
    assert_eq!(durations, [100, 500]);
}

#[test]
fn beetle_grid_packing_and_overlapping_tags() {
    check_file("beetle.json", Layout::Hash, 3, 2);
    let a = load(&asset("beetle.json")).unwrap();
    assert_eq!(a.sheet.frames()[2].rect.to_array(), [0, 64, 64, 64]);
    assert_eq!(a.sheet.clip(Some("Loop")).unwrap().sequence(), [0, 1, 2, 1]);
    assert_eq!(
        a.sheet.clip(Some("Animation 2")).unwrap().sequence(),
        [2, 1]
    );
    // Negative rate on the ping-pong tag runs the unrolled loop backwards: 1, 2, 1, 0.
    let clip = a.sheet.clip(Some("Loop")).unwrap();
    let pb = clip.playback(0.0, -1.0, LoopMode::Repeat, None).unwrap();
    let frames: Vec<usize> = [0.25, 0.75, 1.25, 1.75]
        .iter()
        .map(|&t| clip.sample(&pb, t).unwrap().frame)
        .collect();
    assert_eq!(frames, [1, 2, 1, 0]);
}

/// A scratch folder holding a copy of `png` and a JSON written from `json`.
fn scratch(tag: &str, json: &str, png: Option<&str>) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("marionette-aseprite-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    if let Some(p) = png {
        std::fs::copy(asset(p), dir.join(p)).unwrap();
    }
    let path = dir.join("sheet.json");
    std::fs::write(&path, json).unwrap();
    path
}

fn man_text() -> String {
    std::fs::read_to_string(asset("man.json")).unwrap()
}

#[test]
fn frame_outside_the_image_names_the_frame() {
    let json = man_text().replacen("\"x\": 176", "\"x\": 180", 1);
    let path = scratch("outside", &json, Some("man.png"));
    let e = load(&path).unwrap_err();
    assert!(
        matches!(
            e,
            AsepriteError::Sheet {
                source: SpriteError::FrameOutsideImage { index: 11, .. },
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(msg.contains("frame 11 ('man 11.aseprite')"), "{msg}");
    assert!(msg.contains("192x24 px image"), "{msg}");
}

#[test]
fn zero_and_negative_durations_are_errors() {
    for (d, tag) in [("0", "zero"), ("-100", "negative")] {
        let json = man_text().replacen("\"duration\": 100", &format!("\"duration\": {d}"), 1);
        let path = scratch(tag, &json, Some("man.png"));
        let e = load(&path).unwrap_err();
        assert!(
            matches!(e, AsepriteError::BadDuration { index: 0, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("man 0.aseprite"), "{e}");
    }
}

#[test]
fn unknown_tag_lists_the_tags() {
    let a = load(&asset("beetle.json")).unwrap();
    let e = a.sheet.clip(Some("Run")).unwrap_err();
    assert_eq!(e.to_string(), "no tag 'Run' (tags: Loop, Animation 2)");
}

#[test]
fn unknown_direction_and_tag_range() {
    let json = man_text().replacen(
        "\"direction\": \"forward\"",
        "\"direction\": \"sideways\"",
        1,
    );
    let e = parse_str(&json, Path::new("m.json"), None).unwrap_err();
    assert!(e.to_string().contains("tag 0 ('IdleDown')"), "{e}");
    let json = man_text().replacen("\"to\": 11", "\"to\": 12", 1);
    let e = parse_str(&json, Path::new("m.json"), None).unwrap_err();
    assert!(e.to_string().contains("WalkLeft"), "{e}");
}

#[test]
fn malformed_json_says_where() {
    let text = man_text();
    let e = parse_str(&text[..500], Path::new("cut.json"), None).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("cut.json: malformed Aseprite JSON"),
        "{msg}"
    );
    assert!(msg.contains("line"), "{msg}");
    let e = parse_str("{\"frames\": 3}", Path::new("x.json"), None).unwrap_err();
    assert!(matches!(e, AsepriteError::Json { .. }), "{e}");
}

#[test]
fn missing_image_lists_where_it_looked() {
    let path = scratch("noimage", &man_text(), None);
    let e = load(&path).unwrap_err();
    assert!(matches!(e, AsepriteError::ImageMissing { .. }), "{e}");
    assert!(
        e.to_string().contains("meta.image 'man.png' not found"),
        "{e}"
    );
    // A file that is not a PNG.
    let path = scratch("notpng", &man_text(), None);
    std::fs::write(
        path.with_file_name("man.png"),
        b"GIF89a not a png at all....",
    )
    .unwrap();
    let e = load(&path).unwrap_err();
    assert!(matches!(e, AsepriteError::NotPng { .. }), "{e}");
}

#[test]
fn meta_size_must_match_the_png() {
    let json = man_text().replacen("\"w\": 192", "\"w\": 200", 1);
    let path = scratch("size", &json, Some("man.png"));
    let e = load(&path).unwrap_err();
    assert!(matches!(e, AsepriteError::SizeMismatch { .. }), "{e}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
    #[test]
    fn truncated_or_corrupted_json_never_panics(cut in 0usize..6000, at in 0usize..6000, byte in 0u8..128) {
        let text = std::fs::read(asset("countAndColours.json")).unwrap();
        let mut b = text[..cut.min(text.len())].to_vec();
        if !b.is_empty() {
            let i = at % b.len();
            b[i] = byte;
        }
        let s = String::from_utf8_lossy(&b);
        let _ = parse_str(&s, Path::new("fuzz.json"), None);
    }
}
