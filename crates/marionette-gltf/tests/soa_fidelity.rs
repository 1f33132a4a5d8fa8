//! The SIMD runtime path against the scalar path and an f64 evaluation, on real assets.
//!
//! For ozz's data (the pab walk/jog/crossarms clips, arnaud), Fox (all three clips, and
//! Walk↔Run blends) and CesiumMan, at 120 forward 60 Hz times and 60 pseudo-random ones:
//! - SoA sampling + SoA local-to-model equals `SamplingJob` + `local_to_model` and the
//!   affine palette equals `Skin::skinning_matrices`, within **1e-6 relative** per pose
//!   (`max |aᵢⱼ − bᵢⱼ| / max(1, max |bᵢⱼ|)` over all the pose's matrices; for palettes
//!   the denominator is the model matrices' magnitude, as a palette cancels the bind pose);
//! - the SoA kernel equals its lane-by-lane scalar reference within 1e-6;
//! - SoA blending equals `lerp_poses` within 1e-6 (model matrices after local-to-model);
//! - both paths are within 2e-6 relative of an f64 evaluation of the same keys (f64 slerp,
//!   f64 products): the f32 rounding floor of either path.

use glam::{DMat4, DQuat, DVec3, Mat4, Quat, Vec3};
use marionette_core::blend::lerp_poses;
use marionette_core::clip::{Clip, Interpolation, Track};
use marionette_core::local_to_model::local_to_model;
use marionette_core::soa::{
    from_soa, lerp_soa_poses, sample_soa, sample_soa_reference, soa_local_to_model, AffinePalette,
    SoaClip, SoaCursor, SoaTransform,
};
use marionette_core::{Model, SamplingContext, Transform};

fn load(path: &str) -> Model {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    marionette_gltf::load(dir.join(path)).unwrap().model
}

/// Relative error of a pose's matrices: `max |aᵢⱼ − bᵢⱼ| / max(1, max |bᵢⱼ|)` over all of
/// them (a joint's f32 position is only as exact as its ancestors' larger ones).
fn mat_err(a: &[Mat4], b: &[Mat4]) -> f64 {
    let b64: Vec<DMat4> = b.iter().map(|m| m.as_dmat4()).collect();
    mat_err_f64(a, &b64)
}

fn mat_err_f64(a: &[Mat4], b: &[DMat4]) -> f64 {
    mat_diff(a, b) / magnitude(b)
}

/// `max(1, max |bᵢⱼ|)`.
fn magnitude(b: &[DMat4]) -> f64 {
    b.iter()
        .flat_map(|m| m.to_cols_array())
        .fold(1.0f64, |m, v| m.max(v.abs()))
}

fn mat_diff(a: &[Mat4], b: &[DMat4]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.to_cols_array().into_iter().zip(y.to_cols_array()))
        .map(|(p, q)| (p as f64 - q).abs())
        .fold(0.0, f64::max)
}

/// The times each clip is checked at: forward 60 Hz (looping), then pseudo-random.
fn times(duration: f32) -> Vec<f32> {
    let mut seed = 0x2545_F491u32;
    (0..120)
        .map(|i| (i as f32 / 60.0) % duration.max(1e-6))
        .chain((0..60).map(|_| {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 * duration
        }))
        .collect()
}

/// f64 value of a LINEAR/STEP track at `t` (f64 slerp for rotations).
fn eval_f64<V: Copy, R>(
    track: &Track<V>,
    t: f64,
    lerp: impl Fn(V, V, f64) -> R,
    hold: impl Fn(V) -> R,
) -> R {
    let times = &track.times;
    let n = times.len();
    if n == 1 || t <= times[0] as f64 {
        return hold(track.values[0]);
    }
    if t >= times[n - 1] as f64 {
        return hold(track.values[n - 1]);
    }
    let k = times.partition_point(|&x| x as f64 <= t) - 1;
    if track.interpolation == Interpolation::Step {
        return hold(track.values[k]);
    }
    let (t0, t1) = (times[k] as f64, times[k + 1] as f64);
    lerp(track.values[k], track.values[k + 1], (t - t0) / (t1 - t0))
}

fn slerp_f64(a: Quat, b: Quat, s: f64) -> DQuat {
    let (a, b) = (a.as_dquat().normalize(), b.as_dquat().normalize());
    let b = if a.dot(b) < 0.0 { -b } else { b };
    a.slerp(b, s).normalize()
}

/// Model matrices of `clip` at `t`, all in f64.
fn model_f64(model: &Model, clip: &Clip, t: f32) -> Vec<DMat4> {
    let t = t as f64;
    let rest = model.rest_local();
    let mut local: Vec<(DVec3, DQuat, DVec3)> = rest
        .iter()
        .map(|r| {
            (
                r.translation.as_dvec3(),
                r.rotation.as_dquat(),
                r.scale.as_dvec3(),
            )
        })
        .collect();
    let v3 = |a: Vec3, b: Vec3, s: f64| a.as_dvec3().lerp(b.as_dvec3(), s);
    for tr in &clip.translations {
        local[tr.target as usize].0 = eval_f64(tr, t, v3, |v| v.as_dvec3());
    }
    for tr in &clip.rotations {
        local[tr.target as usize].1 = eval_f64(tr, t, slerp_f64, |q| q.as_dquat().normalize());
    }
    for tr in &clip.scales {
        local[tr.target as usize].2 = eval_f64(tr, t, v3, |v| v.as_dvec3());
    }
    let parents = model.skeleton.parents();
    let mut out: Vec<DMat4> = Vec::with_capacity(local.len());
    for (j, (tr, q, s)) in local.iter().enumerate() {
        let m = DMat4::from_scale_rotation_translation(*s, *q, *tr);
        let p = parents[j];
        out.push(if p == marionette_core::NO_PARENT {
            m
        } else {
            out[p as usize] * m
        });
    }
    out
}

/// Checks one clip of one model; returns the worst errors (fast vs scalar, vs f64).
fn check_clip(model: &Model, c: usize, label: &str) -> (f64, f64) {
    let clip = &model.clips[c];
    for tr in clip
        .translations
        .iter()
        .map(|t| t.interpolation)
        .chain(clip.rotations.iter().map(|t| t.interpolation))
    {
        assert_ne!(
            tr,
            Interpolation::CubicSpline,
            "{label}: the f64 evaluator covers LINEAR/STEP"
        );
    }
    let soa = SoaClip::from_clip(clip, &model.skeleton).unwrap();
    let n = model.skeleton.joint_count();
    let parents = model.skeleton.parents();
    let mut pose = vec![SoaTransform::IDENTITY; soa.group_count()];
    let mut reference = vec![Transform::IDENTITY; n];
    // The scalar path: `Model::evaluate_clip` samples, runs local-to-model and palettes.
    let mut scalar = model.pose_buffers();
    let mut ctx = SamplingContext::new(clip);
    let (mut c1, mut c2) = (SoaCursor::default(), SoaCursor::default());
    let (mut fast_m, mut ref_m) = (vec![Mat4::IDENTITY; n], vec![Mat4::IDENTITY; n]);
    let palette_jobs: Vec<AffinePalette> = model
        .skins
        .iter()
        .map(|skin| AffinePalette::new(skin).unwrap())
        .collect();
    let (mut worst, mut worst64) = (0.0f64, 0.0f64);
    for t in times(clip.duration) {
        sample_soa(&soa, &mut c1, t, &mut pose);
        sample_soa_reference(&soa, &mut c2, t, &mut reference).unwrap();
        model.evaluate_clip(c, &mut ctx, t, &mut scalar).unwrap();
        let scalar_m = &scalar.model;
        soa_local_to_model(parents, &pose, Mat4::IDENTITY, &mut fast_m);
        let e = mat_err(&fast_m, scalar_m);
        assert!(
            e <= 1e-6,
            "{label} t {t}: SoA vs scalar model matrices {e:e}"
        );
        worst = worst.max(e);
        // The kernel against its lane-by-lane reference.
        local_to_model(parents, &reference, Mat4::IDENTITY, &mut ref_m);
        let e = mat_err(&fast_m, &ref_m);
        assert!(
            e <= 1e-6,
            "{label} t {t}: SoA kernel vs its reference {e:e}"
        );
        // Both against f64.
        let exact = model_f64(model, clip, t);
        for (what, m) in [("SoA", &fast_m), ("scalar", scalar_m)] {
            let e = mat_err_f64(m, &exact);
            assert!(e <= 2e-6, "{label} t {t}: {what} vs f64 {e:e}");
            worst64 = worst64.max(e);
        }
        // Palettes.
        for (job, scalar_p) in palette_jobs.iter().zip(&scalar.palettes) {
            let mut fast_p = vec![Mat4::IDENTITY; scalar_p.len()];
            job.run(&fast_m, &mut fast_p).unwrap();
            // A palette cancels the bind pose (its entries are near 1 and 0), so its error
            // is relative to the model matrices it came from.
            let as64 = |m: &[Mat4]| m.iter().map(|m| m.as_dmat4()).collect::<Vec<_>>();
            let e = mat_diff(&fast_p, &as64(scalar_p)) / magnitude(&as64(scalar_m));
            assert!(e <= 1e-6, "{label} t {t}: palette {e:e}");
            worst = worst.max(e);
        }
    }
    eprintln!(
        "{label}: SoA vs scalar {worst:.2e}, vs f64 {worst64:.2e}, {} samples, {} bytes",
        soa.sample_times().len(),
        soa.size_bytes()
    );
    (worst, worst64)
}

#[test]
fn soa_path_matches_scalar_and_f64_on_real_assets() {
    for (path, clips) in [
        ("peer/pab_walk.glb", 1),
        ("peer/pab_jog.glb", 1),
        ("peer/pab_crossarms.glb", 1),
        ("peer/arnaud.glb", 1),
        ("gltf/Fox.glb", 3),
        ("gltf/CesiumMan.glb", 1),
    ] {
        let model = load(path);
        assert_eq!(model.clips.len(), clips, "{path}");
        for c in 0..clips {
            check_clip(&model, c, &format!("{path} clip {c}"));
        }
    }
}

#[test]
fn soa_blend_matches_lerp_poses_on_real_clips() {
    let fox = load("gltf/Fox.glb");
    let walk_jog = [load("peer/pab_walk.glb"), load("peer/pab_jog.glb")];
    // pab clips share one skeleton (same joint names in the same order).
    let names = |m: &Model| m.skeleton.names().to_vec();
    assert_eq!(names(&walk_jog[0]), names(&walk_jog[1]));
    let cases: [(&Model, &Clip, &Clip); 2] = [
        (&fox, &fox.clips[1], &fox.clips[2]),
        (&walk_jog[0], &walk_jog[0].clips[0], &walk_jog[1].clips[0]),
    ];
    for (model, a, b) in cases {
        let n = model.skeleton.joint_count();
        let (sa, sb) = (
            SoaClip::from_clip(a, &model.skeleton).unwrap(),
            SoaClip::from_clip(b, &model.skeleton).unwrap(),
        );
        let mut pa = vec![SoaTransform::IDENTITY; sa.group_count()];
        let (mut pb, mut po) = (pa.clone(), pa.clone());
        let (mut aa, mut ab, mut ao) = (
            vec![Transform::IDENTITY; n],
            vec![Transform::IDENTITY; n],
            vec![Transform::IDENTITY; n],
        );
        let (mut fast_m, mut scalar_m) = (vec![Mat4::IDENTITY; n], vec![Mat4::IDENTITY; n]);
        let mut worst = 0.0f64;
        for (i, u) in (0..50).map(|i| (i, i as f32 / 50.0)) {
            let w = (i as f32 * 0.618).fract();
            sample_soa(&sa, &mut SoaCursor::default(), u * a.duration, &mut pa);
            sample_soa(&sb, &mut SoaCursor::default(), u * b.duration, &mut pb);
            lerp_soa_poses(&pa, &pb, w, &mut po).unwrap();
            from_soa(&pa, &mut aa);
            from_soa(&pb, &mut ab);
            lerp_poses(&aa, &ab, w, &mut ao).unwrap();
            soa_local_to_model(model.skeleton.parents(), &po, Mat4::IDENTITY, &mut fast_m);
            local_to_model(model.skeleton.parents(), &ao, Mat4::IDENTITY, &mut scalar_m);
            let e = mat_err(&fast_m, &scalar_m);
            assert!(e <= 1e-6, "{} ↔ {} at u {u}, w {w}: {e:e}", a.name, b.name);
            worst = worst.max(e);
        }
        eprintln!("blend {} ↔ {}: {worst:.2e}", a.name, b.name);
    }
}

/// Largest virtual-vertex distance (ACL's metric, 3 cm shell) between two poses' matrices.
fn shell_error(a: &[Mat4], b: &[Mat4], shell: f32) -> f32 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| {
            [Vec3::X, Vec3::Y, Vec3::Z].map(|v| {
                x.transform_point3(v * shell)
                    .distance(y.transform_point3(v * shell))
            })
        })
        .fold(0.0, f32::max)
}

#[test]
fn quantized_soa_clips_stay_within_the_compression_threshold() {
    use marionette_core::compress::CompressionSettings;
    for (path, units_per_cm) in [
        ("peer/pab_walk.glb", 0.01),
        ("peer/pab_crossarms.glb", 0.01),
        ("gltf/Fox.glb", 0.01),
        ("gltf/CesiumMan.glb", 0.01),
    ] {
        let model = load(path);
        let settings = CompressionSettings {
            units_per_cm,
            ..CompressionSettings::default()
        };
        for (c, clip) in model.clips.iter().enumerate() {
            let lossless = SoaClip::from_clip(clip, &model.skeleton).unwrap();
            let (quantized, report) = lossless.quantized(&model.skeleton, &settings).unwrap();
            assert!(
                report.max_error_cm <= settings.error_threshold_cm,
                "{path}: {report:?}"
            );
            // Independently: against the scalar path on the source clip at other times.
            let n = model.skeleton.joint_count();
            let mut pose = vec![SoaTransform::IDENTITY; quantized.group_count()];
            let mut scalar = model.pose_buffers();
            let mut ctx = SamplingContext::new(clip);
            let mut fast_m = vec![Mat4::IDENTITY; n];
            let mut cursor = SoaCursor::default();
            let mut worst = 0.0f32;
            for t in times(clip.duration) {
                sample_soa(&quantized, &mut cursor, t, &mut pose);
                model.evaluate_clip(c, &mut ctx, t, &mut scalar).unwrap();
                soa_local_to_model(model.skeleton.parents(), &pose, Mat4::IDENTITY, &mut fast_m);
                worst = worst.max(shell_error(&fast_m, &scalar.model, settings.shell_units()));
            }
            let worst_cm = worst / units_per_cm;
            eprintln!(
                "{path} '{}': {}/{} channels 16-bit, {} → {} bytes ({:.2}×), max error {:.4} cm at samples, {:.4} cm at 180 other times",
                clip.name, report.quantized, report.channels, report.lossless_bytes, report.bytes,
                report.lossless_bytes as f64 / report.bytes as f64, report.max_error_cm, worst_cm
            );
            assert!(
                worst_cm <= 1.5 * settings.error_threshold_cm,
                "{path}: {worst_cm} cm"
            );
        }
    }
}

#[test]
fn crowd_palettes_match_the_scalar_pipeline() {
    use marionette_core::animator::Rig;
    use marionette_core::crowd::{Crowd, TwoClipState};
    use std::sync::Arc;
    for (path, a, b) in [("gltf/Fox.glb", 1usize, 2usize), ("peer/arnaud.glb", 0, 0)] {
        let model = Arc::new(load(path));
        let mut rig = Rig::new(model.clone()).unwrap();
        let blend = rig.add_blend("ab", &[(a, 0.5), (b, 0.5)], true).unwrap();
        let states: Vec<TwoClipState> = (0..37)
            .map(|i| TwoClipState {
                phase: (i as f32 * 0.618_034).fract(),
                weight: (i as f32 * 0.381_966 + 0.25).fract(),
            })
            .collect();
        let mut crowd = Crowd::two_clip(Arc::new(rig), blend, &states).unwrap();
        let (ca, cb) = (&model.clips[a], &model.clips[b]);
        let mut worst = 0.0f64;
        for frame in 0..5 {
            crowd.update(1.0 / 60.0 + f64::from(frame) * 0.37);
            for (i, s) in states.iter().enumerate() {
                let u = crowd.animator(i).layer_state(0).unwrap().ratio as f32;
                let w = s.weight;
                let sample = |c: usize, t: f32| {
                    let mut buffers = model.pose_buffers();
                    let mut ctx = SamplingContext::new(&model.clips[c]);
                    model.evaluate_clip(c, &mut ctx, t, &mut buffers).unwrap();
                    buffers
                };
                let (pa, pb) = (sample(a, u * ca.duration), sample(b, u * cb.duration));
                let mut blended = model.pose_buffers();
                lerp_poses(&pa.local, &pb.local, w, &mut blended.local).unwrap();
                model.finish_pose(&mut blended).unwrap();
                let as64 = |m: &[Mat4]| m.iter().map(|m| m.as_dmat4()).collect::<Vec<_>>();
                let e = mat_diff(crowd.palette(i, 0), &as64(&blended.palettes[0]))
                    / magnitude(&as64(&blended.model));
                assert!(e <= 2e-6, "{path} character {i}: {e:e}");
                worst = worst.max(e);
            }
        }
        eprintln!("{path}: crowd palettes vs scalar pipeline {worst:.2e}");
    }
}

#[test]
fn fast_skinning_matches_f64_skinning() {
    use marionette_core::skin_simd::SkinningStreams;
    for path in ["peer/arnaud.glb", "gltf/CesiumMan.glb", "gltf/Fox.glb"] {
        let model = load(path);
        let clip = &model.clips[0];
        let soa = SoaClip::from_clip(clip, &model.skeleton).unwrap();
        let skin = &model.skins[0];
        let inst = model.instances.iter().find(|i| i.skin == Some(0)).unwrap();
        let prim = &model.meshes[inst.mesh].primitives[0];
        let influences = prim.influences.as_ref().unwrap();
        let streams = SkinningStreams::new(influences);
        let n = model.skeleton.joint_count();
        let mut pose = vec![SoaTransform::IDENTITY; soa.group_count()];
        let mut mats = vec![Mat4::IDENTITY; n];
        let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
        let mut out = vec![Vec3::ZERO; prim.positions.len()];
        let mut worst = 0.0f64;
        for k in 0..6 {
            let t = clip.duration * k as f32 / 6.0;
            sample_soa(&soa, &mut SoaCursor::default(), t, &mut pose);
            soa_local_to_model(model.skeleton.parents(), &pose, Mat4::IDENTITY, &mut mats);
            AffinePalette::new(skin)
                .unwrap()
                .run(&mats, &mut palette)
                .unwrap();
            streams
                .skin(&palette, &prim.positions, None, &mut out, None)
                .unwrap();
            // f64 all the way: keys, hierarchy, palette, blend of matrices.
            let exact = model_f64(&model, clip, t);
            let palette64: Vec<DMat4> = skin
                .joints
                .iter()
                .zip(&skin.inverse_bind)
                .map(|(&j, ibm)| exact[j as usize] * ibm.as_dmat4())
                .collect();
            let k = influences.per_vertex;
            let extent = magnitude(&exact);
            for (v, (p, got)) in prim.positions.iter().zip(&out).enumerate() {
                let mut m = DMat4::ZERO;
                for i in 0..k {
                    let w = influences.weights[v * k + i] as f64;
                    if w > 0.0 {
                        m += palette64[influences.joints[v * k + i] as usize] * w;
                    }
                }
                let want = m.transform_point3(p.as_dvec3());
                let e = (got.as_dvec3() - want).abs().max_element() / extent;
                worst = worst.max(e);
            }
        }
        eprintln!("{path}: fast skinning vs f64 {worst:.2e} of the skeleton's extent");
        assert!(worst <= 2e-6, "{path}: {worst:e}");
    }
}

/// CUBICSPLINE intervals are split into linear pieces within `CUBIC_TOLERANCE`: measured.
#[test]
fn cubic_spline_clips_within_the_subdivision_error() {
    let model = load("gltf/InterpolationTest.glb");
    let n = model.skeleton.joint_count();
    let mut checked = 0;
    for (c, clip) in model.clips.iter().enumerate() {
        let cubic = clip
            .translations
            .iter()
            .map(|t| t.interpolation)
            .chain(clip.rotations.iter().map(|t| t.interpolation))
            .chain(clip.scales.iter().map(|t| t.interpolation))
            .any(|i| i == Interpolation::CubicSpline);
        if !cubic {
            continue;
        }
        checked += 1;
        let soa = SoaClip::from_clip(clip, &model.skeleton).unwrap();
        let mut pose = vec![SoaTransform::IDENTITY; soa.group_count()];
        let mut scalar = model.pose_buffers();
        let mut ctx = SamplingContext::new(clip);
        let mut fast_m = vec![Mat4::IDENTITY; n];
        let mut worst = 0.0f64;
        for t in times(clip.duration) {
            sample_soa(&soa, &mut SoaCursor::default(), t, &mut pose);
            model.evaluate_clip(c, &mut ctx, t, &mut scalar).unwrap();
            soa_local_to_model(model.skeleton.parents(), &pose, Mat4::IDENTITY, &mut fast_m);
            worst = worst.max(mat_err(&fast_m, &scalar.model));
        }
        eprintln!(
            "'{}': CUBICSPLINE in linear pieces, {} samples: {worst:.2e} relative",
            clip.name,
            soa.sample_times().len()
        );
        // The pieces keep every track within 1e-5 of its largest component; through the
        // hierarchy that stays within a few times that.
        assert!(worst <= 5e-5, "'{}': {worst:e}", clip.name);
    }
    assert!(checked >= 3, "InterpolationTest has CUBICSPLINE clips");
}
