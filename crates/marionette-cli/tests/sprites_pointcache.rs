//! `marionette info` / `sample` on sprite sheets and point caches, `bake-cache` and `stats`.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_marionette"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(args: &[&str]) -> Value {
    let (ok, out, err) = run(args);
    assert!(ok, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"))
}

fn frames_of(v: &Value) -> Vec<usize> {
    v["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["frame"]["index"].as_u64().unwrap() as usize)
        .collect()
}

#[test]
fn sprite_sample_pingpong_repeat_reverse_and_once() {
    let path = "assets/sprites/countAndColours.json";
    let raw: Value =
        serde_json::from_str(&std::fs::read_to_string(root().join(path)).unwrap()).unwrap();
    let dur = |f: usize| raw["frames"][f]["duration"].as_f64().unwrap() / 1000.0;
    // Ping-pong 15..18 without repeated ends, two loops, sampled mid-frame.
    let seq = [15usize, 16, 17, 18, 17, 16];
    let mut times = Vec::new();
    let mut expected = Vec::new();
    let mut t = 0.0;
    for _ in 0..2 {
        for &f in &seq {
            times.push(t + dur(f) / 2.0);
            expected.push(f);
            t += dur(f);
        }
    }
    let mut args: Vec<String> = vec![
        "sample".into(),
        path.into(),
        "--tag".into(),
        "PingPong".into(),
        "--loop".into(),
        "repeat".into(),
        "--json".into(),
    ];
    for t in &times {
        args.push("--time".into());
        args.push(t.to_string());
    }
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let v = json(&a);
    assert_eq!(frames_of(&v), expected);
    let s0 = &v["samples"][0];
    assert_eq!(s0["time"].as_f64().unwrap(), times[0]);
    assert_eq!(s0["frame"]["name"], "countAndColours 15.aseprite");
    let rect: Vec<u64> = s0["frame"]["rect"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    let r = &raw["frames"][15]["frame"];
    assert_eq!(
        rect,
        [&r["x"], &r["y"], &r["w"], &r["h"]].map(|x| x.as_u64().unwrap())
    );
    // Rate −1 plays the unrolled loop backwards: starts on its last step (16).
    let mut rev = a.clone();
    rev.extend(["--rate", "-1"]);
    let total: f64 = seq.iter().map(|&f| dur(f)).sum();
    let back: Vec<usize> = frames_of(&json(&rev));
    let expected_back: Vec<usize> = times
        .iter()
        .map(|&t| {
            // Local time of a reversed repeating playback.
            let local = total - (t % total);
            let mut acc = 0.0;
            for &f in &seq {
                if local < acc + dur(f) {
                    return f;
                }
                acc += dur(f);
            }
            *seq.last().unwrap()
        })
        .collect();
    assert_eq!(back, expected_back);
    // Once (the default) holds the last frame of the sequence.
    let v = json(&[
        "sample", path, "--tag", "PingPong", "--time", "100", "--json",
    ]);
    assert_eq!(frames_of(&v), [16]);
}

#[test]
fn sprite_sample_hash_layout_indexes_in_file_order() {
    let v = json(&[
        "sample",
        "assets/sprites/man.json",
        "--tag",
        "WalkLeft",
        "--loop",
        "repeat",
        "--time",
        "0",
        "--time",
        "0.1",
        "--time",
        "0.2",
        "--time",
        "0.35",
        "--json",
    ]);
    assert_eq!(frames_of(&v), [10, 11, 10, 11]);
    assert_eq!(v["samples"][1]["frame"]["name"], "man 11.aseprite");
    assert_eq!(v["samples"][1]["frame"]["rect"][0], 176);
    // Without a tag: every frame in file order (12 × 100 ms).
    let v = json(&[
        "sample",
        "assets/sprites/man.json",
        "--time",
        "0.95",
        "--json",
    ]);
    assert_eq!(frames_of(&v), [9]);
}

#[test]
fn sprite_errors_are_clear() {
    let (ok, _, err) = run(&[
        "sample",
        "assets/sprites/beetle.json",
        "--tag",
        "Run",
        "--time",
        "0",
    ]);
    assert!(!ok);
    assert!(
        err.contains("no tag 'Run' (tags: Loop, Animation 2)"),
        "{err}"
    );
    let (ok, _, err) = run(&["info", "assets/sprites/missing.json"]);
    assert!(!ok);
    assert!(err.contains("missing.json: cannot read"), "{err}");
    let info = json(&["info", "assets/sprites/beetle.json", "--json"]);
    assert_eq!(info["tags"][0]["sequence"], serde_json::json!([0, 1, 2, 1]));
    assert_eq!(info["image_size"], serde_json::json!([128, 128]));
}

fn be_f32(b: &[u8], o: usize) -> f32 {
    f32::from_be_bytes(b[o..o + 4].try_into().unwrap())
}

#[test]
fn mdd_info_and_sample() {
    let info = json(&["info", "assets/pointcache/cloth.mdd", "--json"]);
    assert_eq!(info["vertices"], 2500);
    assert_eq!(info["frames"], 41);
    assert_eq!(info["warnings"].as_array().unwrap().len(), 1);
    let bytes = std::fs::read(root().join("assets/pointcache/cloth.mdd")).unwrap();
    let t20 = be_f32(&bytes, 8 + 4 * 20);
    let v = json(&[
        "sample",
        "assets/pointcache/cloth.mdd",
        "--time",
        &t20.to_string(),
        "--json",
    ]);
    let p = v["samples"][0]["meshes"][0]["positions"]
        .as_array()
        .unwrap();
    assert_eq!(p.len(), 2500);
    for vert in [0usize, 777, 2499] {
        let o = 8 + 41 * 4 + (20 * 2500 + vert) * 12;
        let got: Vec<f32> = p[vert]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() as f32)
            .collect();
        let want: Vec<f32> = (0..3).map(|c| be_f32(&bytes, o + 4 * c)).collect();
        assert_eq!(got, want, "vertex {vert}");
    }
}

/// All mesh positions of a glTF sample, concatenated in the file's instance/primitive order.
fn gltf_positions(file: &str, clip: &str, t: f32) -> Vec<[f32; 3]> {
    let v = json(&[
        "sample",
        file,
        "--clip",
        clip,
        "--time",
        &t.to_string(),
        "--json",
    ]);
    v["samples"][0]["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|m| m["positions"].as_array().unwrap().clone())
        .map(|p| {
            let a = p.as_array().unwrap();
            [0, 1, 2].map(|i| a[i].as_f64().unwrap() as f32)
        })
        .collect()
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn bake_cache_reproduces_skinned_and_morphed_positions() {
    for (file, fps) in [
        ("assets/gltf/CesiumMan.glb", 30.0f32),
        ("assets/gltf/AnimatedMorphCube.glb", 24.0),
    ] {
        let out = std::env::temp_dir().join(format!(
            "marionette-bake-{}-{}.pc2",
            std::process::id(),
            Path::new(file).file_stem().unwrap().to_string_lossy()
        ));
        let out_s = out.to_string_lossy().into_owned();
        let report = json(&[
            "bake-cache",
            file,
            "--clip",
            "0",
            "--fps",
            &fps.to_string(),
            "--out",
            &out_s,
            "--json",
        ]);
        assert_eq!(
            report["max_error_at_frames"].as_f64().unwrap(),
            0.0,
            "{file}"
        );
        let between = report["max_error_between_frames"].as_f64().unwrap() as f32;
        let pc2 = marionette_pointcache::load_pc2(&out).unwrap();
        let cache = pc2.to_cache(fps).unwrap();
        assert_eq!(
            report["frames"].as_u64().unwrap() as usize,
            cache.frame_count()
        );
        // Exact at baked frames (through the file and the CLI's own sampler).
        let n = cache.frame_count();
        for k in [0, 1, n / 2, n - 2] {
            let t = k as f32 / fps;
            let truth = gltf_positions(file, "0", t);
            assert_eq!(truth.len(), cache.vertex_count(), "{file}");
            let v = json(&[
                "sample",
                &out_s,
                "--fps",
                &fps.to_string(),
                "--time",
                &t.to_string(),
                "--json",
            ]);
            let played = v["samples"][0]["meshes"][0]["positions"]
                .as_array()
                .unwrap();
            for (i, (a, p)) in truth.iter().zip(played).enumerate() {
                let p = p.as_array().unwrap();
                let b = [0, 1, 2].map(|c| p[c].as_f64().unwrap() as f32);
                assert_eq!(*a, b, "{file} frame {k} vertex {i}");
            }
            // Between frames: within the measured interpolation error.
            let tm = (k as f32 + 0.5) / fps;
            let truth = gltf_positions(file, "0", tm);
            let mut out_v = vec![marionette_core::glam::Vec3::ZERO; cache.vertex_count()];
            cache.sample_local(f64::from(tm), &mut out_v).unwrap();
            let worst = truth
                .iter()
                .zip(&out_v)
                .map(|(a, b)| dist(*a, b.to_array()))
                .fold(0.0, f32::max);
            assert!(
                worst <= between * 1.001 + 1e-6,
                "{file} {tm}: {worst} > {between}"
            );
        }
        let _ = std::fs::remove_file(&out);
    }
}

#[test]
fn stats_reports_three_representations() {
    let v = json(&["stats", "assets/gltf/CesiumMan.glb", "--json"]);
    let s = &v[0];
    assert_eq!(s["vertices"], 3273);
    assert_eq!(s["skinned_joints"], 19);
    let reps = s["representations"].as_array().unwrap();
    let per_vertex = &reps[0];
    assert!(per_vertex["max_error"].as_f64().unwrap() > 0.0);
    let skel = reps.iter().find(|r| r["name"] == "skeletal keys").unwrap();
    assert!(
        per_vertex["bytes_per_second"].as_f64().unwrap()
            > 10.0 * skel["bytes_per_second"].as_f64().unwrap()
    );
    let v = json(&["stats", "assets/gltf/AnimatedMorphCube.glb", "--json"]);
    assert!(v[0]["representations"]
        .as_array()
        .unwrap()
        .iter()
        .any(|r| r["name"] == "morph weights"));
    let (ok, _, err) = run(&["stats", "assets/gltf/CesiumMan.glb", "--clip", "nope"]);
    assert!(!ok && err.contains("no clip 'nope'"), "{err}");
}
