//! Shared helpers for the GPU tests.
#![allow(dead_code)]

use glam::Vec3;
use marionette_core::model::DeformScratch;
use marionette_core::{Model, PoseBuffers};
use marionette_render::{Gpu, GpuModel};

pub const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/gltf");

/// The GPU, or `None` (test skipped with a message) when no adapter exists and
/// `WGPU_BACKEND` is unset. CI sets `WGPU_BACKEND=vulkan`, where a missing adapter fails.
pub fn gpu() -> Option<Gpu> {
    match Gpu::new() {
        Ok(g) => {
            eprintln!("adapter: {}", g.describe());
            Some(g)
        }
        Err(e) if std::env::var_os("WGPU_BACKEND").is_none() => {
            eprintln!("skipped: {e}");
            None
        }
        Err(e) => panic!("WGPU_BACKEND is set but: {e}"),
    }
}

pub fn asset(name: &str) -> marionette_gltf::GltfAsset {
    marionette_gltf::load(format!("{ASSETS}/{name}")).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Small deterministic generator (xorshift64*), values in [0, 1).
pub struct Rng(pub u64);
impl Rng {
    pub fn next_f32(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// Worst GPU-vs-CPU errors of one pose.
#[derive(Debug, Default, Clone, Copy)]
pub struct Errors {
    /// Max position error divided by the bounding-box diagonal of the CPU positions.
    pub position_rel: f32,
    /// Max position error, metres.
    pub position_abs: f32,
    /// Max angle between GPU and CPU normals, radians (over source normals only).
    pub normal_rad: f32,
    pub vertices: usize,
}

/// Uploads `pose`, runs the compute shader and compares with `Model::deform_primitive`.
pub fn compare(gpu: &Gpu, model: &Model, scene: &mut GpuModel, pose: &PoseBuffers) -> Errors {
    scene.update(gpu, model, pose).unwrap();
    let deformed = scene.read_deformed(gpu).unwrap();
    let mut scratch = DeformScratch::default();
    let (mut cpu_p, mut cpu_n) = (Vec::new(), Vec::new());
    let mut min = Vec3::splat(f32::INFINITY);
    let mut max = Vec3::splat(f32::NEG_INFINITY);
    let mut pairs = Vec::new();
    for d in &deformed {
        model
            .deform_primitive(
                d.instance,
                d.primitive,
                pose,
                &mut scratch,
                &mut cpu_p,
                Some(&mut cpu_n),
            )
            .unwrap();
        for p in &cpu_p {
            min = min.min(*p);
            max = max.max(*p);
        }
        pairs.push((d, cpu_p.clone(), cpu_n.clone()));
    }
    let diag = (max - min).length().max(1e-12);
    let mut e = Errors::default();
    for (d, cp, cn) in pairs {
        assert_eq!(d.positions.len(), cp.len());
        for (g, c) in d.positions.iter().zip(&cp) {
            e.position_abs = e.position_abs.max((*g - *c).length());
        }
        e.vertices += cp.len();
        if d.source_normals {
            assert_eq!(cn.len(), cp.len());
            for (g, c) in d.normals.iter().zip(&cn) {
                if *c == Vec3::ZERO {
                    continue;
                }
                // Chord length: equals the angle to first order, without acos's coarse
                // resolution near 1.
                let chord = (*g - *c).length();
                e.normal_rad = e.normal_rad.max(if chord.is_nan() { 10.0 } else { chord });
            }
        }
    }
    e.position_rel = e.position_abs / diag;
    e
}
