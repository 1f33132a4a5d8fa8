//! `marionette sample --json`, end to end, against three.js r187 on every bundled glTF asset:
//! every reported node's world matrix and every sampled vertex of every primitive, at the
//! reference's first non-zero sample of each clip (and the rest pose), within 1e-5 of the
//! bounding-box diagonal (1e-3 for the two assets whose rotation keys are off unit length —
//! see `marionette-gltf/tests/three_reference.rs`). This checks what the library tests do not:
//! the CLI's node numbering, the order of `meshes` and `weights`, and the JSON itself.

use serde_json::Value;
use std::io::Read;
use std::process::Command;

mod common;
use common::assets;

fn reference(name: &str) -> Value {
    let dir = assets().join("reference/three/gltf");
    let plain = dir.join(format!("{name}.json"));
    let text = if plain.exists() {
        std::fs::read_to_string(plain).unwrap()
    } else {
        let gz = std::fs::read(dir.join(format!("{name}.json.gz"))).unwrap();
        let mut s = String::new();
        flate2::read::GzDecoder::new(&gz[..])
            .read_to_string(&mut s)
            .unwrap();
        s
    };
    serde_json::from_str(&text).unwrap()
}

fn sample(name: &str, clip: Option<usize>, t: f64) -> Value {
    let file = assets().join("gltf").join(name);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_marionette"));
    cmd.arg("sample")
        .arg(&file)
        .args(["--time", &t.to_string(), "--json"]);
    if let Some(c) = clip {
        cmd.args(["--clip", &c.to_string()]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// Worst world-translation and vertex distance over the sample, relative to the bbox.
fn compare(refj: &Value, ours: &Value, theirs: &Value) -> f64 {
    let bbox = f(&refj["bbox_diagonal"]);
    let s = &ours["samples"][0];
    let mut worst = 0.0f64;
    // Nodes: every node three has a matrix for, by glTF index.
    let by_index: std::collections::HashMap<u64, &Value> = s["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| (n["index"].as_u64().unwrap(), n))
        .collect();
    for (i, m) in theirs["node_world"].as_array().unwrap().iter().enumerate() {
        let Some(m) = m.as_array() else { continue };
        let node = by_index
            .get(&(i as u64))
            .unwrap_or_else(|| panic!("node {i} missing from sample output"));
        let w = node["world"].as_array().unwrap();
        let scale = [0, 1, 2, 4, 5, 6, 8, 9, 10]
            .iter()
            .map(|&k| f(&m[k]).abs())
            .fold(1e-30, f64::max);
        for k in 0..16 {
            let d = (f(&w[k]) - f(&m[k])).abs();
            worst = worst.max(if (12..15).contains(&k) {
                d / bbox
            } else {
                d / scale
            });
        }
    }
    // Meshes: the reference's primitives, sorted by (node, primitive), are ours in order.
    let meshes = s["meshes"].as_array().unwrap();
    let prims = refj["primitives"].as_array().unwrap();
    assert_eq!(meshes.len(), prims.len(), "primitive count");
    for (p, (prim, mesh)) in prims.iter().zip(meshes).enumerate() {
        assert_eq!(prim["node"], mesh["node"], "primitive {p} node");
        assert_eq!(prim["primitive"], mesh["primitive"], "primitive {p} index");
        let positions = mesh["positions"].as_array().unwrap();
        assert_eq!(
            positions.len() as u64,
            prim["vertex_count"].as_u64().unwrap()
        );
        let flat = theirs["positions"][p].as_array().unwrap();
        for (k, idx) in prim["indices"].as_array().unwrap().iter().enumerate() {
            let v = &positions[idx.as_u64().unwrap() as usize];
            let d: f64 = (0..3)
                .map(|c| (f(&v[c]) - f(&flat[3 * k + c])).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(d / bbox);
        }
    }
    // Morph weights, by node.
    for (j, node) in refj["morph_nodes"].as_array().unwrap().iter().enumerate() {
        let ours = s["weights"]
            .as_array()
            .unwrap()
            .iter()
            .find(|w| w["node"] == *node)
            .expect("weights of a morph node");
        for (a, b) in ours["weights"]
            .as_array()
            .unwrap()
            .iter()
            .zip(theirs["morph_weights"][j].as_array().unwrap())
        {
            assert!((f(a) - f(b)).abs() < 1e-6, "morph weight of node {node}");
        }
    }
    worst
}

#[test]
fn sample_json_agrees_with_three_on_every_bundled_asset() {
    let assets = [
        ("AnimatedCube/AnimatedCube.gltf", 1e-5),
        ("AnimatedMorphCube.glb", 1e-5),
        ("AnimatedTriangle.gltf", 1e-3),
        ("BoxAnimated.glb", 1e-5),
        ("CesiumMan.glb", 1e-5),
        ("Fox.glb", 1e-5),
        ("InterpolationTest.glb", 1e-5),
        ("MorphPrimitivesTest.glb", 1e-5),
        ("RecursiveSkeletons.glb", 1e-5),
        ("RiggedSimple.glb", 1e-5),
        ("RobotExpressive.glb", 1e-5),
        ("SimpleMorph.gltf", 1e-5),
        ("SimpleSkin.gltf", 1e-3),
    ];
    for (name, tolerance) in assets {
        let refj = reference(name);
        let worst = compare(&refj, &sample(name, None, 0.0), &refj["rest"]);
        assert!(worst <= tolerance, "{name} rest pose: {worst:e}");
        for (c, clip) in refj["clips"].as_array().unwrap().iter().enumerate() {
            let s = clip["samples"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| f(&s["t"]) > 0.0)
                .unwrap();
            let ours = sample(name, Some(c), f(&s["t"]));
            assert_eq!(ours["clip"]["index"], c as u64);
            let worst = compare(&refj, &ours, s);
            assert!(
                worst <= tolerance,
                "{name} clip {c} at t={}: {worst:e}",
                s["t"]
            );
        }
    }
}
