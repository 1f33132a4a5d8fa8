//! Malformed copies of real assets: each class of bad input gives a typed error whose
//! message says what and where; nothing panics.

mod common;
use common::*;
use marionette_gltf::{load_slice, GltfError};
use proptest::prelude::*;
use serde_json::{json, Value};

/// Splits a GLB into (JSON, BIN).
fn split_glb(bytes: &[u8]) -> (Value, Vec<u8>) {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    (json, bytes[20 + json_len + 8..].to_vec())
}

/// Builds a GLB from JSON and a binary chunk.
fn make_glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&b);
    out
}

fn original(name: &str) -> Vec<u8> {
    std::fs::read(assets().join("gltf").join(name)).unwrap()
}

/// Loads a mutated copy and returns the error message.
fn error_of(name: &str, mutate: impl FnOnce(&mut Value, &mut Vec<u8>)) -> (GltfError, String) {
    let (mut json, mut bin) = split_glb(&original(name));
    mutate(&mut json, &mut bin);
    let err = load_slice(&make_glb(&json, &bin), None).expect_err("malformed file loaded");
    let msg = err.to_string();
    (err, msg)
}

/// Byte offset of accessor `a`'s first element in the binary chunk.
fn accessor_offset(json: &Value, a: usize) -> usize {
    let acc = &json["accessors"][a];
    let view = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    view["byteOffset"].as_u64().unwrap_or(0) as usize
        + acc["byteOffset"].as_u64().unwrap_or(0) as usize
}

#[test]
fn round_trip_of_the_test_helper_loads() {
    let (json, bin) = split_glb(&original("RiggedSimple.glb"));
    load_slice(&make_glb(&json, &bin), None).unwrap();
}

#[test]
fn truncated_glb() {
    let bytes = original("RiggedSimple.glb");
    for cut in [0, 7, 19, 100, bytes.len() / 2, bytes.len() - 1] {
        let err = load_slice(&bytes[..cut], None).expect_err("truncated file loaded");
        let msg = err.to_string();
        assert!(
            msg.contains("truncated") || msg.contains("JSON") || msg.contains("shorter"),
            "cut at {cut}: {msg}"
        );
    }
}

#[test]
fn invalid_json() {
    let err = load_slice(b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [", None).unwrap_err();
    assert!(matches!(err, GltfError::Json(_)), "{err}");
    assert!(err.to_string().contains("line 1"), "{err}");
    let err = load_slice(b"[1, 2]", None).unwrap_err();
    assert!(matches!(err, GltfError::Json(_)), "{err}");
}

#[test]
fn accessor_out_of_bounds() {
    let (err, msg) = error_of("RiggedSimple.glb", |j, _| {
        j["accessors"][0]["count"] = json!(1u64 << 31);
    });
    assert!(matches!(err, GltfError::Accessor { index: 0, .. }), "{msg}");
    assert!(
        msg.contains("accessor 0") && msg.contains("elements"),
        "{msg}"
    );
    let (err, msg) = error_of("RiggedSimple.glb", |j, _| {
        let c = j["accessors"][0]["count"].as_u64().unwrap();
        j["accessors"][0]["count"] = json!(c + 50);
    });
    assert!(matches!(err, GltfError::Accessor { index: 0, .. }), "{msg}");
    assert!(msg.contains("buffer view"), "{msg}");
}

#[test]
fn nan_and_decreasing_key_times() {
    let (err, msg) = error_of("RiggedSimple.glb", |j, bin| {
        let input = j["animations"][0]["samplers"][0]["input"].as_u64().unwrap() as usize;
        let at = accessor_offset(j, input) + 4 * 3;
        bin[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        j["accessors"][input].as_object_mut().unwrap().remove("min");
        j["accessors"][input].as_object_mut().unwrap().remove("max");
    });
    assert!(matches!(err, GltfError::Clip { animation: 0, .. }), "{msg}");
    assert!(msg.contains("key 3") && msg.contains("not finite"), "{msg}");
    let (_, msg) = error_of("RiggedSimple.glb", |j, bin| {
        let input = j["animations"][0]["samplers"][0]["input"].as_u64().unwrap() as usize;
        let at = accessor_offset(j, input);
        let t5: [u8; 4] = bin[at + 20..at + 24].try_into().unwrap();
        bin[at + 8..at + 12].copy_from_slice(&t5);
    });
    assert!(
        msg.contains("animation 0") && msg.contains("key 3") && msg.contains("before key 2"),
        "{msg}"
    );
}

#[test]
fn joint_cycle() {
    let (err, msg) = error_of("RiggedSimple.glb", |j, _| {
        // Make the root node a child of its own descendant.
        let nodes = j["nodes"].as_array_mut().unwrap();
        let root = 0;
        let child = nodes[root]["children"][0].as_u64().unwrap() as usize;
        nodes[child]["children"] = json!([root]);
    });
    assert!(
        matches!(err, GltfError::Hierarchy(_) | GltfError::Node { .. }),
        "{msg}"
    );
    assert!(
        msg.contains("cycle") || msg.contains("two parents"),
        "{msg}"
    );
    // A pure cycle with no other parent: 3 → 4 → 3.
    let (err, msg) = error_of("RiggedSimple.glb", |j, _| {
        let nodes = j["nodes"].as_array_mut().unwrap();
        for n in nodes.iter_mut() {
            n.as_object_mut().unwrap().remove("children");
        }
        nodes[3]["children"] = json!([4]);
        nodes[4]["children"] = json!([3]);
        j["scenes"][0]["nodes"] = json!([0, 1, 2]);
    });
    assert!(matches!(err, GltfError::Hierarchy(_)), "{msg}");
    assert!(msg.contains("cycle"), "{msg}");
}

#[test]
fn joint_indices_past_the_skin() {
    let (err, msg) = error_of("RiggedSimple.glb", |j, _| {
        // Keep one joint: the mesh's weights on joint 1 now point past the skin.
        let joints = j["skins"][0]["joints"].as_array().unwrap()[..1].to_vec();
        j["skins"][0]["joints"] = Value::Array(joints);
    });
    assert!(matches!(err, GltfError::Primitive { .. }), "{msg}");
    assert!(msg.contains("past the 1 joints of skin 0"), "{msg}");
}

#[test]
fn morph_target_count_mismatch() {
    let (err, msg) = error_of("AnimatedMorphCube.glb", |j, _| {
        j["meshes"][0]["weights"] = json!([0.0, 0.5, 1.0]);
    });
    assert!(matches!(err, GltfError::Mesh { mesh: 0, .. }), "{msg}");
    assert!(msg.contains("morph target count mismatch"), "{msg}");
    let (_, msg) = error_of("AnimatedMorphCube.glb", |j, _| {
        j["nodes"][0]["weights"] = json!([0.5]);
    });
    assert!(
        msg.contains("node 0") && msg.contains("morph targets"),
        "{msg}"
    );
}

#[test]
fn channel_targets_missing_node() {
    // The `gltf` crate's own `Target::node()` panics here.
    let (_, msg) = error_of("RiggedSimple.glb", |j, _| {
        j["animations"][0]["channels"][0]["target"]["node"] = json!(99);
    });
    assert!(msg.contains("99"), "{msg}");
}

#[test]
fn wrong_cubicspline_output_count_and_vec3_rotation() {
    let (_, msg) = error_of("RiggedSimple.glb", |j, _| {
        j["animations"][0]["samplers"][0]["interpolation"] = json!("CUBICSPLINE");
    });
    assert!(
        msg.contains("animation 0 channel") && msg.contains("CUBICSPLINE"),
        "{msg}"
    );
    let (_, msg) = error_of("RiggedSimple.glb", |j, _| {
        let anim = &j["animations"][0];
        let ch = anim["channels"]
            .as_array()
            .unwrap()
            .iter()
            .position(|c| c["target"]["path"] == "rotation")
            .unwrap();
        let sampler = anim["channels"][ch]["sampler"].as_u64().unwrap() as usize;
        let out = anim["samplers"][sampler]["output"].as_u64().unwrap() as usize;
        j["accessors"][out]["type"] = json!("VEC3");
    });
    assert!(msg.contains("is VEC3, expected VEC4"), "{msg}");
}

#[test]
fn unsupported_extensions() {
    let (err, _) = error_of("RiggedSimple.glb", |j, _| {
        j["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
        j["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    });
    assert_eq!(
        err.to_string(),
        "requires extension KHR_draco_mesh_compression, which marionette does not support"
    );
    // A channel without a target node (KHR_animation_pointer) is skipped with a warning.
    let (mut json, bin) = split_glb(&original("RiggedSimple.glb"));
    json["animations"][0]["channels"][0]["target"] = json!({"path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/0/translation"}}});
    json["extensionsUsed"] = json!(["KHR_animation_pointer"]);
    let asset = load_slice(&make_glb(&json, &bin), None).unwrap();
    assert!(
        asset
            .warnings
            .iter()
            .any(|w| w.contains("KHR_animation_pointer")),
        "{:?}",
        asset.warnings
    );
    assert_eq!(asset.clip_sources[0].skipped_channels, 1);
}

#[test]
fn missing_external_buffer() {
    let text = std::fs::read(assets().join("gltf/SimpleSkin/SimpleSkin.gltf")).unwrap();
    let err = load_slice(&text, Some(std::path::Path::new("/nonexistent"))).unwrap_err();
    assert!(
        err.to_string().starts_with("buffer 0: /nonexistent/"),
        "{err}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Truncations and byte flips of real files load or fail, but never panic.
    #[test]
    fn no_input_panics(which in 0usize..4, cut in 0.0f64..1.0, flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 0..8)) {
        let name = ["RiggedSimple.glb", "AnimatedMorphCube.glb", "BoxAnimated.glb", "InterpolationTest.glb"][which];
        let mut bytes = original(name);
        for (at, v) in flips {
            let i = (at * bytes.len() as f64) as usize % bytes.len();
            bytes[i] = v;
        }
        let len = ((cut * 1.2).min(1.0) * bytes.len() as f64) as usize;
        let _ = load_slice(&bytes[..len], None);
    }
}
