//! Shared helpers for the importer's integration tests.
#![allow(dead_code)]

use glam::Vec3;
use marionette_core::model::DeformScratch;
use marionette_core::{PoseBuffers, SamplingContext};
use marionette_gltf::GltfAsset;
use serde_json::Value;
use std::io::Read;
use std::path::PathBuf;

/// The repository's `assets/` folder.
pub fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

pub fn load(name: &str) -> GltfAsset {
    let path = assets().join("gltf").join(name);
    marionette_gltf::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The three.js golden file for an asset (plain or gzipped).
pub fn reference(name: &str) -> Value {
    let dir = assets().join("reference/three/gltf");
    let plain = dir.join(format!("{name}.json"));
    let text = if plain.exists() {
        std::fs::read_to_string(&plain).unwrap()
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

/// Evaluates a clip (or the rest pose) at a clip-local time.
pub fn pose_at(asset: &GltfAsset, clip: Option<usize>, time: f32) -> PoseBuffers {
    let model = &asset.model;
    let mut buffers = model.pose_buffers();
    if let Some(c) = clip {
        let mut ctx = SamplingContext::new(&model.clips[c]);
        let t = time.clamp(0.0, model.clips[c].duration);
        model.evaluate_clip(c, &mut ctx, t, &mut buffers).unwrap();
    }
    buffers
}

/// Deformed (morphed + skinned) world positions of a node's primitive.
pub fn positions(
    asset: &GltfAsset,
    buffers: &PoseBuffers,
    node: usize,
    primitive: usize,
) -> Vec<Vec3> {
    let instance = (0..asset.model.instances.len())
        .find(|&i| asset.instance_node(i) == node)
        .unwrap_or_else(|| panic!("no mesh instance at node {node}"));
    let mut out = Vec::new();
    asset
        .model
        .deform_primitive(
            instance,
            primitive,
            buffers,
            &mut DeformScratch::default(),
            &mut out,
            None,
        )
        .unwrap();
    out
}

pub fn f(v: &Value) -> f32 {
    v.as_f64().unwrap() as f32
}

/// An independent, minimal reader of GLB/glTF float accessors (no importer code), for
/// computing expected values straight from the file's bytes.
pub struct RawGltf {
    pub json: Value,
    pub buffers: Vec<Vec<u8>>,
}

impl RawGltf {
    pub fn open(name: &str) -> RawGltf {
        let path = assets().join("gltf").join(name);
        let bytes = std::fs::read(&path).unwrap();
        if bytes.starts_with(b"glTF") {
            let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
            let json: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
            let bin_start = 20 + json_len + 8;
            RawGltf {
                json,
                buffers: vec![bytes[bin_start..].to_vec()],
            }
        } else {
            let json: Value = serde_json::from_slice(&bytes).unwrap();
            let dir = path.parent().unwrap();
            let buffers = json["buffers"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| {
                    let uri = b["uri"].as_str().unwrap();
                    match uri.split_once(";base64,") {
                        Some((_, data)) => {
                            use base64::Engine;
                            base64::engine::general_purpose::STANDARD
                                .decode(data)
                                .unwrap()
                        }
                        None => std::fs::read(dir.join(uri)).unwrap(),
                    }
                })
                .collect();
            RawGltf { json, buffers }
        }
    }

    /// Float accessor as f64 elements of `n` components (FLOAT only, strides honoured).
    pub fn floats(&self, accessor: usize) -> Vec<Vec<f64>> {
        let a = &self.json["accessors"][accessor];
        assert_eq!(a["componentType"], 5126, "test reader handles FLOAT only");
        let n = match a["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            "MAT4" => 16,
            t => panic!("{t}"),
        };
        let view = &self.json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        let buf = &self.buffers[view["buffer"].as_u64().unwrap() as usize];
        let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + a["byteOffset"].as_u64().unwrap_or(0) as usize;
        let stride = view["byteStride"].as_u64().unwrap_or(4 * n as u64) as usize;
        (0..a["count"].as_u64().unwrap() as usize)
            .map(|e| {
                (0..n)
                    .map(|k| {
                        let at = start + e * stride + 4 * k;
                        f32::from_le_bytes(buf[at..at + 4].try_into().unwrap()) as f64
                    })
                    .collect()
            })
            .collect()
    }
}
