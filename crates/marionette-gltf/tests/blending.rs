//! Blending and synchronization on a real asset: the Fox (clips Survey, Walk 0.708 s,
//! Run 1.16 s). Results are printed with `--nocapture`.

use glam::{Mat4, Vec3};
use marionette_core::{
    lerp_poses, BlendJob, BlendLayer, CrossFade, FadeCurve, JointAccum, JointMask, LoopMode, Model,
    Playback, SamplingContext, SamplingJob, SyncGroup, Transform, DEFAULT_BLEND_THRESHOLD,
};
use std::path::PathBuf;

fn fox() -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/gltf/Fox.glb");
    marionette_gltf::load(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .model
}

fn clip(model: &Model, name: &str) -> usize {
    model
        .find_clip(name)
        .unwrap_or_else(|| panic!("no clip {name}"))
}

/// Local pose of `clip` at clip-local `time` over the rest pose.
fn local_pose(model: &Model, clip: usize, time: f32) -> Vec<Transform> {
    let clip = &model.clips[clip];
    let mut local = model.rest_local().to_vec();
    let mut weights = model.rest_weights().to_vec();
    SamplingJob {
        clip,
        context: &mut SamplingContext::new(clip),
        time,
        local: &mut local,
        weights: &mut weights,
        weight_offsets: model.weight_offsets(),
    }
    .run()
    .unwrap();
    local
}

fn model_space(model: &Model, local: &[Transform]) -> Vec<Mat4> {
    let mut out = vec![Mat4::IDENTITY; local.len()];
    marionette_core::local_to_model::local_to_model(
        model.skeleton.parents(),
        local,
        Mat4::IDENTITY,
        &mut out,
    );
    out
}

fn blend(model: &Model, layers: &[BlendLayer<'_>]) -> Vec<Transform> {
    let n = model.skeleton.joint_count();
    let mut out = vec![Transform::IDENTITY; n];
    let mut scratch = vec![JointAccum::default(); n];
    BlendJob {
        layers,
        additive: &[],
        rest: model.rest_local(),
        threshold: DEFAULT_BLEND_THRESHOLD,
        scratch: &mut scratch,
        output: &mut out,
    }
    .run()
    .unwrap();
    out
}

/// The documented rule computed independently in f64: weighted mean of T and S, rotation
/// summed in the first's hemisphere then normalized.
fn formula(
    a: &Transform,
    b: &Transform,
    wa: f64,
    wb: f64,
) -> (glam::DVec3, glam::DQuat, glam::DVec3) {
    let (qa, qb) = (a.rotation.as_dquat(), b.rotation.as_dquat());
    let qb = if qa.dot(qb) < 0.0 { -qb } else { qb };
    let sum = wa + wb;
    let q = glam::DQuat::from_vec4((glam::DVec4::from(qa) * wa + glam::DVec4::from(qb) * wb) / sum)
        .normalize();
    (
        (a.translation.as_dvec3() * wa + b.translation.as_dvec3() * wb) / sum,
        q,
        (a.scale.as_dvec3() * wa + b.scale.as_dvec3() * wb) / sum,
    )
}

/// Rotation angle between two quaternions, radians (atan2 form: exact for tiny angles).
fn angle(p: glam::DQuat, q: glam::DQuat) -> f64 {
    let q = if p.dot(q) < 0.0 { -q } else { q };
    let (p, q) = (glam::DVec4::from(p), glam::DVec4::from(q));
    4.0 * (p - q).length().atan2((p + q).length())
}

#[test]
fn fifty_fifty_blend_matches_the_formula_on_fox_clips() {
    let model = fox();
    let (walk, run) = (clip(&model, "Walk"), clip(&model, "Run"));
    let mut worst = (0.0f64, 0.0f64);
    for &(tw, tr) in &[(0.0, 0.0), (0.2, 0.5), (0.5, 1.0), (0.708, 1.16)] {
        let a = local_pose(&model, walk, tw);
        let b = local_pose(&model, run, tr);
        for (wa, wb) in [(0.5f32, 0.5f32), (1.0, 1.0), (0.25, 0.75)] {
            let out = blend(
                &model,
                &[
                    BlendLayer {
                        local: &a,
                        weight: wa,
                        mask: None,
                    },
                    BlendLayer {
                        local: &b,
                        weight: wb,
                        mask: None,
                    },
                ],
            );
            for j in 0..a.len() {
                let (t, q, s) = formula(&a[j], &b[j], f64::from(wa), f64::from(wb));
                let o = &out[j];
                let dt = (o.translation.as_dvec3() - t)
                    .length()
                    .max((o.scale.as_dvec3() - s).length());
                let dq = angle(o.rotation.as_dquat(), q);
                worst = (worst.0.max(dt), worst.1.max(dq));
            }
        }
        // lerp_poses at 0.5 is the same blend.
        let mut l = vec![Transform::IDENTITY; a.len()];
        lerp_poses(&a, &b, 0.5, &mut l).unwrap();
        let out = blend(
            &model,
            &[
                BlendLayer {
                    local: &a,
                    weight: 0.5,
                    mask: None,
                },
                BlendLayer {
                    local: &b,
                    weight: 0.5,
                    mask: None,
                },
            ],
        );
        for j in 0..a.len() {
            assert!(l[j].translation.abs_diff_eq(out[j].translation, 1e-4));
            // f64 angle: f32 `angle_between` is acos-limited to ~1e-3 near zero.
            assert!(angle(l[j].rotation.as_dquat(), out[j].rotation.as_dquat()) < 1e-5);
        }
    }
    println!(
        "Fox Walk/Run blend vs f64 formula: translation/scale {:.2e}, rotation {:.2e} rad",
        worst.0, worst.1
    );
    // Fox translations are tens of units: allow f32 rounding of the accumulation.
    assert!(worst.0 < 1e-3, "{worst:?}");
    assert!(worst.1 < 1e-3, "{worst:?}");
}

/// Model-space positions of the two hind feet.
fn feet(model: &Model, local: &[Transform]) -> [Vec3; 2] {
    let m = model_space(model, local);
    ["b_LeftFoot02_018", "b_RightFoot02_022"].map(|name| {
        let j = model
            .skeleton
            .find_by_name(name)
            .unwrap_or_else(|| panic!("no joint {name}"));
        m[j as usize].w_axis.truncate()
    })
}

fn dist(a: [Vec3; 2], b: [Vec3; 2]) -> f32 {
    a[0].distance(b[0]).max(a[1].distance(b[1]))
}

/// Per frame of a 1.5 s Walk→Run cross-fade: (distance between the two clips' feet at the
/// times they are sampled, distance of the blended feet to the nearer clip's, to the farther).
fn fade(model: &Model, synced: bool) -> Vec<(f32, f32, f32)> {
    let (walk, run) = (clip(model, "Walk"), clip(model, "Run"));
    let d = [
        f64::from(model.clips[walk].duration),
        f64::from(model.clips[run].duration),
    ];
    let fade = CrossFade::new(0.5, 1.5, FadeCurve::SmoothStep).unwrap();
    let walk_pb = Playback::new(d[0], 0.0, 1.0, LoopMode::Repeat, None).unwrap();
    // Unsynced: Run starts at Walk's phase when the fade starts, then runs at its own rate.
    let start = marionette_core::phase_matched_start_secs(&walk_pb, 0.5, d[1], 1.0).unwrap();
    let run_pb = Playback::new(d[1], start, 1.0, LoopMode::Repeat, None).unwrap();
    let mut group = SyncGroup::at_ratio(walk_pb.ratio(0.5).unwrap()).unwrap();
    let dt = 1.0 / 60.0;
    let mut out = Vec::new();
    for frame in 1..=90 {
        let t = 0.5 + frame as f64 * dt;
        let w = fade.target_weight(t).unwrap() as f32;
        let (tw, tr) = if synced {
            group.advance(dt, &[1.0 - w, w], &d).unwrap();
            (group.local_secs(d[0]), group.local_secs(d[1]))
        } else {
            (
                walk_pb.local_secs(t).unwrap(),
                run_pb.local_secs(t).unwrap(),
            )
        };
        let a = local_pose(model, walk, tw as f32);
        let b = local_pose(model, run, tr as f32);
        let blended = blend(
            model,
            &[
                BlendLayer {
                    local: &a,
                    weight: 1.0 - w,
                    mask: None,
                },
                BlendLayer {
                    local: &b,
                    weight: w,
                    mask: None,
                },
            ],
        );
        let (fa, fb, fx) = (feet(model, &a), feet(model, &b), feet(model, &blended));
        let (da, db) = (dist(fx, fa), dist(fx, fb));
        out.push((dist(fa, fb), da.min(db), da.max(db)));
    }
    out
}

#[test]
fn walk_run_cross_fade_with_phase_sync_keeps_feet_in_step() {
    let model = fox();
    let max = |v: &[(f32, f32, f32)], f: fn(&(f32, f32, f32)) -> f32| {
        v.iter().map(f).fold(0.0f32, f32::max)
    };
    let synced = fade(&model, true);
    let unsynced = fade(&model, false);
    // Leg length for scale: hip to foot in the rest pose.
    let rest = feet(&model, model.rest_local());
    let hip = model_space(&model, model.rest_local())
        [model.skeleton.find_by_name("b_Hip_01").unwrap() as usize]
        .w_axis
        .truncate();
    let leg = rest[0].distance(hip);
    let (s_sep, s_far) = (max(&synced, |x| x.0), max(&synced, |x| x.2));
    let (u_sep, u_far) = (max(&unsynced, |x| x.0), max(&unsynced, |x| x.2));
    println!("Fox leg length {leg:.1} units");
    println!(
        "synced:   Walk/Run feet apart at most {s_sep:.2} ({:.0}% of leg), blended feet to the farther clip's at most {s_far:.2}",
        100.0 * s_sep / leg
    );
    println!(
        "unsynced: Walk/Run feet apart at most {u_sep:.2} ({:.0}% of leg), blended feet to the farther clip's at most {u_far:.2}",
        100.0 * u_sep / leg
    );
    let mean = |v: &[(f32, f32, f32)]| v.iter().map(|x| x.0).sum::<f32>() / v.len() as f32;
    let (s_mean, u_mean) = (mean(&synced), mean(&unsynced));
    // The gaits' own difference: the largest distance between Walk's and Run's feet at
    // the same phase, over the whole cycle (sampled finely).
    let (walk, run) = (clip(&model, "Walk"), clip(&model, "Run"));
    let d = [model.clips[walk].duration, model.clips[run].duration];
    let in_phase = (0..240)
        .map(|i| {
            let u = i as f32 / 240.0;
            dist(
                feet(&model, &local_pose(&model, walk, u * d[0])),
                feet(&model, &local_pose(&model, run, u * d[1])),
            )
        })
        .fold(0.0f32, f32::max);
    println!("mean feet apart: synced {s_mean:.2}, unsynced {u_mean:.2}; gaits differ by up to {in_phase:.2} at equal phase");
    // In step: synced, the clips are always at the same phase, so their feet are never
    // further apart than the gaits themselves differ; the blended feet stay between the
    // two clips' feet. Unsynced, the clips drift out of phase and the feet part further.
    assert!(
        s_sep <= in_phase * 1.01,
        "synced {s_sep} > gait difference {in_phase}"
    );
    assert!(
        s_far <= s_sep * 1.05,
        "blend leaves the span of its inputs: {s_far} > {s_sep}"
    );
    assert!(
        u_sep > in_phase * 1.2,
        "unsynced {u_sep} should drift past {in_phase}"
    );
    assert!(
        s_mean < 0.8 * u_mean,
        "synced mean {s_mean} vs unsynced mean {u_mean}"
    );
    let _ = u_far;
}

#[test]
fn masked_blend_keeps_joints_outside_the_mask_on_the_fox() {
    let model = fox();
    let (walk, survey) = (clip(&model, "Walk"), clip(&model, "Survey"));
    let a = local_pose(&model, walk, 0.3);
    let b = local_pose(&model, survey, 1.0);
    let mask = JointMask::subtree_by_name(&model.skeleton, "b_Neck_04").unwrap();
    let out = blend(
        &model,
        &[
            BlendLayer {
                local: &a,
                weight: 1.0,
                mask: None,
            },
            BlendLayer {
                local: &b,
                weight: 1.0,
                mask: Some(&mask),
            },
        ],
    );
    let mut inside = 0;
    for j in 0..a.len() {
        if mask.weights()[j] == 0.0 {
            assert_eq!(
                out[j],
                a[j],
                "joint {j} {} outside the mask",
                model.skeleton.names()[j]
            );
        } else {
            inside += 1;
        }
    }
    assert!(inside >= 2, "neck and head are inside");
    assert!(JointMask::subtree_by_name(&model.skeleton, "b_Tail_99").is_err());
}

#[test]
fn additive_of_the_reference_pose_is_identity_on_the_fox() {
    let model = fox();
    let walk = clip(&model, "Walk");
    let reference = local_pose(&model, walk, 0.0);
    let diff = marionette_core::difference_clip(&model.clips[walk], &reference).unwrap();
    let mut diff_model_clip = model.clone();
    diff_model_clip.clips.push(diff);
    let diff_index = diff_model_clip.clips.len() - 1;
    let base = local_pose(&model, clip(&model, "Survey"), 0.8);
    // Delta at time 0 is identity (the clip's own first frame is the reference).
    let mut delta = vec![Transform::IDENTITY; base.len()];
    let c = &diff_model_clip.clips[diff_index];
    SamplingJob {
        clip: c,
        context: &mut SamplingContext::new(c),
        time: 0.0,
        local: &mut delta,
        weights: &mut [],
        weight_offsets: &[],
    }
    .run()
    .unwrap();
    let n = base.len();
    let mut out = vec![Transform::IDENTITY; n];
    let mut scratch = vec![JointAccum::default(); n];
    BlendJob {
        layers: &[BlendLayer {
            local: &base,
            weight: 1.0,
            mask: None,
        }],
        additive: &[marionette_core::AdditiveLayer {
            delta: &delta,
            weight: 1.0,
            mask: None,
        }],
        rest: model.rest_local(),
        threshold: DEFAULT_BLEND_THRESHOLD,
        scratch: &mut scratch,
        output: &mut out,
    }
    .run()
    .unwrap();
    let mut worst = 0.0f32;
    for j in 0..n {
        worst = worst.max(out[j].translation.distance(base[j].translation));
        let rad = angle(out[j].rotation.as_dquat(), base[j].rotation.as_dquat()) as f32;
        worst = worst
            .max(rad)
            .max((out[j].scale - base[j].scale).abs().max_element());
    }
    println!("additive of reference on Fox Survey: max deviation {worst:.2e} (units / rad)");
    assert!(worst < 1e-4, "{worst}");
}

#[test]
fn a_fox_sample_after_24_hours_matches_the_first_loop() {
    let model = fox();
    let walk = clip(&model, "Walk");
    let d = f64::from(model.clips[walk].duration);
    let pb = Playback::new(d, 0.0, 1.0, LoopMode::Repeat, None).unwrap();
    let loops = (86_400.0 / d).floor();
    for local in [0.0, 0.1, 0.35, 0.7] {
        let t = loops * d + local;
        let l = pb.local_secs(t).unwrap();
        assert!((l - local).abs() < 1e-9, "{l} vs {local}");
        let late = local_pose(&model, walk, l as f32);
        let early = local_pose(&model, walk, local as f32);
        assert_eq!(late, early, "at {local} s after a day");
    }
}
