//! An independent check of `marionette compress`: the source and its `.mcc` are sampled
//! through `marionette sample` at 66 times (between frames included) and compared by ACL's
//! virtual vertices (3 cm along each joint's x, y and z axes of its world matrix) — no
//! library call of the compressor is trusted. Also: the ratios on the BVH takes with the
//! units found by default, and no bundled clip larger than its source's keys.

use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

mod common;
use common::{assets, run};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("marionette-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every clip's `compress --json` object.
fn compress_json(args: &[&str]) -> Vec<Value> {
    let mut all = vec!["compress", "--json"];
    all.extend_from_slice(args);
    let (code, out, err) = run(&all);
    assert_eq!(code, 0, "{err}");
    out.lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// World matrices (column-major) by node name at each time, and the clip's duration.
fn world(file: &Path, clip: &str, times: &[f32]) -> (Vec<HashMap<String, [f64; 16]>>, f64) {
    let mut args = vec![
        "sample".to_string(),
        s(file).to_string(),
        "--clip".into(),
        clip.into(),
        "--json".into(),
    ];
    args.extend(times.iter().map(|t| format!("--time={t}")));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let samples = v["samples"]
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
                    let mut m = [0.0f64; 16];
                    for (o, x) in m.iter_mut().zip(w) {
                        *o = x.as_f64().unwrap();
                    }
                    Some((name, m))
                })
                .collect()
        })
        .collect();
    (samples, v["clip"]["duration"].as_f64().unwrap())
}

/// Largest virtual-vertex distance between two world matrices, asset units.
fn vertex_distance(a: &[f64; 16], b: &[f64; 16], shell_units: f64) -> f64 {
    (0..3)
        .map(|axis| {
            (0..3)
                .map(|r| {
                    let pa = a[12 + r] + a[4 * axis + r] * shell_units;
                    let pb = b[12 + r] + b[4 * axis + r] * shell_units;
                    (pa - pb).powi(2)
                })
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// Compresses `clip` of `source` into an `.mcc`, samples both at 66 times and returns
/// (largest vertex error in cm, joints compared per time, the `compress --json` object).
fn check(source: &Path, clip: &str, dir: &Path) -> (f64, usize, Value) {
    let mcc = dir.join(format!(
        "{}-{}.mcc",
        source.file_stem().unwrap().to_str().unwrap(),
        clip
    ));
    let report = compress_json(&[s(source), "--clip", clip, "--out", s(&mcc)]);
    assert_eq!(report.len(), 1);
    let report = report[0].clone();
    let units_per_cm = report["units_per_cm"].as_f64().unwrap();
    let (_, duration) = world(source, clip, &[0.0]);
    // 64 times off any frame grid (a 0.37 phase), plus both ends.
    let mut times: Vec<f32> = (0..64)
        .map(|k| (duration * (k as f64 + 0.37) / 64.0) as f32)
        .collect();
    times.extend([0.0, duration as f32]);
    let (raw, _) = world(source, clip, &times);
    let (packed, _) = world(&mcc, "0", &times);
    let shell_units = 3.0 * units_per_cm;
    let mut worst = 0.0f64;
    let mut compared = usize::MAX;
    for (a, b) in raw.iter().zip(&packed) {
        let mut n = 0;
        for (name, ma) in a {
            let Some(mb) = b.get(name) else { continue };
            n += 1;
            worst = worst.max(vertex_distance(ma, mb, shell_units) / units_per_cm);
        }
        compared = compared.min(n);
    }
    (worst, compared, report)
}

/// The threshold, plus `f32` noise of two independent world-matrix evaluations of
/// 100-unit coordinates (≈ 1e-5 units) and of times between the compressor's evaluation
/// times (it checks every frame and a quarter, half and three quarters between frames).
const BVH_BOUND_CM: f64 = 0.01 * 1.01 + 1e-4;
/// Fox is in centimetre-sized coordinates declared as metres: `f32` noise is ~0.005 cm
/// there between grid samples (a lossless encoding errs by that much: see
/// `compress_any_time.rs`).
const FOX_BOUND_CM: f64 = 0.015;

#[test]
fn bvh_takes_and_fox_run_match_their_sources_through_the_cli() {
    let dir = temp_dir("compress-independent");
    let bvh = assets().join("bvh");
    // (file, the ratio each must reach with the units found by default: 1.25 × ACL 2.1's
    // 16.97, 16.81, 15.77 and 30.53 at its default settings).
    let takes = [
        ("131_01.bvh", 21.2),
        ("131_03.bvh", 21.0),
        ("01_01.bvh", 19.7),
        ("pirouette.bvh", 38.2),
    ];
    for (file, goal) in takes {
        let (worst, compared, report) = check(&bvh.join(file), "0", &dir);
        eprintln!(
            "{file}: {compared} joints × 66 times, max {worst:.5} cm through the CLI; ratio {:.2}, report max {:.5} cm",
            report["ratio"], report["max_error_cm"]
        );
        assert!(compared >= 30, "{file}: {compared} joints");
        assert!(worst <= BVH_BOUND_CM, "{file}: {worst} cm");
        assert!(worst > 0.0, "{file}: lossy keys give some error");
        assert!(report["max_error_cm"].as_f64().unwrap() <= 0.01, "{report}");
        assert!(
            report["ratio"].as_f64().unwrap() >= goal,
            "{file}: {report}"
        );
    }
    let (worst, compared, report) = check(&assets().join("gltf/Fox.glb"), "Run", &dir);
    eprintln!("Fox Run: {compared} joints, max {worst:.5} cm; {report}");
    assert!(compared >= 20);
    assert!(worst <= FOX_BOUND_CM, "Fox Run: {worst} cm");
    std::fs::remove_dir_all(&dir).ok();
}

/// Bytes a clip may exceed its source's key data by: the 56-byte header, the name and the
/// track table of clips with only a handful of keys (the smallest bundled clips have 60 to
/// 260 bytes of keys).
const HEADER_ALLOWANCE: u64 = 256;

#[test]
fn no_bundled_clip_is_larger_than_its_source_keys() {
    let rows = compress_json(&[s(&assets().join("gltf")), s(&assets().join("bvh"))]);
    assert!(rows.len() >= 40, "{} clips", rows.len());
    for r in &rows {
        let bytes = r["compressed_bytes"].as_u64().unwrap();
        let source = r["source_key_bytes"].as_u64().unwrap();
        assert!(bytes <= source + HEADER_ALLOWANCE, "{r}");
        let ratio = r["ratio_vs_source"].as_f64().unwrap();
        assert!((ratio - source as f64 / bytes as f64).abs() < 1e-9, "{r}");
        assert!(r["max_error_cm"].as_f64().unwrap() <= 0.01, "{r}");
        assert!(r["units"].is_string(), "{r}");
        // Clips with more key data than the allowance are never larger than it.
        if source >= 4 * HEADER_ALLOWANCE {
            assert!(bytes <= source, "{r}");
        }
    }
}
