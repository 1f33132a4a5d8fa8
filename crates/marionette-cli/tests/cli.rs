//! The `marionette` binary end to end: JSON shapes, agreement with three.js through the
//! CLI, and one-line errors with exit status 1.

use serde_json::Value;
mod common;
use common::{assets, run};

fn asset(name: &str) -> String {
    assets().join("gltf").join(name).display().to_string()
}

#[test]
fn info_json_lists_clips() {
    let (code, out, err) = run(&["info", &asset("Fox.glb"), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let names: Vec<&str> = v["clips"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["Survey", "Walk", "Run"]);
    assert!((v["clips"][1]["duration"].as_f64().unwrap() - 0.7083).abs() < 1e-3);
    assert_eq!(v["skins"][0]["joints"], 24);
    assert_eq!(v["meshes"][0]["vertices"], 1728);
}

/// `sample --json` on Fox Walk at a reference time agrees with three.js within 1e-5 of the
/// bounding-box diagonal, for world matrices and skinned positions.
#[test]
fn sample_json_matches_three_reference() {
    let reference: Value = serde_json::from_str(
        &std::fs::read_to_string(assets().join("reference/three/gltf/Fox.glb.json")).unwrap(),
    )
    .unwrap();
    let clip = &reference["clips"][1];
    assert_eq!(clip["name"], "Walk");
    let bbox = reference["bbox_diagonal"].as_f64().unwrap();
    let sample = &clip["samples"][3];
    let t = sample["t"].as_f64().unwrap();
    let (code, out, err) = run(&[
        "sample",
        &asset("Fox.glb"),
        "--clip",
        "Walk",
        "--time",
        &t.to_string(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["clip"]["index"], 1);
    assert_eq!(v["clip"]["name"], "Walk");
    let s = &v["samples"][0];
    assert_eq!(s["time"].as_f64().unwrap(), t);
    for node in s["nodes"].as_array().unwrap() {
        let i = node["index"].as_u64().unwrap() as usize;
        let ours = node["world"].as_array().unwrap();
        assert_eq!(ours.len(), 16);
        for c in 12..15 {
            let d =
                (ours[c].as_f64().unwrap() - sample["node_world"][i][c].as_f64().unwrap()).abs();
            assert!(d <= 1e-5 * bbox, "node {i} component {c}: {d}");
        }
        assert_eq!(node["translation"].as_array().unwrap().len(), 3);
        assert_eq!(node["rotation"].as_array().unwrap().len(), 4);
        assert_eq!(node["scale"].as_array().unwrap().len(), 3);
    }
    let mesh = &s["meshes"][0];
    assert_eq!(mesh["primitive"], 0);
    let positions = mesh["positions"].as_array().unwrap();
    assert_eq!(positions.len(), 1728);
    let prim = &reference["primitives"][0];
    assert_eq!(mesh["node"], prim["node"]);
    for (k, idx) in prim["indices"].as_array().unwrap().iter().enumerate() {
        let p = &positions[idx.as_u64().unwrap() as usize];
        let d: f64 = (0..3)
            .map(|c| {
                (p[c].as_f64().unwrap() - sample["positions"][0][3 * k + c].as_f64().unwrap())
                    .powi(2)
            })
            .sum::<f64>()
            .sqrt();
        assert!(d <= 1e-5 * bbox, "vertex {idx}: {d}");
    }
}

#[test]
fn sample_rest_pose_and_morph_weights() {
    let (code, out, err) = run(&[
        "sample",
        &asset("AnimatedMorphCube.glb"),
        "--time",
        "0",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!(v["clip"].is_null());
    assert_eq!(
        v["samples"][0]["weights"][0]["weights"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    let (code, out, _) = run(&[
        "sample",
        &asset("AnimatedMorphCube.glb"),
        "--clip",
        "0",
        "--time",
        "1.0",
        "--time",
        "99",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["samples"].as_array().unwrap().len(), 2);
}

fn assert_one_line_error(args: &[&str], needle: &str) {
    let (code, out, err) = run(args);
    assert_eq!(code, 1, "{args:?}: {out} {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(needle), "{err} lacks {needle}");
}

#[test]
fn errors_are_one_line_with_exit_status_1() {
    assert_one_line_error(
        &[
            "sample",
            &asset("Fox.glb"),
            "--clip",
            "Gallop",
            "--time",
            "0",
        ],
        "no clip 'Gallop'",
    );
    assert_one_line_error(
        &[
            "sample",
            &asset("MorphPrimitivesTest.glb"),
            "--clip",
            "0",
            "--time",
            "0",
        ],
        "no animations",
    );
    assert_one_line_error(&["info", "/nonexistent/file.glb"], "/nonexistent/file.glb");
    assert_one_line_error(
        &[
            "sample",
            &asset("Fox.glb"),
            "--clip",
            "Walk",
            "--time",
            "NaN",
        ],
        "not a finite",
    );
    assert_one_line_error(
        &["info", &assets().join("SOURCES.md").display().to_string()],
        "unsupported file type",
    );
    let dir = std::env::temp_dir().join(format!("marionette-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let truncated = dir.join("truncated.glb");
    let bytes = std::fs::read(assets().join("gltf/Fox.glb")).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    assert_one_line_error(&["info", &truncated.display().to_string()], "truncated");
    let bad_json = dir.join("bad.gltf");
    std::fs::write(&bad_json, b"{\"asset\": ").unwrap();
    assert_one_line_error(
        &["sample", &bad_json.display().to_string(), "--time", "0"],
        "invalid JSON",
    );
}

/// `bench --json` reports every stage it documents (shape only: timings are not tested).
#[test]
fn bench_json_has_every_stage() {
    let (code, out, err) = run(&[
        "bench",
        &asset("CesiumMan.glb"),
        "--characters",
        "3",
        "--threads",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["joints"], 22);
    assert_eq!(v["vertices"], 3273);
    for stage in [
        "sample_forward",
        "sample_random",
        "blend2",
        "local_to_model",
        "skinning_matrices",
        "skin_vertices",
    ] {
        assert!(
            v["ns_per_character"][stage].as_f64().unwrap() > 0.0,
            "{stage}"
        );
        assert!(
            v["scalar_ns_per_character"][stage].as_f64().unwrap() > 0.0,
            "scalar {stage}"
        );
    }
    // The runtime clip and its 16-bit form, within ACL's 0.01 cm.
    assert!(v["clip_bytes"].as_u64().unwrap() > 0);
    let q = &v["quantized"];
    assert!(q["clip_bytes"].as_u64().unwrap() <= v["clip_bytes"].as_u64().unwrap());
    assert!(q["channels_16bit"].as_u64().unwrap() <= q["channels"].as_u64().unwrap());
    assert!(q["max_error_cm"].as_f64().unwrap() <= 0.01);
    assert_eq!(v["crowd"][0]["characters"], 3);
    assert_eq!(v["crowd"][0]["threads"], 1);
    // The compressed clip sampled in place, and the crowd of distinct compressed clips.
    let c = &v["compressed"];
    assert!(c["clip_bytes"].as_u64().unwrap() < c["uncompressed_clip_bytes"].as_u64().unwrap());
    assert!(c["max_error_cm"].as_f64().unwrap() <= 0.01);
    for k in [
        "sample_forward_ns",
        "sample_random_ns",
        "uncompressed_forward_ns",
    ] {
        assert!(c[k].as_f64().unwrap() > 0.0, "{k}");
    }
    assert_eq!(c["distinct_clips"], 100);
    let row = &c["crowd"][0];
    assert_eq!(
        (row["characters"].as_u64(), row["threads"].as_u64()),
        (Some(3), Some(1))
    );
    assert!(row["compressed_ms_per_frame"].as_f64().unwrap() > 0.0);
    assert!(row["uncompressed_ms_per_frame"].as_f64().unwrap() > 0.0);
    assert!(row["quantized_ms_per_frame"].as_f64().unwrap() > 0.0);
    assert_one_line_error(
        &["bench", &asset("MorphPrimitivesTest.glb")],
        "no animations",
    );
    assert_one_line_error(
        &["bench", &asset("Fox.glb"), "--threads", "0"],
        "at least one thread",
    );
}
