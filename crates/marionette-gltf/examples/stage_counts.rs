//! Runs one pipeline stage N times on ozz's data (`assets/peer/arnaud.glb`), for instruction
//! and cache counts under `valgrind --tool=cachegrind` (which, unlike wall time, does not
//! depend on what else the machine is doing). Subtract a run with N = 0 to remove loading.
//!
//! ```sh
//! cargo build --release -p marionette-gltf --example stage_counts
//! valgrind --tool=cachegrind --cache-sim=yes target/release/examples/stage_counts sample 1000
//! ```
//! Stages: `sample`, `blend2`, `local_to_model`, `palette`, `skin` (scalar path),
//! `soa_sample`, `soa_sample_q16` (16-bit keys), `soa_blend2`, `soa_local_to_model`, `soa_palette` (SIMD path), `crowd` (one
//! frame of a 1,000-character crowd on the calling thread). The SIMD stages run on the CPU's
//! best [`SimdLevel`](marionette_core::soa::SimdLevel) (AVX2 + FMA where valgrind's CPU
//! reports it); `MARIONETTE_SIMD=baseline` counts the SSE2 kernels.

use glam::{Mat4, Vec3};
use marionette_core::blend::lerp_poses;
use marionette_core::crowd::{Crowd, TwoClipState};
use marionette_core::local_to_model::local_to_model;
use marionette_core::skin::skin_vertices;
use marionette_core::soa::{
    lerp_soa_poses, sample_soa, soa_local_to_model, AffinePalette, SoaClip, SoaCursor, SoaTransform,
};
use marionette_core::{SamplingContext, SamplingJob};
use std::hint::black_box;

fn main() {
    let mut args = std::env::args().skip(1);
    let stage = args.next().unwrap_or_else(|| "sample".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let asset =
        marionette_gltf::load("assets/peer/arnaud.glb").expect("run from the repository root");
    let model = &asset.model;
    let clip = &model.clips[0];
    let mut buffers = model.pose_buffers();
    let mut ctx = SamplingContext::new(clip);
    let mut t = 0.0f32;
    let mut sample = |buffers: &mut marionette_core::PoseBuffers| {
        t = (t + 1.0 / 60.0) % clip.duration;
        SamplingJob {
            clip,
            context: &mut ctx,
            time: t,
            local: &mut buffers.local,
            weights: &mut buffers.weights,
            weight_offsets: model.weight_offsets(),
        }
        .run()
        .unwrap();
    };
    sample(&mut buffers);
    let other = model.rest_local().to_vec();
    let mut blended = other.clone();
    let mut mats = vec![Mat4::IDENTITY; model.skeleton.joint_count()];
    let skin = &model.skins[0];
    let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
    let prim = &model.meshes[model.instances[0].mesh].primitives[0];
    let normals = prim.normals.clone().unwrap();
    let (mut pos, mut nrm) = (
        vec![Vec3::ZERO; prim.positions.len()],
        vec![Vec3::ZERO; prim.positions.len()],
    );
    let soa = SoaClip::from_clip(clip, &model.skeleton).unwrap();
    let affine = AffinePalette::new(&model.skins[0]).unwrap();
    let (soa_q, _) = soa.quantized(&model.skeleton, &Default::default()).unwrap();
    let mut soa_pose = vec![SoaTransform::IDENTITY; soa.group_count()];
    let mut soa_other = soa_pose.clone();
    let mut cursor = SoaCursor::default();
    sample_soa(&soa, &mut cursor, clip.duration * 0.5, &mut soa_other);
    let mut soa_blended = soa_pose.clone();
    let mut soa_t = 0.0f32;
    let mut crowd = (stage == "crowd").then(|| {
        let mut rig =
            marionette_core::animator::Rig::new(std::sync::Arc::new(model.clone())).unwrap();
        let blend = rig.add_blend("ab", &[(0, 0.5), (0, 0.5)], true).unwrap();
        let states: Vec<TwoClipState> = (0..1000)
            .map(|i| TwoClipState {
                phase: (i as f32 * 0.618_034).fract(),
                weight: (i as f32 * 0.381_966 + 0.25).fract(),
            })
            .collect();
        Crowd::two_clip(std::sync::Arc::new(rig), blend, &states).unwrap()
    });
    for _ in 0..n {
        match stage.as_str() {
            "sample" => sample(&mut buffers),
            "blend2" => lerp_poses(black_box(&buffers.local), &other, 0.3, &mut blended).unwrap(),
            "local_to_model" => local_to_model(
                model.skeleton.parents(),
                black_box(&buffers.local),
                Mat4::IDENTITY,
                &mut mats,
            ),
            "palette" => skin
                .skinning_matrices(black_box(&mats), &mut palette)
                .unwrap(),
            "skin" => skin_vertices(
                &palette,
                prim.influences.as_ref().unwrap(),
                &prim.positions,
                Some(&normals),
                &mut pos,
                Some(&mut nrm),
            )
            .unwrap(),
            "soa_sample" => {
                soa_t = (soa_t + 1.0 / 60.0) % clip.duration;
                sample_soa(&soa, &mut cursor, black_box(soa_t), &mut soa_pose);
            }
            "soa_sample_q16" => {
                soa_t = (soa_t + 1.0 / 60.0) % clip.duration;
                sample_soa(&soa_q, &mut cursor, black_box(soa_t), &mut soa_pose);
            }
            "soa_blend2" => {
                lerp_soa_poses(black_box(&soa_pose), &soa_other, 0.3, &mut soa_blended).unwrap()
            }
            "soa_local_to_model" => soa_local_to_model(
                model.skeleton.parents(),
                black_box(&soa_other),
                Mat4::IDENTITY,
                &mut mats,
            ),
            "soa_palette" => affine.run(black_box(&mats), &mut palette).unwrap(),
            "crowd" => crowd.as_mut().unwrap().update(1.0 / 60.0),
            other => panic!("unknown stage {other}"),
        }
    }
    black_box((
        &blended,
        &mats,
        &palette,
        &pos,
        &nrm,
        &soa_pose,
        &soa_blended,
    ));
}
