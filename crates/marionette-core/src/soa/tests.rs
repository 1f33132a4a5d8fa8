//! SoA kernels against their scalar references, on random clips and poses.

use super::*;
use crate::blend::lerp_poses;
use crate::clip::{Clip, Interpolation, Track};
use crate::local_to_model::local_to_model;
use crate::sampling::{SamplingContext, SamplingJob};
use crate::skeleton::{JointDef, Skeleton};
use crate::transform::Transform;
use glam::{Mat4, Quat, Vec3};
use proptest::prelude::*;

/// Largest `|a − b| / max(1, |b|)` over matching components.
pub(crate) fn rel_err(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f32::max)
}

/// Relative error of a pose's matrices: `max |aᵢⱼ − bᵢⱼ| / max(1, max |bᵢⱼ|)` over all of
/// them (a joint's f32 position is only as exact as its ancestors' larger ones).
pub(crate) fn mat_err(a: &[Mat4], b: &[Mat4]) -> f32 {
    let scale = b
        .iter()
        .flat_map(|m| m.to_cols_array())
        .fold(1.0f32, |m, v| m.max(v.abs()));
    let diff = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| x.to_cols_array().into_iter().zip(y.to_cols_array()))
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f32::max);
    diff / scale
}

/// Deterministic pseudo-random numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn quat(&mut self) -> Quat {
        let axis = Vec3::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5);
        Quat::from_axis_angle(axis.normalize_or(Vec3::X), self.next() * 6.2)
    }
}

/// A random tree of `n` joints (parents before children).
fn skeleton(n: usize, rng: &mut Lcg) -> Skeleton {
    let joints = (0..n)
        .map(|i| JointDef {
            name: format!("j{i}"),
            parent: (i > 0).then(|| (rng.next() * i as f32) as usize),
            rest: Transform {
                translation: Vec3::new(rng.next(), 1.0, rng.next() - 0.5),
                rotation: rng.quat(),
                scale: Vec3::ONE,
            },
        })
        .collect::<Vec<_>>();
    Skeleton::new(&joints).unwrap().0
}

/// A clip on some joints with random key times, spreads and interpolations.
fn clip(joints: usize, rng: &mut Lcg, spread: f32) -> Clip {
    let interp = |rng: &mut Lcg| match (rng.next() * 10.0) as u32 {
        0 => Interpolation::Step,
        1 => Interpolation::CubicSpline,
        _ => Interpolation::Linear,
    };
    let times = |rng: &mut Lcg| {
        let k = 1 + (rng.next() * 12.0) as usize;
        let mut t = 0.0;
        (0..k)
            .map(|_| {
                t += 0.01 + rng.next() * 0.2;
                t
            })
            .collect::<Vec<f32>>()
    };
    let mut rotations = Vec::new();
    let mut translations = Vec::new();
    let mut scales = Vec::new();
    for j in 0..joints as u32 {
        if rng.next() < 0.8 {
            let (times, interpolation) = (times(rng), interp(rng));
            let base = rng.quat();
            let mut vals: Vec<Quat> = times
                .iter()
                .map(|_| (base * Quat::from_rotation_z((rng.next() - 0.5) * spread)).normalize())
                .collect();
            if interpolation == Interpolation::CubicSpline {
                vals = vals
                    .iter()
                    .flat_map(|&q| {
                        [
                            Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                            q,
                            Quat::from_xyzw(0.01, 0.0, 0.0, 0.0),
                        ]
                    })
                    .collect();
            }
            rotations.push(Track::new("r", j, interpolation, times, vals, 1).unwrap());
        }
        if rng.next() < 0.4 {
            let (times, interpolation) = (times(rng), interp(rng));
            let per = if interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            let vals = (0..times.len() * per)
                .map(|_| Vec3::new(rng.next(), rng.next(), rng.next()) * 2.0)
                .collect();
            translations.push(Track::new("t", j, interpolation, times, vals, 1).unwrap());
        }
        if rng.next() < 0.2 {
            let times = times(rng);
            let vals = times
                .iter()
                .map(|_| Vec3::splat(0.5 + rng.next()))
                .collect();
            scales.push(Track::new("s", j, Interpolation::Linear, times, vals, 1).unwrap());
        }
    }
    Clip::new("random", translations, rotations, scales, Vec::new())
}

fn pose_values(p: &[Transform]) -> Vec<f32> {
    p.iter()
        .flat_map(|t| {
            let q = if t.rotation.w < 0.0 {
                -t.rotation
            } else {
                t.rotation
            };
            t.translation
                .to_array()
                .into_iter()
                .chain(q.to_array())
                .chain(t.scale.to_array())
        })
        .collect()
}

/// Kernel vs the lane-by-lane reference on the same SoaClip (lossless, and with every
/// channel 16-bit), and local-to-model of both.
fn check_clip(seed: u64, joints: usize, spread: f32) {
    let mut rng = Lcg(seed);
    let skel = skeleton(joints, &mut rng);
    let clip = clip(joints, &mut rng, spread);
    let lossless = SoaClip::from_clip(&clip, &skel).unwrap();
    let everything = crate::compress::CompressionSettings {
        error_threshold_cm: 1e9,
        ..Default::default()
    };
    let (quantized, report) = lossless.quantized(&skel, &everything).unwrap();
    assert_eq!(report.quantized, report.channels);
    for soa in [lossless, quantized] {
        check_layout(seed, &skel, &clip, &soa, &mut rng);
    }
}

fn check_layout(seed: u64, skel: &Skeleton, clip: &Clip, soa: &SoaClip, rng: &mut Lcg) {
    let joints = skel.joint_count();
    let (mut worst_pose, mut worst_model) = (0.0f32, 0.0f32);
    let mut out = vec![SoaTransform::IDENTITY; soa.group_count()];
    let mut aos = vec![Transform::IDENTITY; joints];
    let mut reference = vec![Transform::IDENTITY; joints];
    let (mut c1, mut c2) = (SoaCursor::default(), SoaCursor::default());
    let mut fast_model = vec![Mat4::IDENTITY; joints];
    let mut ref_model = vec![Mat4::IDENTITY; joints];
    for step in 0..120 {
        // Forward steps, then random seeks, and times past both ends.
        let t = if step < 60 {
            step as f32 / 50.0 * clip.duration - 0.05
        } else {
            rng.next() * (clip.duration + 0.2) - 0.1
        };
        sample_soa(soa, &mut c1, t, &mut out);
        sample_soa_reference(soa, &mut c2, t, &mut reference).unwrap();
        from_soa(&out, &mut aos);
        let e = rel_err(&pose_values(&aos), &pose_values(&reference));
        worst_pose = worst_pose.max(e);
        assert!(e <= 1e-6, "seed {seed} t {t}: pose error {e:e}");
        local_to_model(skel.parents(), &reference, Mat4::IDENTITY, &mut ref_model);
        for level in LEVELS {
            soa_local_to_model_at(level, skel.parents(), &out, Mat4::IDENTITY, &mut fast_model);
            let e = mat_err(&fast_model, &ref_model);
            worst_model = worst_model.max(e);
            assert!(e <= 1e-6, "seed {seed} t {t} {level:?}: model error {e:e}");
        }
    }
    if worst_pose > 0.0 || worst_model > 0.0 {
        eprintln!("seed {seed}: pose {worst_pose:e}, model {worst_model:e}");
    }
}

/// SoaClip sampling vs the source clip's scalar sampling (exact for STEP/LINEAR).
fn check_against_source(seed: u64, joints: usize) {
    let mut rng = Lcg(seed);
    let skel = skeleton(joints, &mut rng);
    let mut clip = clip(joints, &mut rng, 1.0);
    for t in &mut clip.rotations {
        if t.interpolation == Interpolation::CubicSpline {
            t.interpolation = Interpolation::Linear;
            t.values = t.values.chunks(3).map(|c| c[1]).collect();
        }
    }
    for t in &mut clip.translations {
        if t.interpolation == Interpolation::CubicSpline {
            t.interpolation = Interpolation::Linear;
            t.values = t.values.chunks(3).map(|c| c[1]).collect();
        }
    }
    let soa = SoaClip::from_clip(&clip, &skel).unwrap();
    let mut out = vec![SoaTransform::IDENTITY; soa.group_count()];
    let mut cursor = SoaCursor::default();
    let mut context = SamplingContext::new(&clip);
    let mut scalar = skel.rest_pose().to_vec();
    let (mut fast_model, mut ref_model) =
        (vec![Mat4::IDENTITY; joints], vec![Mat4::IDENTITY; joints]);
    for step in 0..200 {
        let t = step as f32 / 199.0 * (clip.duration + 0.1) - 0.05;
        sample_soa(&soa, &mut cursor, t, &mut out);
        SamplingJob {
            clip: &clip,
            context: &mut context,
            time: t,
            local: &mut scalar,
            weights: &mut [],
            weight_offsets: &[],
        }
        .run()
        .unwrap();
        local_to_model(skel.parents(), &scalar, Mat4::IDENTITY, &mut ref_model);
        for level in LEVELS {
            soa_local_to_model_at(level, skel.parents(), &out, Mat4::IDENTITY, &mut fast_model);
            let e = mat_err(&fast_model, &ref_model);
            // Two f32 evaluations of one curve (the source's key intervals vs the union's
            // sub-intervals) along chains up to 18 joints deep: rounding, not method, at 5e-6.
            assert!(
                e <= 5e-6,
                "seed {seed} t {t} {level:?}: model error vs source {e:e}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn kernel_matches_reference(seed in any::<u64>(), joints in 1usize..23, spread in 0.0f32..3.0) {
        check_clip(seed, joints, spread);
    }

    #[test]
    fn soa_clip_reproduces_linear_and_step_source(seed in any::<u64>(), joints in 1usize..19) {
        check_against_source(seed, joints);
    }

    #[test]
    fn soa_blend_matches_lerp_poses(seed in any::<u64>(), joints in 1usize..19, w in 0.0f32..=1.0) {
        let mut rng = Lcg(seed);
        let pose = |rng: &mut Lcg| -> Vec<Transform> {
            (0..joints)
                .map(|_| Transform {
                    translation: Vec3::new(rng.next(), rng.next(), rng.next()),
                    rotation: rng.quat(),
                    scale: Vec3::splat(0.5 + rng.next()),
                })
                .collect()
        };
        let (a, b) = (pose(&mut rng), pose(&mut rng));
        let mut expected = a.clone();
        lerp_poses(&a, &b, w, &mut expected).unwrap();
        let (mut sa, mut sb) = (vec![SoaTransform::IDENTITY; group_count(joints)], vec![SoaTransform::IDENTITY; group_count(joints)]);
        to_soa(&a, &mut sa);
        to_soa(&b, &mut sb);
        for level in [SimdLevel::Baseline, SimdLevel::Avx2Fma] {
            let mut so = sa.clone();
            lerp_soa_at(level, &sa, &sb, w, &mut so);
            let mut got = a.clone();
            from_soa(&so, &mut got);
            let e = rel_err(&pose_values(&got), &pose_values(&expected));
            prop_assert!(e <= 1e-6, "{level:?} blend error {e:e}");
            if level == SimdLevel::Baseline {
                // The baseline does lerp_poses's operations: its very values.
                prop_assert_eq!(&got, &expected);
            }
            if level == SimdLevel::Baseline {
                // The baseline does lerp_poses's operations: its very values.
                prop_assert_eq!(&got, &expected);
            }
        }
    }
}

#[test]
fn seeking_walks_at_most_a_few_samples() {
    // A long clip with irregular keys: every seek must land in the right interval.
    let mut rng = Lcg(7);
    let skel = skeleton(3, &mut rng);
    let mut t = 0.0;
    let times: Vec<f32> = (0..5000)
        .map(|_| {
            t += 0.001 + rng.next() * 0.05;
            t
        })
        .collect();
    let vals = times.iter().map(|_| rng.quat()).collect();
    let clip = Clip::new(
        "long",
        Vec::new(),
        vec![Track::new("r", 1, Interpolation::Linear, times.clone(), vals, 1).unwrap()],
        Vec::new(),
        Vec::new(),
    );
    let soa = SoaClip::from_clip(&clip, &skel).unwrap();
    let mut cursor = SoaCursor::default();
    for _ in 0..2000 {
        let t = rng.next() * clip.duration;
        let at = soa.locate(t, &mut cursor);
        let st = soa.sample_times();
        let inside = st[at.s0] <= t && t < st[at.s1];
        let clamped = at.s0 == at.s1 && (t <= st[0] || t >= st[st.len() - 1]);
        assert!(inside || clamped, "t {t}: {at:?}");
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut rng = Lcg(3);
    let skel = skeleton(2, &mut rng);
    let clip = clip(5, &mut rng, 1.0);
    assert!(matches!(
        SoaClip::from_clip(&clip, &skel),
        Err(SoaClipError::JointOutOfRange { .. })
    ));
    // Many distinct key times on a large skeleton: refused before anything is laid out.
    let big = skeleton(4000, &mut rng);
    let times: Vec<f32> = (0..70_000).map(|i| i as f32 * 1e-3).collect();
    let rotations = times.iter().map(|_| Quat::IDENTITY).collect();
    let long = Clip::new(
        "long",
        Vec::new(),
        vec![Track::new("r", 0, Interpolation::Linear, times, rotations, 1).unwrap()],
        Vec::new(),
        Vec::new(),
    );
    assert!(matches!(
        SoaClip::from_clip(&long, &big),
        Err(SoaClipError::TooLarge { .. })
    ));
    let clip = self::clip(2, &mut rng, 1.0);
    let soa = SoaClip::from_clip(&clip, &skel).unwrap();
    let mut out = vec![];
    let mut cursor = SoaCursor::default();
    let job = SoaSamplingJob {
        clip: &soa,
        cursor: &mut cursor,
        time: 0.0,
        output: &mut out,
    };
    assert!(job.validate().is_err());
    let mut out = vec![SoaTransform::IDENTITY; 1];
    let job = SoaSamplingJob {
        clip: &soa,
        cursor: &mut cursor,
        time: f32::NAN,
        output: &mut out,
    };
    assert!(job.validate().is_err());
    assert!(lerp_soa_poses(&out.clone(), &out.clone(), 1.5, &mut out).is_err());
}

/// Both SIMD levels (the baseline, and AVX2 + FMA where this CPU has it).
const LEVELS: [SimdLevel; 2] = [SimdLevel::Baseline, SimdLevel::Avx2Fma];

/// Model matrices in f64 from the same local pose: the exact value both f32 paths round.
fn model_f64(parents: &[u32], pose: &[Transform], root: Mat4) -> Vec<glam::DMat4> {
    let mut out: Vec<glam::DMat4> = Vec::with_capacity(pose.len());
    for (j, t) in pose.iter().enumerate() {
        let local = glam::DMat4::from_scale_rotation_translation(
            t.scale.as_dvec3(),
            t.rotation.as_dquat(),
            t.translation.as_dvec3(),
        );
        let parent = match parents[j] {
            crate::skeleton::NO_PARENT => root.as_dmat4(),
            p => out[p as usize],
        };
        out.push(parent * local);
    }
    out
}

/// [`mat_err`] against f64 matrices.
fn mat_err_f64(a: &[Mat4], b: &[glam::DMat4]) -> f64 {
    let scale = b
        .iter()
        .flat_map(|m| m.to_cols_array())
        .fold(1.0f64, |m, v| m.max(v.abs()));
    let diff = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| x.to_cols_array().into_iter().zip(y.to_cols_array()))
        .map(|(p, q)| (f64::from(p) - q).abs())
        .fold(0.0, f64::max);
    diff / scale
}

/// A skeleton with several roots and parents that are rarely the previous joint.
fn forest(n: usize, rng: &mut Lcg) -> Skeleton {
    let joints = (0..n)
        .map(|i| JointDef {
            name: format!("f{i}"),
            parent: (i % 7 != 0).then(|| (rng.next() * i as f32) as usize),
            rest: Transform::IDENTITY,
        })
        .collect::<Vec<_>>();
    Skeleton::new(&joints).unwrap().0
}

#[test]
fn local_to_model_matches_scalar_and_f64_at_every_level() {
    let mut rng = Lcg(11);
    let mut worst = [(0.0f32, 0.0f64); 2];
    for joints in [1usize, 2, 3, 4, 5, 7, 8, 22, 67, 68, 130] {
        for shape in 0..2 {
            let skel = if shape == 0 {
                skeleton(joints, &mut rng)
            } else {
                forest(joints, &mut rng)
            };
            let pose: Vec<Transform> = (0..joints)
                .map(|_| Transform {
                    translation: Vec3::new(rng.next(), rng.next(), rng.next()) * 2.0 - 1.0,
                    rotation: rng.quat(),
                    scale: Vec3::new(0.5 + rng.next(), 0.5 + rng.next(), 0.5 + rng.next()),
                })
                .collect();
            let mut soa = vec![SoaTransform::IDENTITY; group_count(joints)];
            to_soa(&pose, &mut soa);
            let root =
                Mat4::from_rotation_x(0.3) * Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0));
            let mut reference = vec![Mat4::IDENTITY; joints];
            local_to_model(skel.parents(), &pose, root, &mut reference);
            let exact = model_f64(skel.parents(), &pose, root);
            for (k, level) in LEVELS.into_iter().enumerate() {
                // Longer output buffers are fine; the extra matrices stay untouched.
                let mut fast = vec![Mat4::ZERO; joints + 1];
                soa_local_to_model_at(level, skel.parents(), &soa, root, &mut fast);
                assert_eq!(fast[joints], Mat4::ZERO);
                let e = mat_err(&fast[..joints], &reference);
                let e64 = mat_err_f64(&fast[..joints], &exact);
                worst[k] = (worst[k].0.max(e), worst[k].1.max(e64));
                assert!(e <= 1e-6, "{joints} joints {level:?}: {e:e} vs scalar");
                assert!(e64 <= 2e-6, "{joints} joints {level:?}: {e64:e} vs f64");
                if level == SimdLevel::Baseline {
                    // The baseline does the scalar path's operations: its very values.
                    assert_eq!(&fast[..joints], &reference[..], "{joints} joints");
                }
            }
        }
    }
    for (level, (e, e64)) in LEVELS.iter().zip(worst) {
        eprintln!(
            "{level:?} (runs as {:?}): vs scalar {e:e}, vs f64 {e64:e}",
            level.supported_or_baseline()
        );
    }
}

#[test]
fn affine_palette_matches_4x4_products_at_every_level() {
    let mut rng = Lcg(5);
    let n = 37;
    let model: Vec<Mat4> = (0..n)
        .map(|_| {
            Mat4::from_scale_rotation_translation(
                Vec3::new(0.5 + rng.next(), 0.5 + rng.next(), 0.5 + rng.next()),
                rng.quat(),
                Vec3::new(rng.next(), rng.next(), rng.next()) * 50.0,
            )
        })
        .collect();
    let joints: Vec<u32> = (0..23).map(|_| (rng.next() * n as f32) as u32).collect();
    let inverse_bind: Vec<Mat4> = joints
        .iter()
        .map(|_| Mat4::from_rotation_translation(rng.quat(), Vec3::splat(-20.0 * rng.next())))
        .collect();
    let skin =
        crate::skin::Skin::new("s".into(), joints.clone(), Some(inverse_bind.clone()), n).unwrap();
    let mut expected = vec![Mat4::IDENTITY; joints.len()];
    skin.skinning_matrices(&model, &mut expected).unwrap();
    for level in [SimdLevel::Baseline, SimdLevel::Avx2Fma] {
        let mut got = vec![Mat4::ZERO; joints.len()];
        affine_palette_at(level, &joints, &inverse_bind, &model, &mut got);
        let e = mat_err(&got, &expected);
        eprintln!(
            "{level:?} (runs as {:?}): {e:e}",
            level.supported_or_baseline()
        );
        assert!(e <= 1e-6, "{level:?}: {e:e}");
    }
    // A non-affine inverse bind is refused, not silently mis-multiplied.
    let mut projective = inverse_bind.clone();
    projective[3].x_axis.w = 0.5;
    let bad = crate::skin::Skin::new("p".into(), joints, Some(projective), n).unwrap();
    assert!(AffinePalette::new(&bad).is_err());
}

#[test]
fn runtime_data_is_send_and_sync() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<SoaClip>();
    send_sync::<SoaTransform>();
    send_sync::<SoaCursor>();
    send_sync::<crate::crowd::Crowd>();
    send_sync::<crate::animator::Animator>();
    send_sync::<crate::animator::Rig>();
    send_sync::<crate::skin_simd::SkinningStreams>();
    send_sync::<crate::Model>();
}

#[test]
fn degenerate_clips_sample_like_the_scalar_path() {
    let mut rng = Lcg(21);
    let skel = skeleton(6, &mut rng);
    let one_key = Track::new(
        "r",
        2,
        Interpolation::Linear,
        vec![0.5],
        vec![rng.quat()],
        1,
    )
    .unwrap();
    let step = Track::new(
        "t",
        3,
        Interpolation::Step,
        vec![0.0, 0.25, 0.5],
        vec![Vec3::X, Vec3::Y, Vec3::Z],
        1,
    )
    .unwrap();
    let clips = [
        Clip::new("empty", Vec::new(), Vec::new(), Vec::new(), Vec::new()),
        Clip::new("one key", Vec::new(), vec![one_key], Vec::new(), Vec::new()),
        Clip::new("step", vec![step], Vec::new(), Vec::new(), Vec::new()),
    ];
    for clip in &clips {
        let soa = SoaClip::from_clip(clip, &skel).unwrap();
        let mut out = vec![SoaTransform::IDENTITY; soa.group_count()];
        let mut aos = vec![Transform::IDENTITY; 6];
        let mut ctx = SamplingContext::new(clip);
        let mut scalar = skel.rest_pose().to_vec();
        let mut cursor = SoaCursor::default();
        for t in [-1.0, 0.0, 0.1, 0.25, 0.3, 0.5, 0.75, 10.0] {
            SoaSamplingJob {
                clip: &soa,
                cursor: &mut cursor,
                time: t,
                output: &mut out,
            }
            .run()
            .unwrap();
            SamplingJob {
                clip,
                context: &mut ctx,
                time: t,
                local: &mut scalar,
                weights: &mut [],
                weight_offsets: &[],
            }
            .run()
            .unwrap();
            from_soa(&out, &mut aos);
            let e = rel_err(&pose_values(&aos), &pose_values(&scalar));
            assert!(e <= 1e-6, "'{}' at {t}: {e:e}", clip.name);
        }
    }
}
