//! `marionette view` end to end in headless Chromium (Debian's `chromium`, driven by
//! `playwright-core` from `tools/browser-tests/`): the page is loaded from a `marionette
//! view` started on a free port and checked against what the other commands print.
//!
//! - Fox.glb: pick Run, play, pause, scrub to 0.5 s, frame the model: the canvas's
//!   silhouette matches `marionette render` at the same time and camera (IoU ≥ 0.95); the
//!   events fired while playing are exactly those `marionette events` lists for the span
//!   played, the timeline marker sits at the event's global time, and the clip-time /
//!   frame readout shows the clip's time and `info`'s frame count and rate.
//! - The blend slider (Walk + Run at 0.3, phase sync) gives the joint matrices of `sample
//!   --blend Run:0.3 --sync phase`, and a cross-fade those of `sample --timeline` with the
//!   same fade (within 1e-5 of the model's size); both differ from plain Walk.
//! - A file the importer refuses shows the importer's one-line error on the page.
//! - A BVH (no meshes) is drawn as its bones.
//! - A point cache (cloth.mdd) shows at 0.5 s exactly the positions `sample` prints, as points.
//! - A sprite sheet plays its tags as a flipbook: the frame shown at each time is the one
//!   `sample --tag` prints, and the canvas holds that frame's opaque pixels, scaled.
//! - `--compare X.mcc` (Fox Walk compressed with a 0.5 cm bound): the error curve is drawn,
//!   its peak lies between half the compressor's recorded maximum and that maximum (+2 %),
//!   the paused pose's joint errors are within the bound, and the compressed skeleton
//!   is `sample` of the `.mcc` at the same time.
//!
//! - `--graph` (Fox.glb with `assets/graphs/fox_locomotion.toml`): the speed slider moved
//!   at 1.0 s starts Idle → Move, and at 1.15 s and 2 s the page shows the state, the
//!   transition's progress and the joint matrices `sample --graph … --inputs` gives for
//!   the same change (within 1e-5 of the model's size); the `look` button pressed while
//!   playing records inputs under which `sample` gives the page's state and pose.
//! - `--marker`: Run's sync markers sit on the timeline at the core's marker times
//!   (`Rig::markers`), forward and reversed; a bad graph or marker is one line at start
//!   and on the page.
//!
//! Without chromium, node or `npm ci` in `tools/browser-tests/` the tests print why and
//! pass, unless `CI=true` (then they fail). The silhouette comparison also needs a GPU
//! adapter for `render` (CI: lavapipe), as `tests/render.rs`.

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// `render`'s background in sRGB bytes is about (39, 44, 53); a pixel is part of the
/// silhouette when a channel differs from the corner pixel by more than this.
const SILHOUETTE_THRESHOLD: i32 = 24;
/// Joint matrices of the page and of `sample` (the same animator, through f32 frames).
const POSE_TOLERANCE: f64 = 1e-5;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tools() -> PathBuf {
    repo().join("tools/browser-tests")
}

/// `Err(reason)` when the browser tests cannot run here.
fn browser_ready() -> Result<(), String> {
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    if !Path::new(&chromium).exists() {
        return Err(format!("{chromium} not found (apt-get install chromium)"));
    }
    if Command::new("node").arg("--version").output().is_err() {
        return Err("node not found".into());
    }
    if !tools().join("node_modules/playwright-core").is_dir() {
        return Err("playwright-core not installed (npm ci in tools/browser-tests)".into());
    }
    Ok(())
}

/// One browser at a time: the tests of this file run in parallel threads, and several
/// headless Chromiums beside a workspace build starve each other (pages time out).
static ONE_BROWSER: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds [`ONE_BROWSER`] for a test (a failed test's poisoning is ignored).
fn one_browser() -> std::sync::MutexGuard<'static, ()> {
    ONE_BROWSER
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Whether to run; prints the reason and returns false when skipping (never in CI).
fn should_run(test: &str) -> bool {
    match browser_ready() {
        Ok(()) => true,
        Err(reason) if std::env::var("CI").as_deref() != Ok("true") => {
            eprintln!("{test}: skipped: {reason}");
            false
        }
        Err(reason) => panic!("{test}: CI=true but {reason}"),
    }
}

/// A running `marionette view`, killed on drop.
struct Server {
    child: Child,
    url: String,
    stderr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_view(args: &[&str]) -> Server {
    let mut child = Command::new(env!("CARGO_BIN_EXE_marionette"))
        .arg("view")
        .args(args)
        .args(["--port", "0"])
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start marionette view");
    let stdout = child.stdout.take().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let (etx, erx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut first = String::new();
        let _ = BufReader::new(stderr).read_line(&mut first);
        let _ = etx.send(first);
    });
    let line = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("marionette view printed no URL within 60 s");
    let url = line
        .strip_prefix("marionette view: ")
        .unwrap_or_else(|| panic!("unexpected first line: {line}"))
        .to_string();
    assert!(
        url.starts_with("http://127.0.0.1:"),
        "not on loopback: {url}"
    );
    let stderr = erx
        .recv_timeout(Duration::from_millis(300))
        .unwrap_or_default();
    Server { child, url, stderr }
}

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("view-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `view.mjs` against `url`; its JSON result. A failed page script is run once more
/// in a fresh browser (headless software WebGL on a loaded 2-core machine has timed out
/// once in several runs); a second failure fails the test.
fn drive(url: &str, out: &Path, scenario: &str) -> Value {
    let first = drive_once(url, out, scenario);
    if first["failure"].is_null() {
        return first;
    }
    eprintln!(
        "{scenario}: page script failed once ({}; console: {}); running it again",
        first["failure"], first["console"]
    );
    let v = drive_once(url, out, scenario);
    assert!(
        v["failure"].is_null(),
        "page script failed: {} (console: {})",
        v["failure"],
        v["console"]
    );
    v
}

fn drive_once(url: &str, out: &Path, scenario: &str) -> Value {
    let output = Command::new("timeout")
        .args(["300", "node"])
        .arg(tools().join("view.mjs"))
        .args([url, &out.display().to_string(), scenario])
        .output()
        .expect("run node");
    let text = String::from_utf8_lossy(&output.stdout);
    let last = text.lines().last().unwrap_or_default();
    let v: Value = serde_json::from_str(last).unwrap_or_else(|e| {
        panic!(
            "view.mjs printed no JSON ({e}): {text}\n{}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    v
}

fn cli_json(args: &[&str]) -> Value {
    let (code, out, err) = common::run(args);
    assert_eq!(code, 0, "marionette {args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

fn read_rgb(path: &Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for px in buf[..w * h * channels].chunks(channels) {
        rgb.extend_from_slice(&px[..3]);
    }
    (w, h, rgb)
}

fn silhouette(path: &Path) -> (usize, usize, Vec<bool>) {
    let (w, h, rgb) = read_rgb(path);
    let bg = [rgb[0], rgb[1], rgb[2]];
    let mask = rgb
        .chunks(3)
        .map(|p| (0..3).any(|c| (i32::from(p[c]) - i32::from(bg[c])).abs() > SILHOUETTE_THRESHOLD))
        .collect();
    (w, h, mask)
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    inter as f64 / union.max(1) as f64
}

/// Largest difference between the page's joint matrices (by joint name) and a `sample`
/// output's node world matrices, over the model's largest translation.
fn pose_error(page: &Value, sample: &Value) -> f64 {
    let names: Vec<&str> = page["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    let model: Vec<f64> = page["model"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let mut worst = 0.0f64;
    let mut scale = 1.0f64;
    let mut compared = 0;
    for node in sample["samples"][0]["nodes"].as_array().unwrap() {
        let Some(name) = node["name"].as_str() else {
            continue;
        };
        let Some(j) = names.iter().position(|n| *n == name) else {
            continue;
        };
        let world = node["world"].as_array().unwrap();
        for (k, w) in world.iter().enumerate() {
            let w = w.as_f64().unwrap();
            worst = worst.max((model[j * 16 + k] - w).abs());
            if k >= 12 {
                scale = scale.max(w.abs());
            }
        }
        compared += 1;
    }
    assert!(compared > 20, "only {compared} joints compared");
    worst / scale
}

#[test]
fn fox_in_chromium_plays_scrubs_and_matches_render_sample_and_events() {
    if !should_run("fox_in_chromium") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("fox");
    // Walk's sync markers show in the page's screenshot (docs/images/view_fox.png).
    let server = start_view(&[
        "assets/gltf/Fox.glb",
        "--event",
        "step@0.2",
        "--marker",
        "Walk:left@0.1",
        "--marker",
        "Walk:right@0.45",
    ]);
    let page = drive(&server.url, &out, "fox");

    // Played (Run, repeat, rate 1) then paused: the events fired are `events` over the span.
    let played = &page["played"];
    let t_end = played["t"].as_f64().unwrap();
    assert!(t_end > 1.5, "played to {t_end} s");
    let fox = common::assets().join("gltf/Fox.glb").display().to_string();
    let listed = cli_json(&[
        "events",
        &fox,
        "--clip",
        "Run",
        "--event",
        "step@0.2",
        "--from",
        "0",
        "--to",
        &t_end.to_string(),
        "--loop",
        "repeat",
        "--json",
    ]);
    let expected = listed["events"].as_array().unwrap();
    let fired = played["fired"].as_array().unwrap();
    assert_eq!(
        fired.len(),
        expected.len(),
        "fired {fired:?}, events lists {expected:?}"
    );
    assert!(fired.len() >= 2, "two passes of Run in {t_end} s");
    for (f, e) in fired.iter().zip(expected) {
        assert_eq!(f["name"], e["name"]);
        assert_eq!(f["pass"], e["pass"]);
        let (a, b) = (
            f["global_time"].as_f64().unwrap(),
            e["global_time"].as_f64().unwrap(),
        );
        assert!(
            (a - b).abs() < 1e-9,
            "event at {a} s on the page, {b} s from events"
        );
    }

    // Scrubbed to 0.5 s: the readout and the marker.
    let scrubbed = &page["scrubbed"];
    assert_eq!(scrubbed["t"].as_f64(), Some(0.5));
    assert!((scrubbed["local"].as_f64().unwrap() - 0.5).abs() < 1e-6);
    let readout = scrubbed["readout"].as_str().unwrap();
    assert!(readout.contains("t 0.500 s · clip 0.500 s"), "{readout}");
    let markers = scrubbed["markers"].as_array().unwrap();
    assert_eq!(markers.len(), 1, "{markers:?}");
    assert_eq!(markers[0]["name"], "step");
    let first = cli_json(&[
        "events", &fox, "--clip", "Run", "--event", "step@0.2", "--from", "0", "--to", "1.1",
        "--json",
    ]);
    let marker_t = markers[0]["global_time"].as_f64().unwrap();
    let listed_t = first["events"][0]["global_time"].as_f64().unwrap();
    assert!(
        (marker_t - listed_t).abs() < 1e-9,
        "marker {marker_t} s, events {listed_t} s"
    );

    // The frame counter: Walk's key grid as `info` reports it.
    let info = cli_json(&["info", &fox, "--json"]);
    let walk = info["clips"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "Walk")
        .expect("Walk in info");
    let blend = &page["blend"];
    let frames_text = format!(
        "/ {} ({} Hz)",
        walk["frames"].as_u64().unwrap(),
        walk["frame_rate_hz"].as_f64().unwrap()
    );
    let readout = blend["readout"].as_str().unwrap();
    assert!(
        readout.contains(&frames_text),
        "{readout} lacks {frames_text}"
    );
    let local = blend["local"].as_f64().unwrap();
    let frame: f64 = blend["frameNumber"].as_str().unwrap().parse().unwrap();
    assert_eq!(
        frame,
        (local * walk["frame_rate_hz"].as_f64().unwrap()).round()
    );

    // Blend slider and cross-fade: the poses `sample` computes.
    let blended = cli_json(&[
        "sample", &fox, "--clip", "Walk", "--blend", "Run:0.3", "--sync", "phase", "--loop",
        "repeat", "--time", "0.5", "--json",
    ]);
    let e = pose_error(blend, &blended);
    eprintln!("blend: page vs sample --blend, relative {e:.2e}");
    assert!(e < POSE_TOLERANCE, "blend pose differs by {e}");
    let walk_only = cli_json(&[
        "sample", &fox, "--clip", "Walk", "--loop", "repeat", "--time", "0.5", "--json",
    ]);
    assert!(
        pose_error(blend, &walk_only) > 1e-3,
        "the blend did not change the pose"
    );
    let timeline = out.join("fade.toml");
    std::fs::write(
        &timeline,
        "[[entry]]\nclip = \"Walk\"\nstart = 0.0\nloop = \"repeat\"\n\n\
         [[entry]]\nclip = \"Run\"\nstart = 0.4\nloop = \"repeat\"\nfade = { duration = 0.3 }\n",
    )
    .unwrap();
    let faded = cli_json(&[
        "sample",
        &fox,
        "--timeline",
        &timeline.display().to_string(),
        "--time",
        "0.5",
        "--json",
    ]);
    let fade = &page["fade"];
    let progress = fade["progress"].as_f64().unwrap();
    assert!(
        (progress - 1.0 / 3.0).abs() < 1e-5,
        "fade progress {progress}"
    );
    let e = pose_error(fade, &faded);
    eprintln!("cross-fade: page vs sample --timeline, relative {e:.2e}");
    assert!(e < POSE_TOLERANCE, "cross-fade pose differs by {e}");
    assert!(
        pose_error(fade, &walk_only) > 1e-3,
        "the fade did not change the pose"
    );

    // The silhouette against `render` at the same time (Run at 0.5 s: the clip started
    // 0.5 s before global 0) and camera (yaw 30°, pitch 15°, framed on that pose).
    let render_png = out.join("render_run_0.5.png");
    let (code, _, err) = common::run(&[
        "render",
        &fox,
        "--clip",
        "Run",
        "--start",
        "-0.5",
        "--seconds",
        "0",
        "--no-grid",
        "--size",
        "640x480",
        "--out",
        &render_png.display().to_string(),
    ]);
    if code != 0 && std::env::var_os("WGPU_BACKEND").is_none() {
        eprintln!("silhouette comparison skipped: render failed ({err})");
        return;
    }
    assert_eq!(code, 0, "render: {err}");
    let (w, h, rendered) = silhouette(&render_png);
    let (pw, ph, shown) = silhouette(&out.join("view_run_0.5.png"));
    assert_eq!((pw, ph), (w, h), "canvas size");
    let covered = shown.iter().filter(|&&b| b).count();
    assert!(covered > w * h / 50, "the page drew {covered} pixels");
    let score = iou(&rendered, &shown);
    eprintln!("silhouette IoU page vs render: {score:.4} ({covered} pixels)");
    assert!(score >= 0.95, "silhouette IoU {score}");
    drop(server);
}

#[test]
fn a_file_the_importer_refuses_shows_its_one_line_error_on_the_page() {
    if !should_run("bad_asset") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("bad");
    let bad = out.join("broken.glb");
    std::fs::write(&bad, b"glTF\x02\x00\x00\x00\xff\xff\xff\x7f").unwrap();
    let (code, _, err) = common::run(&["info", &bad.display().to_string()]);
    assert_ne!(code, 0);
    let expected = err.trim().strip_prefix("error: ").unwrap().to_string();
    let server = start_view(&[&bad.display().to_string()]);
    assert!(
        server.stderr.contains(&expected),
        "server said: {}",
        server.stderr
    );
    let page = drive(&server.url, &out, "error");
    let banner = page["final"]["errorBanner"].as_str().unwrap_or_default();
    assert_eq!(banner, expected);
    assert!(!banner.contains('\n'));
}

#[test]
fn a_bvh_is_drawn_as_its_bones() {
    if !should_run("bvh_bones") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("bvh");
    let server = start_view(&["assets/bvh/131_03.bvh"]);
    let page = drive(&server.url, &out, "skeleton");
    assert!(
        page["final"]["error"].is_null(),
        "{}",
        page["final"]["error"]
    );
    let (w, h, mask) = silhouette(&out.join("view_skeleton.png"));
    let drawn = mask.iter().filter(|&&b| b).count();
    eprintln!("bones cover {drawn} of {} pixels", w * h);
    assert!(drawn > 500, "only {drawn} pixels of bones");
}

#[test]
fn a_compressed_clip_is_compared_with_its_source_and_its_error_curve_drawn() {
    if !should_run("compare") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("compare");
    let mcc = out.join("walk.mcc");
    let fox = common::assets().join("gltf/Fox.glb").display().to_string();
    let (code, _, err) = common::run(&[
        "compress",
        &fox,
        "--clip",
        "Walk",
        "--error",
        "0.5",
        "--out",
        &mcc.display().to_string(),
    ]);
    assert_eq!(code, 0, "compress: {err}");
    let (_, info, _) = common::run(&["info", &mcc.display().to_string()]);
    let recorded: f64 = info
        .split("measured max ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no measured max in {info}"));
    let server = start_view(&[
        "assets/gltf/Fox.glb",
        "--compare",
        &mcc.display().to_string(),
    ]);
    let page = drive(&server.url, &out, "compare");
    let cmp = &page["compare"];
    let curve: Vec<f64> = cmp["desc"]["curve_max_cm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let peak = curve.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "error curve: {} points, peak {peak:.5} cm, recorded {recorded:.5} cm",
        curve.len()
    );
    assert!(curve.len() >= 64);
    assert!(
        peak > 0.5 * recorded && peak <= recorded * 1.02,
        "peak {peak} cm vs {recorded} cm"
    );
    assert!(
        cmp["curvePixels"].as_u64().unwrap() > 300,
        "the curve is not drawn"
    );
    let errors: Vec<f64> = cmp["errors"]
        .as_array()
        .expect("joint errors while the compared clip plays")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(errors.len(), 26);
    assert!(
        errors.iter().all(|&e| (0.0..=0.5 * 1.001).contains(&e)),
        "{errors:?}"
    );
    assert!(errors.iter().any(|&e| e > 0.0));
    // The compressed skeleton is `sample` of the .mcc at the same time.
    let t = page["final"]["t"].as_f64().unwrap();
    let sampled = cli_json(&[
        "sample",
        &mcc.display().to_string(),
        "--clip",
        "0",
        "--loop",
        "repeat",
        "--time",
        &t.to_string(),
        "--json",
    ]);
    let mut as_page = page["final"].clone();
    as_page["model"] = cmp["compareModel"].clone();
    let e = pose_error(&as_page, &sampled);
    eprintln!("compressed skeleton vs sample of the .mcc at {t} s: relative {e:.2e}");
    assert!(e < POSE_TOLERANCE, "compressed pose differs by {e}");
}

#[test]
fn a_sprite_sheet_plays_as_a_flipbook_of_the_frames_sample_prints() {
    if !should_run("sprite") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("sprite");
    let sheet = common::assets()
        .join("sprites/countAndColours.json")
        .display()
        .to_string();
    let server = start_view(&[&sheet]);
    let page = drive(&server.url, &out, "sprite");
    let frames = page["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 4);
    let mut last = Value::Null;
    for f in frames {
        let t = f["t"].as_f64().unwrap();
        let printed = cli_json(&[
            "sample",
            &sheet,
            "--tag",
            "PingPong",
            "--loop",
            "repeat",
            "--time",
            &t.to_string(),
            "--json",
        ]);
        let expected = &printed["samples"][0]["frame"];
        assert_eq!(
            f["sprite"]["frame"], expected["index"],
            "at {t} s: {}",
            f["readout"]
        );
        assert_eq!(f["sprite"]["rect"], expected["rect"], "at {t} s");
        last = expected.clone();
    }
    // The canvas shows the last frame's opaque pixels at a whole-pixel scale.
    let rect: Vec<usize> = last["rect"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let atlas = common::assets().join("sprites/countAndColours.png");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(atlas).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let width = info.width as usize;
    let opaque = (rect[1]..rect[1] + rect[3])
        .flat_map(|y| (rect[0]..rect[0] + rect[2]).map(move |x| (x, y)))
        .filter(|&(x, y)| channels < 4 || buf[(y * width + x) * channels + 3] > 127)
        .count();
    let (w, h, shown) = silhouette(&out.join("view_sprite.png"));
    let scale = ((0.9 * w as f64 / rect[2] as f64).min(0.9 * h as f64 / rect[3] as f64)).floor();
    let expected = opaque as f64 * scale * scale;
    let drawn = shown.iter().filter(|&&b| b).count() as f64;
    eprintln!("sprite: {drawn} pixels drawn, {expected} expected ({opaque} opaque × {scale}²)");
    assert!(opaque > 0);
    assert!(
        (drawn - expected).abs() <= 0.05 * expected,
        "{drawn} vs {expected}"
    );
}

#[test]
fn a_point_cache_shows_the_positions_sample_prints() {
    if !should_run("point_cache") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("points");
    let cache = common::assets()
        .join("pointcache/cloth.mdd")
        .display()
        .to_string();
    let server = start_view(&[&cache]);
    let page = drive(&server.url, &out, "points");
    let shown: Vec<f64> = page["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let printed = cli_json(&[
        "sample", &cache, "--loop", "repeat", "--time", "0.5", "--json",
    ]);
    let expected: Vec<f64> = printed["samples"][0]["meshes"][0]["positions"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
        .collect();
    assert_eq!(shown.len(), expected.len());
    let worst = shown
        .iter()
        .zip(&expected)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "positions differ by {worst}");
    let (w, h, mask) = silhouette(&out.join("view_points.png"));
    let drawn = mask.iter().filter(|&&b| b).count();
    eprintln!(
        "point cache: {} points, {drawn} of {} pixels drawn",
        shown.len() / 3,
        w * h
    );
    assert!(drawn > 2000, "only {drawn} pixels drawn");
}

#[test]
fn view_refuses_what_it_cannot_open_with_one_line_and_listens_on_loopback() {
    let (code, _, err) = common::run(&["view", "Cargo.toml", "--port", "0"]);
    assert_eq!(code, 1);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("unsupported file type '.toml'"), "{err}");
    let (code, _, err) = common::run(&["view", "no/such/file.glb", "--port", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("cannot read"), "{err}");
    // Without a browser: the printed address is loopback and serves the description.
    let server = start_view(&["assets/gltf/Fox.glb"]);
    let addr = server
        .url
        .trim_start_matches("http://")
        .trim_end_matches('/');
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    use std::io::{Read, Write};
    s.write_all(b"GET /api/asset HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        .unwrap();
    let mut body = String::new();
    s.read_to_string(&mut body).unwrap();
    assert!(body.starts_with("HTTP/1.1 200"), "{body}");
    assert!(body.contains("\"Fox.glb\""));
}

/// The first layer's state in a `sample --graph --json` output (state, target, progress).
fn sample_state(sample: &Value) -> (String, Option<String>, Option<f64>) {
    let s = &sample["samples"][0]["states"][0];
    (
        s["state"].as_str().unwrap().to_string(),
        s["transition"]["to"].as_str().map(str::to_string),
        s["transition"]["progress"].as_f64(),
    )
}

/// The first layer's state the page shows.
fn page_state(view: &Value) -> (String, Option<String>, Option<f64>) {
    let s = &view["states"][0];
    (
        s["state"].as_str().unwrap().to_string(),
        s["to"].as_str().map(str::to_string),
        s["progress"].as_f64(),
    )
}

/// The page's state and pose at its time against `sample --graph … --inputs inputs`.
fn check_against_sample(view: &Value, inputs: &Path, what: &str) {
    let fox = common::assets().join("gltf/Fox.glb").display().to_string();
    let graph = common::assets()
        .join("graphs/fox_locomotion.toml")
        .display()
        .to_string();
    let t = view["t"].as_f64().unwrap();
    let sample = cli_json(&[
        "sample",
        &fox,
        "--graph",
        &graph,
        "--inputs",
        &inputs.display().to_string(),
        "--time",
        &t.to_string(),
        "--json",
    ]);
    let (page, cli) = (page_state(view), sample_state(&sample));
    assert_eq!((&page.0, &page.1), (&cli.0, &cli.1), "{what} at {t} s");
    if let (Some(a), Some(b)) = (page.2, cli.2) {
        assert!(
            (a - b).abs() < 1e-5,
            "{what}: progress {a} on the page, {b} from sample"
        );
    }
    let e = pose_error(view, &sample);
    eprintln!("{what} at {t} s: {page:?}; page vs sample --graph, relative {e:.2e}");
    assert!(e < POSE_TOLERANCE, "{what}: pose differs by {e}");
}

#[test]
fn a_graph_drives_the_page_its_controls_change_the_state_as_sample_says() {
    if !should_run("graph") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("graph");
    let server = start_view(&[
        "assets/gltf/Fox.glb",
        "--graph",
        "assets/graphs/fox_locomotion.toml",
    ]);
    let page = drive(&server.url, &out, "graph");
    let start = &page["start"];
    assert!(start["error"].is_null(), "{}", start["error"]);
    assert_eq!(page_state(start), ("Idle".into(), None, None));

    // speed 2 at 1.0 s, the page paused: Idle → Move over 0.3 s, then Move; the states and
    // poses of `sample` under the same change written as an inputs file by hand.
    let inputs = out.join("speed.inputs.toml");
    std::fs::write(&inputs, "[[input]]\ntime = 1.0\nspeed = 2.0\n").unwrap();
    let transition = &page["transition"];
    assert_eq!(transition["t"].as_f64(), Some(1.15));
    let (_, to, progress) = page_state(transition);
    assert_eq!(to.as_deref(), Some("Move"));
    assert!((progress.unwrap() - 0.5).abs() < 1e-5, "{progress:?}");
    let text = transition["states"][0]["text"].as_str().unwrap();
    assert_eq!(text, "base: Idle → Move 50 %");
    check_against_sample(transition, &inputs, "transition");
    let moved = &page["moved"];
    assert_eq!(page_state(moved), ("Move".into(), None, None));
    check_against_sample(moved, &inputs, "moved");
    assert!(
        pose_error(
            moved,
            &cli_json(&[
                "sample",
                &common::assets().join("gltf/Fox.glb").display().to_string(),
                "--graph",
                &common::assets()
                    .join("graphs/fox_locomotion.toml")
                    .display()
                    .to_string(),
                "--time",
                "2",
                "--json",
            ])
        ) > 1e-3,
        "speed did not change the pose"
    );

    // Fired while playing: the page's recorded inputs reproduce it under `sample`.
    let live = &page["live"];
    let recorded = live["inputsToml"].as_str().unwrap();
    assert!(
        recorded.starts_with("[[input]]\ntime = 1.0\nspeed = 2.0\n\n[[input]]\ntime = "),
        "{recorded}"
    );
    assert!(recorded.ends_with("look = true\n\n"), "{recorded}");
    let (state, to, _) = page_state(live);
    assert!(
        state == "Look" || to.as_deref() == Some("Look"),
        "{state} → {to:?}"
    );
    let replay = out.join("recorded.inputs.toml");
    std::fs::write(&replay, recorded).unwrap();
    check_against_sample(live, &replay, "live");
}

#[test]
fn sync_markers_on_the_timeline_are_where_the_core_keeps_them() {
    if !should_run("sync_markers") {
        return;
    }
    let _browser = one_browser();
    let out = scratch("markers");
    let server = start_view(&[
        "assets/gltf/Fox.glb",
        "--marker",
        "Run:right@0.6",
        "--marker",
        "Run:left@0.05",
        "--event",
        "step@0.2",
    ]);
    let page = drive(&server.url, &out, "markers");
    // The core's markers of Run, as the animator holds them.
    let fox = marionette_gltf::load(common::assets().join("gltf/Fox.glb")).unwrap();
    let mut rig = marionette_core::Rig::new(std::sync::Arc::new(fox.model)).unwrap();
    rig.set_markers(2, &[("right", 0.6), ("left", 0.05)])
        .unwrap();
    let duration = f64::from(rig.clip_duration(2));
    let set = rig.markers(2).unwrap();
    let core: Vec<(String, f64)> = (0..set.len())
        .map(|k| (set.name(k).to_string(), set.time_secs(k)))
        .collect();
    assert_eq!(core.len(), 2);
    for (view, reversed) in [(&page["forward"], false), (&page["reversed"], true)] {
        assert!(view["error"].is_null(), "{}", view["error"]);
        let cycle = view["cycle"].as_f64().unwrap();
        assert!((cycle - duration).abs() < 1e-9);
        let shown = view["syncMarkers"].as_array().unwrap();
        assert_eq!(shown.len(), core.len(), "{shown:?}");
        for (m, (name, local)) in shown.iter().zip(&core) {
            // Rate 1 from 0: a marker at local time l sits at l, reversed at d − l.
            let global = if reversed { duration - local } else { *local };
            assert_eq!(m["name"].as_str(), Some(name.as_str()));
            assert!((m["local_time"].as_f64().unwrap() - local).abs() < 1e-12);
            let at = m["global_time"].as_f64().unwrap();
            // Reversed, the page subtracts from the clip's duration as the description
            // prints it (an f32's shortest digits, within 1e-7 s of the core's).
            assert!(
                (at - global).abs() < 1e-6,
                "{name}: {at} s, core {global} s"
            );
            // Where it is drawn: the style's left, as the browser keeps it (6 digits).
            let left = m["left_percent"].as_f64().unwrap();
            assert!(
                (left - 100.0 * global / cycle).abs() < 1e-3,
                "{name}: {left} %"
            );
        }
        assert_eq!(view["markers"].as_array().unwrap().len(), 1, "the event");
    }
}

#[test]
fn a_bad_graph_or_marker_is_one_line_at_start_and_on_the_page() {
    let out = scratch("bad-graph");
    let graph = out.join("bad.toml");
    std::fs::write(
        &graph,
        "[[layer]]\nname = \"base\"\nentry = \"Idle\"\n\n[[layer.state]]\nname = \"Idle\"\nmotion = \"Sit\"\n",
    )
    .unwrap();
    let server = start_view(&[
        "assets/gltf/Fox.glb",
        "--graph",
        &graph.display().to_string(),
    ]);
    let line = server.stderr.trim().to_string();
    assert!(
        line.starts_with("error: ") && line.ends_with(" (the page shows it)"),
        "{line}"
    );
    assert!(line.contains("bad.toml:7"), "{line}");
    let marker = start_view(&["assets/gltf/Fox.glb", "--marker", "Walk:left@0.9"]);
    let m = marker.stderr.trim();
    assert!(m.contains("--marker: clip 'Walk': "), "{m}");
    assert!(
        m.contains("marker 'left' at 0.9 s is outside [0, 0.708"),
        "{m}"
    );
    drop(marker);
    let fox = common::assets().join("gltf/Fox.glb").display().to_string();
    let (code, _, err) = common::run(&["view", &fox, "--marker", "Walk@0.1"]);
    assert_eq!(code, 1);
    assert!(err.contains("expected CLIP:NAME@SECONDS"), "{err}");
    let graph_file = common::assets().join("graphs/fox_locomotion.toml");
    let (code, _, err) = common::run(&[
        "view",
        &fox,
        "--graph",
        &graph_file.display().to_string(),
        "--compare",
        "walk.mcc",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot be used with"), "{err}");
    if !should_run("bad_graph") {
        return;
    }
    let _browser = one_browser();
    let page = drive(&server.url, &out, "error");
    let banner = page["final"]["errorBanner"].as_str().unwrap_or_default();
    let expected = line
        .strip_prefix("error: ")
        .and_then(|l| l.strip_suffix(" (the page shows it)"))
        .unwrap();
    assert_eq!(banner, expected);
}
