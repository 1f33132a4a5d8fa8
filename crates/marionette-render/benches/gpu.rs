//! GPU skinning throughput (vertices/s through the compute kernel, read-back included)
//! and time per rendered frame. The adapter is printed first: numbers from lavapipe
//! (a CPU rasterizer) say nothing about a real GPU.
//!
//! `WGPU_BACKEND=vulkan cargo bench -p marionette-render --bench gpu`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use marionette_core::SamplingContext;
use marionette_render::{clip_bounds, Camera, Gpu, GpuModel, Renderer, View};

const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/gltf");

fn bench(c: &mut Criterion) {
    let gpu = match Gpu::new() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("skipping GPU benches: {e}");
            return;
        }
    };
    eprintln!("adapter: {}", gpu.describe());
    for file in ["CesiumMan.glb", "RobotExpressive.glb", "Fox.glb"] {
        let asset = marionette_gltf::load(format!("{ASSETS}/{file}")).unwrap();
        let model = &asset.model;
        let mut scene = GpuModel::new(&gpu, model, None).unwrap();
        let mut pose = model.pose_buffers();
        let mut ctx = SamplingContext::new(&model.clips[0]);
        model.evaluate_clip(0, &mut ctx, 0.3, &mut pose).unwrap();
        scene.update(&gpu, model, &pose).unwrap();
        let mut group = c.benchmark_group(format!("gpu/{file}"));
        group.sample_size(20);
        group.throughput(Throughput::Elements(scene.vertex_count() as u64));
        group.bench_function("skin+morph compute with read-back", |b| {
            b.iter(|| scene.read_deformed(&gpu).unwrap())
        });
        group.throughput(Throughput::Elements(1));
        let camera = Camera::framing(&clip_bounds(model, Some(0), 8), 30.0, 15.0, None);
        for (w, h) in [(320u32, 240u32), (640, 480)] {
            let renderer = Renderer::new(&gpu, w, h).unwrap();
            group.bench_function(
                format!("frame {w}x{h} (pose upload + draw + read-back)"),
                |b| {
                    let mut t = 0.0f32;
                    b.iter(|| {
                        t = (t + 1.0 / 30.0) % model.clips[0].duration.max(1e-3);
                        model.evaluate_clip(0, &mut ctx, t, &mut pose).unwrap();
                        scene.update(&gpu, model, &pose).unwrap();
                        renderer
                            .render(&gpu, &scene, &View::new(camera), None)
                            .unwrap()
                    })
                },
            );
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
