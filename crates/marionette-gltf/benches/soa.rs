//! The SIMD runtime path beside the scalar one, per stage, on ozz's data: sampling forward
//! (60 Hz, looping) and at pseudo-random times, two-pose blend, local-to-model and the
//! skinning palette. `pab_crossarms` (8.6 s) beside `arnaud`'s walk (1.3 s) shows that
//! seeking does not grow with clip length. Criterion's element rate is per joint.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Mat4;
use marionette_core::blend::lerp_poses;
use marionette_core::local_to_model::local_to_model;
use marionette_core::soa::{
    lerp_soa_kernel, sample_soa, soa_local_to_model, AffinePalette, SoaClip, SoaCursor,
    SoaTransform,
};
use marionette_core::{Model, SamplingContext, SamplingJob};
use std::hint::black_box;
use std::path::PathBuf;

fn model(name: &str) -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/peer")
        .join(name);
    marionette_gltf::load(&path).unwrap().model
}

/// A fixed pseudo-random time in `[0, duration)` per call.
fn random_time(seed: &mut u32, duration: f32) -> f32 {
    *seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
    (*seed >> 8) as f32 / (1u32 << 24) as f32 * duration
}

fn stages(c: &mut Criterion) {
    for (label, file) in [
        ("arnaud", "arnaud.glb"),
        ("pab_crossarms", "pab_crossarms.glb"),
    ] {
        let model = model(file);
        let clip = &model.clips[0];
        let joints = model.skeleton.joint_count();
        let soa = SoaClip::from_clip(clip, &model.skeleton).unwrap();
        let mut group = c.benchmark_group(format!("soa/{label}"));
        group.throughput(Throughput::Elements(joints as u64));

        let mut buffers = model.pose_buffers();
        let mut ctx = SamplingContext::new(clip);
        let mut scalar_sample = |time: f32, buffers: &mut marionette_core::PoseBuffers| {
            SamplingJob {
                clip,
                context: &mut ctx,
                time,
                local: &mut buffers.local,
                weights: &mut buffers.weights,
                weight_offsets: model.weight_offsets(),
            }
            .run()
            .unwrap();
        };
        let mut t = 0.0f32;
        group.bench_function("scalar/sample_forward", |b| {
            b.iter(|| {
                t = (t + 1.0 / 60.0) % clip.duration;
                scalar_sample(black_box(t), &mut buffers);
            })
        });
        let mut seed = 1u32;
        group.bench_function("scalar/sample_random", |b| {
            b.iter(|| scalar_sample(random_time(&mut seed, clip.duration), &mut buffers))
        });
        let mut pose = vec![SoaTransform::IDENTITY; soa.group_count()];
        let mut cursor = SoaCursor::default();
        group.bench_function("simd/sample_forward", |b| {
            b.iter(|| {
                t = (t + 1.0 / 60.0) % clip.duration;
                sample_soa(&soa, &mut cursor, black_box(t), &mut pose);
            })
        });
        group.bench_function("simd/sample_random", |b| {
            b.iter(|| {
                let time = random_time(&mut seed, clip.duration);
                sample_soa(&soa, &mut cursor, time, &mut pose);
            })
        });

        // Blend the pose at t with the one half a clip later.
        let local_a = buffers.local.clone();
        scalar_sample((t + clip.duration * 0.5) % clip.duration, &mut buffers);
        let local_b = buffers.local.clone();
        let mut blended = local_a.clone();
        group.bench_function("scalar/blend2", |b| {
            b.iter(|| lerp_poses(black_box(&local_a), &local_b, 0.3, &mut blended).unwrap())
        });
        let mut other = pose.clone();
        sample_soa(
            &soa,
            &mut cursor,
            (t + clip.duration * 0.5) % clip.duration,
            &mut other,
        );
        let mut soa_blended = pose.clone();
        group.bench_function("simd/blend2", |b| {
            b.iter(|| lerp_soa_kernel(black_box(&pose), &other, 0.3, &mut soa_blended))
        });

        let parents = model.skeleton.parents();
        let mut mats = vec![Mat4::IDENTITY; joints];
        group.bench_function("scalar/local_to_model", |b| {
            b.iter(|| local_to_model(parents, black_box(&blended), Mat4::IDENTITY, &mut mats))
        });
        group.bench_function("simd/local_to_model", |b| {
            b.iter(|| {
                soa_local_to_model(parents, black_box(&soa_blended), Mat4::IDENTITY, &mut mats)
            })
        });

        if let Some(skin) = model.skins.first() {
            let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
            group.throughput(Throughput::Elements(skin.joints.len() as u64));
            group.bench_function("scalar/skinning_matrices", |b| {
                b.iter(|| {
                    skin.skinning_matrices(black_box(&mats), &mut palette)
                        .unwrap()
                })
            });
            let affine = AffinePalette::new(skin).unwrap();
            group.bench_function("simd/skinning_matrices", |b| {
                b.iter(|| affine.run(black_box(&mats), &mut palette).unwrap())
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_millis(800));
    targets = stages
}
criterion_main!(benches);
