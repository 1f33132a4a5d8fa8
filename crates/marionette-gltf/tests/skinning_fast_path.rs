//! The fast skinning path (`SkinningStreams`, every kernel this CPU runs) against the
//! scalar reference `skin_vertices`, on real assets at animated poses and on random data.
//!
//! Tolerance, per component of every skinned position and normal:
//! `|fast − reference| ≤ 1e-6 · max(1, ‖reference‖)`, where `‖reference‖` is the length of
//! the reference vector. Scaling by the vector rather than by the component itself is
//! needed because a component's rounding is on the scale of the whole vector (the sums
//! behind it are): on the Fox (centimetre units) vertex 272 at the Survey clip's start
//! is (−1.46, 42.1, 38.4), and its x differs by 1.8e-6, half an ulp of 42.1 (3.8e-6) —
//! both paths are that close to the exact value, in different directions.

use glam::{Mat3, Mat4, Quat, Vec3};
use marionette_core::local_to_model::LocalToModelJob;
use marionette_core::skin::skin_vertices;
use marionette_core::skin_simd::{SkinKernel, SkinningStreams};
use marionette_core::{Influences, Model, SamplingContext, SamplingJob};
use proptest::prelude::*;
use std::path::PathBuf;

const TOLERANCE: f32 = 1e-6;

fn load(path: &str) -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(path);
    marionette_gltf::load(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .model
}

fn kernels() -> impl Iterator<Item = SkinKernel> {
    SkinKernel::ALL.into_iter().filter(|k| k.is_available())
}

/// The first component (and both values) where `fast` is off the reference, if any.
fn mismatch(fast: &[Vec3], reference: &[Vec3]) -> Option<(usize, Vec3, Vec3)> {
    fast.iter()
        .zip(reference)
        .enumerate()
        .find(|(_, (a, b))| {
            let allowed = TOLERANCE * b.length().max(1.0);
            (**a - **b)
                .to_array()
                .iter()
                .any(|d| d.abs() > allowed || d.is_nan())
        })
        .map(|(i, (a, b))| (i, *a, *b))
}

/// Skins every skinned primitive of `model` at `times` of `clip` with the reference and
/// with every available kernel, and compares. Returns how many vertices were compared.
fn compare_on_asset(model: &Model, clip: usize, times: usize) -> usize {
    let clip_data = &model.clips[clip];
    let mut local = model.rest_local().to_vec();
    let mut weights = model.rest_weights().to_vec();
    let mut context = SamplingContext::new(clip_data);
    let mut mats = vec![Mat4::IDENTITY; model.skeleton.joint_count()];
    let mut compared = 0;
    for step in 0..times {
        let time = clip_data.duration * step as f32 / (times - 1).max(1) as f32;
        SamplingJob {
            clip: clip_data,
            context: &mut context,
            time,
            local: &mut local,
            weights: &mut weights,
            weight_offsets: model.weight_offsets(),
        }
        .run()
        .unwrap();
        LocalToModelJob {
            skeleton: &model.skeleton,
            local: &local,
            root: Mat4::IDENTITY,
            output: &mut mats,
        }
        .run()
        .unwrap();
        for instance in model.instances.iter().filter(|i| i.skin.is_some()) {
            let skin = &model.skins[instance.skin.unwrap()];
            let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
            skin.skinning_matrices(&mats, &mut palette).unwrap();
            for prim in &model.meshes[instance.mesh].primitives {
                let Some(influences) = &prim.influences else {
                    continue;
                };
                // Assets without normals (the Fox) get unit vectors to skin anyway.
                let normals = prim.normals.clone().unwrap_or_else(|| {
                    prim.positions
                        .iter()
                        .map(|p| (*p + Vec3::new(0.1, 0.2, 0.3)).normalize_or(Vec3::Y))
                        .collect()
                });
                compared += compare(&palette, influences, &prim.positions, &normals)
                    .unwrap_or_else(|e| panic!("clip {clip} at {time} s: {e}"));
            }
        }
    }
    compared
}

/// Reference against every kernel, with and without normals. `Err` describes a mismatch.
fn compare(
    palette: &[Mat4],
    influences: &Influences,
    positions: &[Vec3],
    normals: &[Vec3],
) -> Result<usize, String> {
    let n = positions.len();
    let (mut rp, mut rn) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
    skin_vertices(
        palette,
        influences,
        positions,
        Some(normals),
        &mut rp,
        Some(&mut rn),
    )
    .unwrap();
    let streams = SkinningStreams::new(influences);
    for kernel in kernels() {
        let (mut fp, mut fnrm) = (vec![Vec3::NAN; n], vec![Vec3::NAN; n]);
        streams
            .skin_with(
                kernel,
                palette,
                positions,
                Some(normals),
                &mut fp,
                Some(&mut fnrm),
            )
            .unwrap();
        if let Some((v, a, b)) = mismatch(&fp, &rp) {
            return Err(format!("{kernel:?}: position {v}: {a} vs {b}"));
        }
        if let Some((v, a, b)) = mismatch(&fnrm, &rn) {
            return Err(format!("{kernel:?}: normal {v}: {a} vs {b}"));
        }
        let mut only = vec![Vec3::NAN; n];
        streams
            .skin_with(kernel, palette, positions, None, &mut only, None)
            .unwrap();
        if only != fp {
            return Err(format!("{kernel:?}: positions differ without normals"));
        }
    }
    Ok(n)
}

#[test]
fn matches_the_reference_on_ozz_arnaud_walking() {
    // ozz-animation's mesh: 3,934 vertices, up to 5 of 8 influence slots weighted.
    let model = load("peer/arnaud.glb");
    assert_eq!(compare_on_asset(&model, 0, 24), 24 * 3934);
}

#[test]
fn matches_the_reference_on_the_fox() {
    let model = load("gltf/Fox.glb");
    for clip in 0..model.clips.len() {
        assert!(compare_on_asset(&model, clip, 12) > 0);
    }
}

#[test]
fn matches_the_reference_on_cesium_man() {
    let model = load("gltf/CesiumMan.glb");
    assert!(compare_on_asset(&model, 0, 16) > 0);
}

#[test]
fn the_fast_path_is_what_skin_uses() {
    let model = load("gltf/CesiumMan.glb");
    let prim = &model.meshes[model.instances[0].mesh].primitives[0];
    let influences = prim.influences.as_ref().unwrap();
    let streams = SkinningStreams::new(influences);
    assert_eq!(streams.vertex_count(), prim.positions.len());
    assert!(streams.block_count() * 8 >= prim.positions.len());
    let palette = vec![Mat4::from_rotation_y(0.4); model.skins[0].joints.len()];
    let n = prim.positions.len();
    let (mut a, mut b) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
    streams
        .skin(&palette, &prim.positions, None, &mut a, None)
        .unwrap();
    streams
        .skin_with(
            SkinKernel::detect(),
            &palette,
            &prim.positions,
            None,
            &mut b,
            None,
        )
        .unwrap();
    assert_eq!(a, b);
}

/// Whether vertex `v`'s blended 3×3 (in f64) is far enough from singular that its normal
/// is a well-posed function of the inputs: near-singular blends (two joints half a turn
/// apart, half and half) leave the normal's direction, and the determinant's sign, to
/// rounding.
fn well_conditioned(palette: &[Mat4], influences: &Influences, v: usize) -> bool {
    let k = influences.per_vertex;
    let mut a = [[0f64; 3]; 3];
    for (&j, &w) in influences.joints[v * k..(v + 1) * k]
        .iter()
        .zip(&influences.weights[v * k..(v + 1) * k])
        .take_while(|(_, &w)| w != 0.0)
    {
        let m = Mat3::from_mat4(palette[j as usize]).to_cols_array_2d();
        for c in 0..3 {
            for r in 0..3 {
                a[c][r] += f64::from(w) * f64::from(m[c][r]);
            }
        }
    }
    let norm2: f64 = a.iter().flatten().map(|x| x * x).sum();
    let det = a[0][0] * (a[1][1] * a[2][2] - a[2][1] * a[1][2])
        - a[1][0] * (a[0][1] * a[2][2] - a[2][1] * a[0][2])
        + a[2][0] * (a[0][1] * a[1][2] - a[1][1] * a[0][2]);
    det.abs() > 0.05 * norm2.powf(1.5)
}

fn transform() -> impl Strategy<Value = Mat4> {
    (
        prop::array::uniform3(0.6f32..1.6),
        prop::array::uniform3(-1.0f32..1.0),
        0.0f32..std::f32::consts::PI,
        prop::array::uniform3(-1.0f32..1.0),
        prop::bool::weighted(0.2),
    )
        .prop_map(|(s, axis, angle, t, mirror)| {
            let axis = Vec3::from(axis).normalize_or(Vec3::Y);
            let s = Vec3::from(s)
                * if mirror {
                    Vec3::new(-1.0, 1.0, 1.0)
                } else {
                    Vec3::ONE
                };
            Mat4::from_scale_rotation_translation(s, Quat::from_axis_angle(axis, angle), t.into())
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Random palettes and influences: 1–8 slots per vertex, zero weights (whole
    /// vertices too), vertex counts that are not multiples of 4 or 8, runs of vertices
    /// sharing joints (so rigid blocks appear) and vertices that do not.
    #[test]
    fn matches_the_reference_on_random_influences(
        palette in prop::collection::vec(transform(), 1..12),
        per_vertex in 1usize..=8,
        vertices in 1usize..=77,
        seed in any::<u64>(),
        shared_runs in any::<bool>(),
    ) {
        let joint_count = palette.len();
        // A small deterministic generator, so the shapes above stay independent.
        let mut state = seed | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut joints = Vec::with_capacity(vertices * per_vertex);
        let mut weights = Vec::with_capacity(vertices * per_vertex);
        let mut run_joint = 0u16;
        for v in 0..vertices {
            if shared_runs && v % 5 == 0 {
                run_joint = (next() % joint_count as u64) as u16;
            }
            for slot in 0..per_vertex {
                let j = if shared_runs && slot == 0 {
                    run_joint
                } else {
                    (next() % joint_count as u64) as u16
                };
                let w = match next() % 5 {
                    0 => 0.0,
                    _ if shared_runs && slot > 0 && next() % 2 == 0 => 0.0,
                    _ => (next() % 1000) as f32 / 1000.0,
                };
                joints.push(j);
                weights.push(w);
            }
        }
        let influences = Influences::new(per_vertex, joints, weights, joint_count).unwrap();
        let coord = |x: u64| (x % 2001) as f32 / 1000.0 - 1.0;
        let positions: Vec<Vec3> = (0..vertices)
            .map(|_| Vec3::new(coord(next()), coord(next()), coord(next())))
            .collect();
        let normals: Vec<Vec3> = positions.iter().map(|p| p.normalize_or(Vec3::X)).collect();

        let n = vertices;
        let (mut rp, mut rn) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
        skin_vertices(&palette, &influences, &positions, Some(&normals), &mut rp, Some(&mut rn))
            .unwrap();
        let streams = SkinningStreams::new(&influences);
        for kernel in kernels() {
            let (mut fp, mut fnrm) = (vec![Vec3::NAN; n], vec![Vec3::NAN; n]);
            streams
                .skin_with(kernel, &palette, &positions, Some(&normals), &mut fp, Some(&mut fnrm))
                .unwrap();
            prop_assert_eq!(mismatch(&fp, &rp), None, "{:?} positions", kernel);
            let keep: Vec<usize> =
                (0..n).filter(|&v| well_conditioned(&palette, &influences, v)).collect();
            let pick = |x: &[Vec3]| keep.iter().map(|&v| x[v]).collect::<Vec<_>>();
            prop_assert_eq!(mismatch(&pick(&fnrm), &pick(&rn)), None, "{:?} normals", kernel);
            // Every normal is unit length or zero, like the reference's.
            for v in &fnrm {
                let l = v.length();
                prop_assert!(l == 0.0 || (l - 1.0).abs() < 1e-5, "{:?}: |n| = {}", kernel, l);
            }
        }
    }
}

#[test]
fn rejects_bad_input_with_typed_errors() {
    use marionette_core::JobError;
    let influences = Influences::new(2, vec![0, 1, 2, 0], vec![0.5, 0.5, 1.0, 0.0], 3).unwrap();
    let streams = SkinningStreams::new(&influences);
    let palette = [Mat4::IDENTITY; 3];
    let p = [Vec3::ONE; 2];
    let mut out = [Vec3::ZERO; 2];
    let mut short = [Vec3::ZERO; 1];
    // A palette without joint 2.
    assert!(matches!(
        streams.skin(&palette[..2], &p, None, &mut out, None),
        Err(JobError::Invalid { .. })
    ));
    assert!(matches!(
        streams.skin(&[], &p, None, &mut out, None),
        Err(JobError::Invalid { .. })
    ));
    // Positions for another vertex count.
    assert!(matches!(
        streams.skin(&palette, &p[..1], None, &mut out, None),
        Err(JobError::Invalid { .. })
    ));
    assert!(matches!(
        streams.skin(&palette, &p, None, &mut short, None),
        Err(JobError::BufferTooSmall { .. })
    ));
    assert!(matches!(
        streams.skin(
            &palette,
            &p,
            Some(&p[..1]),
            &mut out,
            Some(&mut [Vec3::ZERO; 2])
        ),
        Err(JobError::BufferTooSmall { .. })
    ));
    assert!(matches!(
        streams.skin(&palette, &p, Some(&p), &mut out, Some(&mut short)),
        Err(JobError::BufferTooSmall { .. })
    ));
    // Longer outputs are fine; the rest is left alone.
    let mut long = [Vec3::splat(7.0); 3];
    streams.skin(&palette, &p, None, &mut long, None).unwrap();
    assert_eq!(long, [Vec3::ONE, Vec3::ONE, Vec3::splat(7.0)]);
}
