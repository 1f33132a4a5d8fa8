//! The SIMD runtime path end to end: a glTF clip laid out as a `SoaClip` (and with 16-bit
//! keys), sampled into SoA poses, two clips blended, local-to-model, the affine palette and
//! fast vertex skinning — each checked against the scalar reference path.
//!
//! ```sh
//! cargo run --release -p marionette-gltf --example simd_runtime -- assets/gltf/Fox.glb Walk Run
//! ```

use glam::{Mat4, Vec3};
use marionette_core::blend::lerp_poses;
use marionette_core::compress::CompressionSettings;
use marionette_core::local_to_model::local_to_model;
use marionette_core::skin::skin_vertices;
use marionette_core::skin_simd::SkinningStreams;
use marionette_core::soa::{
    lerp_soa_poses, sample_soa, SimdLevel, SoaClip, SoaCursor, SoaLocalToModelJob, SoaTransform,
};
use marionette_core::{SamplingContext, SamplingJob};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "assets/gltf/Fox.glb".into());
    let name_a = args.next().unwrap_or_else(|| "Walk".into());
    let name_b = args.next().unwrap_or_else(|| "Run".into());
    let model = marionette_gltf::load(&path)?.model;
    let find = |name: &str| {
        model
            .find_clip(name)
            .ok_or(format!("no clip '{name}' in {path}"))
    };
    let (a, b) = (&model.clips[find(&name_a)?], &model.clips[find(&name_b)?]);

    // Once per clip: the runtime layout, shared by every character that plays it.
    let soa_a = SoaClip::from_clip(a, &model.skeleton)?;
    let soa_b = SoaClip::from_clip(b, &model.skeleton)?;
    let settings = CompressionSettings::default(); // ACL's: 3 cm shell, 0.01 cm, metres
    let (small_a, report) = soa_a.quantized(&model.skeleton, &settings)?;
    println!(
        "{path}: '{}' as a SoaClip: {} samples, {} bytes; 16-bit keys on {}/{} channels: {} bytes, max error {:.4} cm",
        a.name,
        soa_a.sample_times().len(),
        soa_a.size_bytes(),
        report.quantized,
        report.channels,
        report.bytes,
        report.max_error_cm
    );
    println!("SIMD level: {:?}", SimdLevel::detect());

    // Per character: two 4-byte cursors and caller-owned buffers, allocated once.
    let n = model.skeleton.joint_count();
    let (mut cursor_a, mut cursor_b, mut cursor_q) = (
        SoaCursor::default(),
        SoaCursor::default(),
        SoaCursor::default(),
    );
    let mut pose_a = vec![SoaTransform::IDENTITY; soa_a.group_count()];
    let (mut pose_b, mut pose_q, mut blended) = (pose_a.clone(), pose_a.clone(), pose_a.clone());
    let mut model_mats = vec![Mat4::IDENTITY; n];
    let (mut mats_f32, mut mats_q16) = (model_mats.clone(), model_mats.clone());
    let skin = model.skins.first().ok_or("the model has no skin")?;
    let palette_job = marionette_core::soa::AffinePalette::new(skin)?;
    let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
    let instance = model
        .instances
        .iter()
        .find(|i| i.skin == Some(0))
        .ok_or("no skinned mesh")?;
    let prim = &model.meshes[instance.mesh].primitives[0];
    let influences = prim
        .influences
        .as_ref()
        .ok_or("primitive without influences")?;
    let streams = SkinningStreams::new(influences);
    let normals = prim
        .normals
        .clone()
        .unwrap_or_else(|| vec![Vec3::Y; prim.positions.len()]);
    let (mut positions, mut out_normals) = (
        vec![Vec3::ZERO; prim.positions.len()],
        vec![Vec3::ZERO; prim.positions.len()],
    );

    // The scalar reference, for comparison.
    let mut scalar_a = model.pose_buffers();
    let mut scalar_b = model.pose_buffers();
    let (mut ctx_a, mut ctx_b) = (SamplingContext::new(a), SamplingContext::new(b));
    let mut scalar_mats = vec![Mat4::IDENTITY; n];
    let mut scalar_palette = palette.clone();
    let mut scalar_positions = positions.clone();

    println!("  phase  weight  max |Δ| model   max |Δ| vertex   16-bit vs f32 clip (joints)");
    for step in 0..8 {
        let (u, w) = (step as f32 / 8.0, step as f32 / 7.0);
        sample_soa(&soa_a, &mut cursor_a, u * a.duration, &mut pose_a);
        sample_soa(&soa_b, &mut cursor_b, u * b.duration, &mut pose_b);
        sample_soa(&small_a, &mut cursor_q, u * a.duration, &mut pose_q);
        lerp_soa_poses(&pose_a, &pose_b, w, &mut blended)?;
        SoaLocalToModelJob {
            skeleton: &model.skeleton,
            local: &blended,
            root: Mat4::IDENTITY,
            output: &mut model_mats,
        }
        .run()?;
        palette_job.run(&model_mats, &mut palette)?;
        streams.skin(
            &palette,
            &prim.positions,
            Some(&normals),
            &mut positions,
            Some(&mut out_normals),
        )?;

        for (clip, ctx, buffers, t) in [
            (a, &mut ctx_a, &mut scalar_a, u * a.duration),
            (b, &mut ctx_b, &mut scalar_b, u * b.duration),
        ] {
            SamplingJob {
                clip,
                context: ctx,
                time: t,
                local: &mut buffers.local,
                weights: &mut buffers.weights,
                weight_offsets: model.weight_offsets(),
            }
            .run()?;
        }
        let mut scalar_blend = scalar_a.local.clone();
        lerp_poses(&scalar_a.local, &scalar_b.local, w, &mut scalar_blend)?;
        local_to_model(
            model.skeleton.parents(),
            &scalar_blend,
            Mat4::IDENTITY,
            &mut scalar_mats,
        );
        skin.skinning_matrices(&scalar_mats, &mut scalar_palette)?;
        skin_vertices(
            &scalar_palette,
            influences,
            &prim.positions,
            None,
            &mut scalar_positions,
            None,
        )?;

        let model_diff = model_mats
            .iter()
            .zip(&scalar_mats)
            .map(|(x, y)| {
                (*x - *y)
                    .to_cols_array()
                    .iter()
                    .fold(0.0f32, |m, v| m.max(v.abs()))
            })
            .fold(0.0, f32::max);
        let vertex_diff = positions
            .iter()
            .zip(&scalar_positions)
            .map(|(p, q)| p.distance(*q))
            .fold(0.0, f32::max);
        // The 16-bit clip against the f32 one: farthest joint, in the asset's units.
        let joints = |pose: &[SoaTransform], out: &mut Vec<Mat4>| {
            marionette_core::soa::soa_local_to_model(
                model.skeleton.parents(),
                pose,
                Mat4::IDENTITY,
                out,
            )
        };
        joints(&pose_a, &mut mats_f32);
        joints(&pose_q, &mut mats_q16);
        let q16 = mats_f32
            .iter()
            .zip(&mats_q16)
            .map(|(x, y)| x.w_axis.distance(y.w_axis))
            .fold(0.0, f32::max);
        println!("  {u:5.3}  {w:6.3}  {model_diff:14.2e}   {vertex_diff:14.2e}   {q16:.2e}");
    }
    Ok(())
}
