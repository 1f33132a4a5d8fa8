//! `.mcc` compressed-clip files: `compress --out` writes them, `info` and `sample` read them
//! like any other file, within the compressor's error bound of the original.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::assets;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("marionette-mcc-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn marionette(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_marionette"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// World position of every named node at each time: `times × (name → position)`.
fn world_positions(file: &Path, clip: &str, times: &[f32]) -> Vec<HashMap<String, [f64; 3]>> {
    let mut args = vec![
        "sample".to_string(),
        s(file).to_string(),
        "--clip".into(),
        clip.into(),
        "--json".into(),
    ];
    for t in times {
        args.push(format!("--time={t}"));
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, out, err) = marionette(&args);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|sample| {
            sample["nodes"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|n| {
                    let name = n["name"].as_str()?.to_string();
                    let w = n["world"].as_array().unwrap();
                    let c = |i: usize| w[i].as_f64().unwrap();
                    Some((name, [c(12), c(13), c(14)]))
                })
                .collect()
        })
        .collect()
}

fn compress_to(source: &Path, clip: &str, extra: &[&str], out: &Path) {
    let mut args = vec!["compress", s(source), "--clip", clip, "--out", s(out)];
    args.extend_from_slice(extra);
    let (code, _, err) = marionette(&args);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.is_file());
}

/// Compares `sample --json` on the original and the `.mcc` at `times`: the largest joint
/// world-position difference, in centimetres, and the number of joints compared per time.
/// With `bound_cm`, every joint at every time must be within it.
fn compare(
    source: &Path,
    mcc: &Path,
    clip: &str,
    units_per_cm: f64,
    times: &[f32],
    bound_cm: Option<f64>,
) -> (f64, usize) {
    let raw = world_positions(source, clip, times);
    let packed = world_positions(mcc, clip, times);
    assert_eq!(raw.len(), times.len());
    let mut worst = 0.0f64;
    let mut compared = usize::MAX;
    for (k, (a, b)) in raw.iter().zip(&packed).enumerate() {
        let mut n = 0;
        for (name, pa) in a {
            let Some(pb) = b.get(name) else { continue };
            n += 1;
            let d = (0..3).map(|i| (pa[i] - pb[i]).powi(2)).sum::<f64>().sqrt();
            let cm = d / units_per_cm;
            if let Some(bound) = bound_cm {
                assert!(
                    cm <= bound,
                    "{} '{name}' at t = {}: {cm} cm apart (bound {bound} cm)",
                    source.display(),
                    times[k]
                );
            }
            worst = worst.max(cm);
        }
        compared = compared.min(n);
    }
    (worst, compared)
}

/// The compressor's error bound, with room for `f32` rounding of world positions.
const BOUND_CM: f64 = 0.01 + 1e-4;

/// The `.mcc`'s grid: (sample rate Hz, sample count), from `info --json`.
fn grid(mcc: &Path) -> (f64, u64) {
    let (code, out, err) = marionette(&["info", s(mcc), "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let c = &v["compressed"]["clips"][0];
    (
        c["sample_rate_hz"].as_f64().unwrap(),
        c["samples"].as_u64().unwrap(),
    )
}

/// Between grid samples the bound holds to the `f32` noise of evaluating Fox (a lossless
/// encoding errs by up to ~0.005 cm there: see `compress_any_time.rs`).
const RUN_OFF_GRID_BOUND_CM: f64 = 0.015;

/// Times on and off the sample grid, and past both ends (clamped).
const BVH_TIMES: [f32; 9] = [0.0, 0.004, 0.5, 1.2345, 3.333, 5.01, 7.777, 9.17, 20.0];
const RUN_TIMES: [f32; 8] = [0.0, 0.05, 0.1234, 0.4, 0.61, 0.9, 1.15, -1.0];
const WALK_TIMES: [f32; 7] = [0.0, 0.03, 0.1111, 0.3, 0.456, 0.7, 0.7083];

#[test]
fn bvh_take_round_trips_within_the_error_bound() {
    let dir = temp_dir("bvh");
    let mcc = dir.join("131_03.mcc");
    let bvh = assets().join("bvh/131_03.bvh");
    compress_to(&bvh, "131_03", &["--units-per-cm", "0.177165"], &mcc);
    // BVH keys are the grid samples: the bound holds at any time.
    let (worst, joints) = compare(&bvh, &mcc, "131_03", 0.177165, &BVH_TIMES, Some(BOUND_CM));
    eprintln!("131_03: max joint world-position difference {worst:.6} cm over {joints} joints");
    assert_eq!(joints, 38);

    let (code, out, err) = marionette(&["info", s(&mcc)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("marionette compressed clip"), "{out}");
    assert!(out.contains("joints: 38"), "{out}");
    assert!(out.contains("clip 0: 131_03"), "{out}");
    assert!(out.contains("compressed from BVH"), "{out}");
    let (code, out, err) = marionette(&["info", s(&mcc), "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["joints"], 38);
    assert_eq!(v["clips"][0]["name"], "131_03");
    assert_eq!(v["clips"][0]["samples"], 1102);
    let c = &v["compressed"]["clips"][0];
    assert!(c["ratio"].as_f64().unwrap() > 5.0, "{c}");
    assert!(c["max_error_cm"].as_f64().unwrap() <= 0.01, "{c}");
    assert!(c["ratio_vs_source"].as_f64().unwrap() > 1.0, "{c}");
    let c = &v["compressed"];
    assert_eq!(c["container_version"], 2);
    assert_eq!(c["error_bound_cm"].as_f64().unwrap() as f32, 0.01);
    assert!(
        c["file_bytes"].as_u64().unwrap() == std::fs::metadata(&mcc).unwrap().len(),
        "{c}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gltf_clips_round_trip_within_the_error_bound() {
    let dir = temp_dir("fox");
    let fox = assets().join("gltf/Fox.glb");

    // Run's keys are 24 Hz with one 0.2 s gap, so no frame rate is detected: the compressor
    // samples it on a grid that holds every key (120 Hz, doubled while resampling alone uses
    // over a quarter of the bound), so the bound holds between grid samples too.
    let run = dir.join("fox-run.mcc");
    compress_to(&fox, "Run", &[], &run);
    let (rate, samples) = grid(&run);
    // 120 Hz, doubled where resampling alone would use over a quarter of the bound.
    let multiple = rate / 120.0;
    assert!(
        (multiple - multiple.round()).abs() < 1e-6 && multiple.round().log2().fract() == 0.0,
        "{rate} Hz is not 120 Hz × 2^k"
    );
    assert_eq!(
        samples as f64,
        (1.1583333 * rate).round() + 1.0,
        "{samples} samples at {rate} Hz"
    );
    let on_grid: Vec<f32> = [0u64, 1, 2, 7, 13, 20, 28, 34]
        .iter()
        .map(|&k| (k as f64 / rate) as f32)
        .collect();
    let (worst, joints) = compare(&fox, &run, "Run", 0.01, &on_grid, Some(BOUND_CM));
    eprintln!("Fox Run at grid samples: max joint world-position difference {worst:.6} cm over {joints} joints");
    assert!(joints >= 24, "{joints}");
    let (off, _) = compare(
        &fox,
        &run,
        "Run",
        0.01,
        &RUN_TIMES,
        Some(RUN_OFF_GRID_BOUND_CM),
    );
    eprintln!("Fox Run between grid samples: max difference {off:.4} cm");

    // Walk's keys are on a 24 Hz grid: the grid is the keys, and the bound holds anywhere.
    let walk = dir.join("fox-walk.mcc");
    compress_to(&fox, "Walk", &[], &walk);
    let (worst, _) = compare(&fox, &walk, "Walk", 0.01, &WALK_TIMES, Some(BOUND_CM));
    eprintln!("Fox Walk at any time: max joint world-position difference {worst:.6} cm");

    let (code, out, err) = marionette(&["info", s(&run)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("clip 0: Run"), "{out}");
    assert!(out.contains("compressed from glTF 2.0"), "{out}");
    // The clip is found by name and by index.
    let (code, _, err) = marionette(&["sample", s(&run), "--clip", "0", "--time", "0.3"]);
    assert_eq!(code, Some(0), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn assert_one_line_error(args: &[&str], needle: &str) {
    let (code, out, err) = marionette(args);
    assert_eq!(code, Some(1), "{args:?}: {out}{err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn truncated_or_corrupted_files_give_one_line_errors() {
    let dir = temp_dir("bad");
    let mcc = dir.join("walk.mcc");
    let (code, _, err) = marionette(&[
        "compress",
        s(&assets().join("gltf/Fox.glb")),
        "--clip",
        "Walk",
        "--out",
        s(&mcc),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let bytes = std::fs::read(&mcc).unwrap();
    let cut = dir.join("cut.mcc");
    for len in [0, 3, 15, 40, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let needle = if len < 16 {
            "truncated"
        } else {
            "the file has"
        };
        assert_one_line_error(&["info", s(&cut)], needle);
        assert_one_line_error(&["sample", s(&cut), "--time", "0"], needle);
    }
    let flipped = dir.join("flipped.mcc");
    let mut bad = bytes.clone();
    bad[bytes.len() / 3] ^= 0x10;
    std::fs::write(&flipped, &bad).unwrap();
    assert_one_line_error(&["info", s(&flipped)], "corrupted");
    let other = dir.join("not-mcc.mcc");
    std::fs::write(&other, b"glTF....................").unwrap();
    assert_one_line_error(&["info", s(&other)], "not a .mcc file");
    let _ = std::fs::remove_dir_all(&dir);
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn folder_mode_recurses_into_subfolders_and_mirrors_them_in_out() {
    let dir = temp_dir("folder");
    let src = dir.join("src");
    copy_dir(
        &assets().join("gltf/AnimatedCube"),
        &src.join("nested/AnimatedCube"),
    );
    std::fs::copy(
        assets().join("gltf/BoxAnimated.glb"),
        src.join("BoxAnimated.glb"),
    )
    .unwrap();
    let out = dir.join("out");
    let (code, stdout, err) = marionette(&["compress", s(&src), "--out", s(&out), "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let files: Vec<String> = stdout
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["file"].as_str().unwrap().to_string()
        })
        .collect();
    assert_eq!(files.len(), 2, "{stdout}");
    assert!(
        files.iter().any(|f| f.ends_with("AnimatedCube.gltf")),
        "{files:?}"
    );
    for f in ["BoxAnimated.mcc", "nested/AnimatedCube/AnimatedCube.mcc"] {
        let path = out.join(f);
        let (code, info, err) = marionette(&["info", s(&path)]);
        assert_eq!(code, Some(0), "{f}: {err}");
        assert!(info.contains("compressed from glTF 2.0"), "{info}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
