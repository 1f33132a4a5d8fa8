//! Baseline cost of the scalar reference pipeline on real assets: sampling (forward
//! playback at 60 Hz), local-to-model, skinning matrices, and vertex skinning (positions +
//! normals). Throughput is per joint (sampling, local-to-model, palette) or per vertex
//! (skinning), so criterion prints ns per joint / per vertex as element rates. The fast
//! skinning path (`SkinningStreams`, AVX2+FMA where the CPU has it) runs beside the
//! scalar reference on the same palette and mesh.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::{Mat4, Vec3};
use marionette_core::local_to_model::local_to_model;
use marionette_core::skin::skin_vertices;
use marionette_core::skin_simd::SkinningStreams;
use marionette_core::{SamplingContext, SamplingJob};
use std::hint::black_box;
use std::path::PathBuf;

fn asset(name: &str) -> marionette_gltf::GltfAsset {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(name);
    marionette_gltf::load(&path).unwrap()
}

fn pipeline(c: &mut Criterion) {
    for (label, file, clip) in [
        ("Fox", "gltf/Fox.glb", 2usize),
        ("CesiumMan", "gltf/CesiumMan.glb", 0),
        ("arnaud", "peer/arnaud.glb", 0),
    ] {
        let a = asset(file);
        let model = &a.model;
        let joints = model.skeleton.joint_count();
        let clip_data = &model.clips[clip];
        let mut buffers = model.pose_buffers();
        let mut ctx = SamplingContext::new(clip_data);

        let mut group = c.benchmark_group(format!("pipeline/{label}"));
        group.throughput(Throughput::Elements(joints as u64));
        let mut t = 0.0f32;
        group.bench_function(BenchmarkId::new("sample_forward_60hz", joints), |b| {
            b.iter(|| {
                t += 1.0 / 60.0;
                if t > clip_data.duration {
                    t -= clip_data.duration;
                }
                SamplingJob {
                    clip: clip_data,
                    context: &mut ctx,
                    time: t,
                    local: &mut buffers.local,
                    weights: &mut buffers.weights,
                    weight_offsets: model.weight_offsets(),
                }
                .run()
                .unwrap();
                black_box(&buffers.local);
            })
        });
        let mut out = vec![Mat4::IDENTITY; joints];
        group.bench_function(BenchmarkId::new("local_to_model", joints), |b| {
            b.iter(|| {
                local_to_model(
                    model.skeleton.parents(),
                    black_box(&buffers.local),
                    Mat4::IDENTITY,
                    &mut out,
                );
                black_box(&out);
            })
        });
        let skin = &model.skins[0];
        let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
        group.throughput(Throughput::Elements(skin.joints.len() as u64));
        group.bench_function(
            BenchmarkId::new("skinning_matrices", skin.joints.len()),
            |b| {
                b.iter(|| {
                    skin.skinning_matrices(black_box(&out), &mut palette)
                        .unwrap();
                    black_box(&palette);
                })
            },
        );
        let inst = model.instances.iter().find(|i| i.skin.is_some()).unwrap();
        let prim = &model.meshes[inst.mesh].primitives[0];
        let influences = prim.influences.as_ref().unwrap();
        let normals = prim
            .normals
            .clone()
            .unwrap_or_else(|| vec![Vec3::Y; prim.positions.len()]);
        let n = prim.positions.len();
        let (mut pos, mut nrm) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(BenchmarkId::new("skin_vertices_pos_normals", n), |b| {
            b.iter(|| {
                skin_vertices(
                    &palette,
                    influences,
                    &prim.positions,
                    Some(&normals),
                    &mut pos,
                    Some(&mut nrm),
                )
                .unwrap();
                black_box(&pos);
            })
        });
        // The fast path over the same data, its layout prepared once outside the loop.
        let streams = SkinningStreams::new(influences);
        group.bench_function(BenchmarkId::new("skin_fast_pos_normals", n), |b| {
            b.iter(|| {
                streams
                    .skin(
                        &palette,
                        &prim.positions,
                        Some(&normals),
                        &mut pos,
                        Some(&mut nrm),
                    )
                    .unwrap();
                black_box(&pos);
            })
        });
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = pipeline
}
criterion_main!(benches);
