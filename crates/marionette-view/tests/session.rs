//! The per-page animator session without a browser: pose frames' layout, that the frames
//! are the animator's (a blend of weight 0 is the plain clip, weight 1 the other clip,
//! exactly), a cross-fade's progress, sprite sheets and point caches, and that a frame
//! echoes the time asked for bit for bit (the page waits for that time).

use marionette_view::session::{Session, POINTS_MAGIC, POSE_HEADER_BYTES, POSE_MAGIC};
use marionette_view::ViewAsset;
use std::path::PathBuf;
use std::sync::Arc;

fn asset(rel: &str) -> Arc<ViewAsset> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(rel);
    Arc::new(ViewAsset::open(&path, None, &[]).expect("open"))
}

fn ok(session: &mut Session, message: &str) -> serde_json::Value {
    let (replies, frame) = session.handle(message);
    assert!(frame.is_none());
    let v = serde_json::to_value(&replies[0]).unwrap();
    assert_ne!(v["type"], "error", "{message}: {v}");
    v
}

fn pose(session: &mut Session, t: f64) -> Vec<u8> {
    let (_, frame) = session.handle(&format!(r#"{{"op":"pose","t":{t}}}"#));
    frame.expect("a pose frame").to_vec()
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

#[test]
fn a_pose_frame_holds_the_palettes_weights_and_joints_it_counts() {
    let fox = asset("gltf/Fox.glb");
    let mut s = Session::new(fox.clone());
    let cycle = ok(
        &mut s,
        r#"{"op":"configure","clip":2,"rate":-2,"loop":"pingpong"}"#,
    );
    let run = f64::from(fox.model.clips[2].duration);
    assert!((cycle["cycle_secs"].as_f64().unwrap() - run / 2.0 * 2.0).abs() < 1e-6);
    let b = pose(&mut s, 0.25);
    assert_eq!(u32_at(&b, 0), POSE_MAGIC);
    let (p, w, j) = (
        u32_at(&b, 4) as usize,
        u32_at(&b, 8) as usize,
        u32_at(&b, 12) as usize,
    );
    assert_eq!((p, w, j), (24, 0, 26));
    assert_eq!(u32_at(&b, 68), 0, "no comparison");
    assert_eq!(b.len(), POSE_HEADER_BYTES + 4 * (16 * p + w + 16 * j));
    assert_eq!(f64_at(&b, 16), 0.25);
    // Reverse at rate 2 from the end: clip time = duration − 0.5 s.
    assert!(
        (f64_at(&b, 24) - (run - 0.5)).abs() < 1e-5,
        "{}",
        f64_at(&b, 24)
    );
    assert_eq!(f64_at(&b, 32), -1.0, "no fade");
}

#[test]
fn blend_weights_zero_and_one_are_the_plain_clips() {
    let fox = asset("gltf/Fox.glb");
    let mut s = Session::new(fox);
    let frames = |s: &mut Session, config: &str| {
        ok(s, config);
        pose(s, 0.4)[POSE_HEADER_BYTES..].to_vec()
    };
    let walk = frames(&mut s, r#"{"op":"configure","clip":1}"#);
    let run = frames(&mut s, r#"{"op":"configure","clip":2}"#);
    let w0 = frames(
        &mut s,
        r#"{"op":"configure","clip":1,"blend":{"clip":2,"weight":0}}"#,
    );
    let w1 = frames(
        &mut s,
        r#"{"op":"configure","clip":1,"blend":{"clip":2,"weight":1}}"#,
    );
    let half = frames(
        &mut s,
        r#"{"op":"configure","clip":1,"blend":{"clip":2,"weight":0.5}}"#,
    );
    assert_eq!(w0, walk);
    assert_eq!(w1, run);
    assert_ne!(half, walk);
    assert_ne!(half, run);
}

#[test]
fn a_cross_fade_reports_its_progress_and_ends_on_the_target() {
    let fox = asset("gltf/Fox.glb");
    let mut s = Session::new(fox);
    ok(
        &mut s,
        r#"{"op":"configure","clip":1,"fade":{"clip":2,"at_secs":0.2,"secs":0.4}}"#,
    );
    assert_eq!(f64_at(&pose(&mut s, 0.1), 32), -1.0);
    let mid = f64_at(&pose(&mut s, 0.3), 32);
    assert!((mid - 0.25).abs() < 1e-6, "{mid}");
    assert_eq!(f64_at(&pose(&mut s, 0.7), 32), -1.0, "the fade is over");
}

#[test]
fn sprite_sheets_reply_with_the_frame_shown() {
    let sheet = asset("sprites/countAndColours.json");
    assert_eq!(sheet.description.clips.len(), 4);
    let mut s = Session::new(sheet);
    ok(&mut s, r#"{"op":"configure","clip":3,"loop":"repeat"}"#);
    let (replies, frame) = s.handle(r#"{"op":"pose","t":0.35}"#);
    assert!(frame.is_none());
    let v = serde_json::to_value(&replies[0]).unwrap();
    assert_eq!(v["type"], "sprite");
    assert_eq!(v["frame"], 15);
    assert_eq!(v["rect"], serde_json::json!([480, 0, 32, 32]));
    let (replies, _) = s.handle(r#"{"op":"configure","clip":3,"blend":{"clip":1,"weight":0.5}}"#);
    assert_eq!(serde_json::to_value(&replies[0]).unwrap()["type"], "error");
}

#[test]
fn point_caches_reply_with_positions() {
    let cache = asset("pointcache/cloth.mdd");
    let mut s = Session::new(cache);
    ok(&mut s, r#"{"op":"configure","clip":0}"#);
    let b = pose(&mut s, 0.5);
    assert_eq!(u32_at(&b, 0), POINTS_MAGIC);
    let n = u32_at(&b, 4) as usize;
    assert_eq!(n, 2500);
    assert_eq!(b.len(), 24 + 12 * n);
    let framing = ok(&mut s, r#"{"op":"frame","yaw_deg":30,"pitch_deg":15}"#);
    assert!(framing["distance"].as_f64().unwrap() > 0.0);
}

#[test]
fn a_pose_frame_echoes_the_time_asked_for_exactly() {
    // The page waits for the frame whose time equals its clock (`===`), so the time must
    // survive JSON text (the shortest round-trip digits, as JavaScript writes them).
    let fox = asset("gltf/Fox.glb");
    let mut s = Session::new(fox);
    ok(&mut s, r#"{"op":"configure","clip":2}"#);
    let mut t = 0.0f64;
    let mut differ = Vec::new();
    for i in 0..20_000u32 {
        // Frame times as a browser accumulates them (uneven steps).
        t += 1.0 / 60.0 + f64::from(i % 7) * 1e-4;
        let b = pose(&mut s, t);
        if f64_at(&b, 16) != t {
            differ.push(t);
        }
    }
    assert!(
        differ.is_empty(),
        "{} times changed, e.g. {:?}",
        differ.len(),
        &differ[..differ.len().min(3)]
    );
}
