//! Runs vertex skinning (positions + normals) N times on ozz's mesh
//! (`assets/peer/arnaud.glb`, 3,934 vertices, at the walk clip's first pose), for
//! instruction counts under `valgrind --tool=cachegrind`, which unlike wall time do not
//! depend on what else the machine is doing. Subtract a run with N = 0 to remove loading
//! and preparation.
//!
//! ```sh
//! cargo build --release -p marionette-gltf --example skin_counts
//! valgrind --tool=cachegrind --cache-sim=no target/release/examples/skin_counts skin_fast 200
//! ```
//! Modes: `skin` (the scalar reference `skin_vertices`), `skin_fast` (`SkinningStreams`,
//! AVX2+FMA where the CPU has it), `skin_fast_positions` (the same without normals),
//! `skin_sse2` and `skin_portable` (`SkinningStreams` through those kernels).

use glam::{Mat4, Vec3};
use marionette_core::local_to_model::local_to_model;
use marionette_core::skin::skin_vertices;
use marionette_core::skin_simd::{SkinKernel, SkinningStreams};
use std::hint::black_box;

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "skin_fast".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let asset =
        marionette_gltf::load("assets/peer/arnaud.glb").expect("run from the repository root");
    let model = &asset.model;
    let mut buffers = model.pose_buffers();
    let mut ctx = marionette_core::SamplingContext::new(&model.clips[0]);
    model
        .evaluate_clip(0, &mut ctx, 0.0, &mut buffers)
        .expect("the walk clip samples");
    let mut mats = vec![Mat4::IDENTITY; model.skeleton.joint_count()];
    local_to_model(
        model.skeleton.parents(),
        &buffers.local,
        Mat4::IDENTITY,
        &mut mats,
    );
    let skin = &model.skins[0];
    let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
    skin.skinning_matrices(&mats, &mut palette).unwrap();
    let prim = &model.meshes[model.instances[0].mesh].primitives[0];
    let influences = prim.influences.as_ref().unwrap();
    let normals = prim.normals.clone().unwrap();
    let (mut pos, mut nrm) = (
        vec![Vec3::ZERO; prim.positions.len()],
        vec![Vec3::ZERO; prim.positions.len()],
    );
    let streams = SkinningStreams::new(influences);
    for _ in 0..n {
        let palette = black_box(&palette);
        match mode.as_str() {
            "skin" => skin_vertices(
                palette,
                influences,
                &prim.positions,
                Some(&normals),
                &mut pos,
                Some(&mut nrm),
            ),
            "skin_fast" => streams.skin(
                palette,
                &prim.positions,
                Some(&normals),
                &mut pos,
                Some(&mut nrm),
            ),
            "skin_fast_positions" => streams.skin(palette, &prim.positions, None, &mut pos, None),
            "skin_sse2" | "skin_portable" => streams.skin_with(
                if mode == "skin_sse2" {
                    SkinKernel::Sse2
                } else {
                    SkinKernel::Portable
                },
                palette,
                &prim.positions,
                Some(&normals),
                &mut pos,
                Some(&mut nrm),
            ),
            other => panic!("unknown mode {other}"),
        }
        .unwrap();
    }
    black_box((&pos, &nrm));
    eprintln!(
        "{} vertices, {} blocks ({} rigid), {} terms, kernel {}",
        streams.vertex_count(),
        streams.block_count(),
        streams.rigid_block_count(),
        streams.term_count(),
        SkinKernel::detect().name()
    );
}
