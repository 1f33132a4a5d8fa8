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
        flate2::read::GzDecoder::new(&gz[..]).read_to_string(&mut s).unwrap();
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
pub fn positions(asset: &GltfAsset, buffers: &PoseBuffers, node: usize, primitive: usize) -> Vec<Vec3> {
    let instance = (0..asset.model.instances.len())
        .find(|&i| asset.instance_node(i) == node)
        .unwrap_or_else(|| panic!("no mesh instance at node {node}"));
    let mut out = Vec::new();
    asset
        .model
        .deform_primitive(instance, primitive, buffers, &mut DeformScratch::default(), &mut out, None)
        .unwrap();
    out
}

pub fn f(v: &Value) -> f32 {
    v.as_f64().unwrap() as f32
}
