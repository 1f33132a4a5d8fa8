//! The animator (the shipped SoA path) against the scalar reference and against the rules
//! it promises: continuity across cross-fades and interrupted fades, inertialization,
//! root motion, events. Tolerances are stated per test.

use std::sync::Arc;

use glam::Mat4;
use marionette_core::animator::{Animator, LayerSpec, MotionId, Play, Rig, SyncMode, Transition};
use marionette_core::blend::{BlendJob, BlendLayer, JointAccum, JointMask};
use marionette_core::crossfade::FadeCurve;
use marionette_core::{Model, SamplingContext, DEFAULT_BLEND_THRESHOLD};

fn load(path: &str) -> Arc<Model> {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    Arc::new(marionette_gltf::load(dir.join(path)).unwrap().model)
}

fn rig(model: &Arc<Model>) -> Arc<Rig> {
    Arc::new(Rig::new(model.clone()).unwrap())
}

/// `max(1, max |bᵢⱼ|)`.
fn magnitude(b: &[Mat4]) -> f32 {
    b.iter()
        .flat_map(|m| m.to_cols_array())
        .fold(1.0f32, |m, v| m.max(v.abs()))
}

/// `max |aᵢⱼ − bᵢⱼ| / max(1, max |bᵢⱼ|)`.
fn rel_err(a: &[Mat4], b: &[Mat4]) -> f32 {
    abs_err(a, b) / magnitude(b)
}

fn abs_err(a: &[Mat4], b: &[Mat4]) -> f32 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.to_cols_array().into_iter().zip(y.to_cols_array()))
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f32::max)
}

/// Largest joint displacement between two sets of model matrices.
fn max_joint_move(a: &[Mat4], b: &[Mat4]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.w_axis - y.w_axis).truncate().length())
        .fold(0.0, f32::max)
}

/// The most any clip of the model moves any joint in `step` seconds (sampled every `step`).
fn clips_max_motion(model: &Model, step: f64) -> f32 {
    let mut worst = 0.0f32;
    let mut a = model.pose_buffers();
    let mut b = model.pose_buffers();
    for (c, clip) in model.clips.iter().enumerate() {
        let mut ctx = SamplingContext::new(clip);
        let n = (f64::from(clip.duration) / step) as usize;
        model.evaluate_clip(c, &mut ctx, 0.0, &mut a).unwrap();
        for i in 1..=n {
            model
                .evaluate_clip(c, &mut ctx, (i as f64 * step) as f32, &mut b)
                .unwrap();
            worst = worst.max(max_joint_move(&a.model, &b.model));
            std::mem::swap(&mut a, &mut b);
        }
    }
    worst
}

#[test]
fn one_clip_equals_the_scalar_path() {
    let model = load("gltf/Fox.glb");
    let rig = rig(&model);
    for clip in 0..model.clips.len() {
        let mut a = Animator::with_base_layer(rig.clone()).unwrap();
        a.play(0, MotionId(clip as u32), &Play::once()).unwrap();
        let mut buffers = model.pose_buffers();
        let mut ctx = SamplingContext::new(&model.clips[clip]);
        let d = f64::from(model.clips[clip].duration);
        let mut t = 0.0;
        while t <= d {
            model
                .evaluate_clip(clip, &mut ctx, t as f32, &mut buffers)
                .unwrap();
            let e = rel_err(a.model_matrices(), &buffers.model);
            assert!(e < 1e-6, "clip {clip} t {t}: model matrices {e}");
            // A palette cancels the bind pose: relative to the model matrices' magnitude.
            let p = abs_err(a.palette(0), &buffers.palettes[0]) / magnitude(&buffers.model);
            assert!(p < 1e-6, "clip {clip} t {t}: palette {p}");
            a.update(1.0 / 60.0);
            t += 1.0 / 60.0;
        }
    }
}

#[test]
fn masked_override_layer_equals_blend_job() {
    let model = load("gltf/Fox.glb");
    let rig = rig(&model);
    let skeleton = &model.skeleton;
    let neck = skeleton.find_by_name("b_Neck_04").expect("Fox has a neck");
    let mask = JointMask::subtree(skeleton, neck, 1.0, 0.0).unwrap();
    let mut a = Animator::new(
        rig.clone(),
        &[
            LayerSpec::base("base"),
            LayerSpec::masked("upper", 0.6, mask.clone()),
        ],
    )
    .unwrap();
    a.play(0, MotionId(1), &Play::repeat(1.0)).unwrap();
    a.play(1, MotionId(0), &Play::repeat(1.0)).unwrap();
    let (mut walk, mut survey) = (model.pose_buffers(), model.pose_buffers());
    let mut out = model.pose_buffers();
    let n = skeleton.joint_count();
    for step in 1..50 {
        a.update(0.037);
        let t = step as f32 * 0.037;
        let mut c1 = SamplingContext::new(&model.clips[1]);
        let mut c0 = SamplingContext::new(&model.clips[0]);
        model
            .evaluate_clip(1, &mut c1, t % model.clips[1].duration, &mut walk)
            .unwrap();
        model
            .evaluate_clip(0, &mut c0, t % model.clips[0].duration, &mut survey)
            .unwrap();
        // Reference: lerp(walk, survey, 0.6·mask) per joint = BlendJob with weights
        // (1 − 0.6·m, 0.6·m).
        let upper: Vec<f32> = mask.weights().iter().map(|m| 0.6 * m).collect();
        let lower: Vec<f32> = upper.iter().map(|w| 1.0 - w).collect();
        let (mu, ml) = (
            JointMask::new(upper).unwrap(),
            JointMask::new(lower).unwrap(),
        );
        let layers = [
            BlendLayer {
                local: &walk.local,
                weight: 1.0,
                mask: Some(&ml),
            },
            BlendLayer {
                local: &survey.local,
                weight: 1.0,
                mask: Some(&mu),
            },
        ];
        let mut scratch = vec![JointAccum::default(); n];
        BlendJob {
            layers: &layers,
            additive: &[],
            rest: model.rest_local(),
            threshold: DEFAULT_BLEND_THRESHOLD,
            scratch: &mut scratch,
            output: &mut out.local,
        }
        .run()
        .unwrap();
        model.finish_pose(&mut out).unwrap();
        let e = rel_err(a.model_matrices(), &out.model);
        assert!(e < 2e-6, "t {t}: {e}");
    }
}

/// Drives `a` in 1 ms steps for `secs`, calling `at(ms)` before each step, and returns the
/// largest joint jump between consecutive updates.
fn largest_jump(a: &mut Animator, secs: f64, mut at: impl FnMut(&mut Animator, usize)) -> f32 {
    let mut prev = a.model_matrices().to_vec();
    let mut worst = 0.0f32;
    for ms in 0..(secs * 1000.0) as usize {
        at(a, ms);
        a.update(0.001);
        worst = worst.max(max_joint_move(&prev, a.model_matrices()));
        prev.copy_from_slice(a.model_matrices());
    }
    worst
}

#[test]
fn cross_fades_and_interrupted_fades_are_continuous() {
    let model = load("gltf/Fox.glb");
    let rig = rig(&model);
    let bound = 1.5 * clips_max_motion(&model, 0.001);
    let (survey, walk, run) = (MotionId(0), MotionId(1), MotionId(2));
    for (sync, mode) in [
        (SyncMode::None, Transition::cross_fade(0.3)),
        (SyncMode::Phase, Transition::cross_fade(0.3)),
        (SyncMode::None, Transition::inertialize(0.3)),
        (SyncMode::Phase, Transition::inertialize(0.3)),
    ] {
        let mut a = Animator::with_base_layer(rig.clone()).unwrap();
        a.play(0, walk, &Play::repeat(1.0)).unwrap();
        let t = mode.synced(sync).with_curve(FadeCurve::SmoothStep);
        let jump = largest_jump(&mut a, 2.0, |a, ms| match ms {
            500 => a.transition(0, run, &Play::default(), &t).unwrap(),
            // (A → B) → C while A → B is half-way.
            650 => a.transition(0, survey, &Play::default(), &t).unwrap(),
            // And back before that one ends.
            800 => a.transition(0, walk, &Play::default(), &t).unwrap(),
            _ => {}
        });
        println!(
            "{sync:?} {:?}: largest 1 ms jump {jump:.4} (bound {bound:.4})",
            t.mode
        );
        assert!(
            jump <= bound,
            "{sync:?} {:?}: jump {jump} > 1.5 × clips' own {}",
            t.mode,
            bound / 1.5
        );
    }
    // The measure sees a pop: a cut from Walk to Survey jumps far past the bound.
    let mut a = Animator::with_base_layer(rig.clone()).unwrap();
    a.play(0, walk, &Play::repeat(1.0)).unwrap();
    let jump = largest_jump(&mut a, 1.0, |a, ms| {
        if ms == 500 {
            a.play(0, survey, &Play::default()).unwrap();
        }
    });
    println!("cut: largest 1 ms jump {jump:.4}");
    assert!(jump > 5.0 * bound, "a cut jumps {jump}, bound {bound}");
}
