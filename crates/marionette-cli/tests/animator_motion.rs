//! Root motion, inertialization and events of the animator on real assets (Fox's Walk and
//! CMU 131_03, a walk that travels ~58 units), checked against the scalar path and
//! independent arithmetic.

use std::sync::Arc;

use glam::{DMat4, DVec3, Mat4};
use marionette_core::animator::root_motion::yaw;
use marionette_core::animator::{Animator, MotionId, Play, Rig, RootMotionSettings, Transition};
use marionette_core::events::ClipEvent;
use marionette_core::{LoopMode, Model, SamplingContext};

fn assets() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

fn fox() -> Arc<Model> {
    Arc::new(
        marionette_gltf::load(assets().join("gltf/Fox.glb"))
            .unwrap()
            .model,
    )
}

fn walk_131() -> Arc<Model> {
    Arc::new(marionette_bvh::load_model(&assets().join("bvh/131_03.bvh")).unwrap())
}

/// Model matrix of `joint` in the scalar reference at clip-local `t`.
fn reference_root(model: &Model, clip: usize, joint: usize, t: f32) -> DMat4 {
    let mut b = model.pose_buffers();
    let mut ctx = SamplingContext::new(&model.clips[clip]);
    model.evaluate_clip(clip, &mut ctx, t, &mut b).unwrap();
    b.model[joint].as_dmat4()
}

/// Horizontal translation + yaw of a model matrix, as a rigid f64 matrix.
fn extracted(m: &DMat4) -> DMat4 {
    let (_, q, t) = m.to_scale_rotation_translation();
    let q = yaw(q.as_quat()).as_dquat();
    DMat4::from_rotation_translation(q, DVec3::new(t.x, 0.0, t.z))
}

/// Size of the character: the extent of its joints in the rest pose.
fn size(model: &Model) -> f64 {
    let b = model.pose_buffers();
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    for m in &b.model {
        let p = m.w_axis.truncate().as_dvec3();
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (hi - lo).length()
}

fn accumulated(a: &Animator) -> DMat4 {
    let t = a.root_motion_total();
    DMat4::from_rotation_translation(t.rotation, t.translation)
}

fn check_root_motion(model: Arc<Model>, joint_name: &str, fps: f64) {
    let joint = model.skeleton.find_by_name(joint_name).unwrap();
    let mut rig = Rig::new(model.clone()).unwrap();
    rig.set_root_motion(RootMotionSettings::new(joint)).unwrap();
    let rig = Arc::new(rig);
    let clip = model.find_clip("Walk").unwrap_or(0);
    let d = model.clips[clip].duration;
    let j = joint as usize;
    // One loop's motion, from the scalar path: L = E(d) · E(0)⁻¹.
    let e0 = extracted(&reference_root(&model, clip, j, 0.0));
    let loop_motion = extracted(&reference_root(&model, clip, j, d)) * e0.inverse();
    let size = size(&model);
    let mut a = Animator::with_base_layer(rig.clone()).unwrap();
    a.play(0, MotionId(clip as u32), &Play::repeat(1.0))
        .unwrap();
    let steps = (5.0 * f64::from(d) * fps).round() as usize;
    let mut worst = 0.0f64;
    for s in 1..=steps {
        a.update(1.0 / fps);
        let t = s as f64 / fps;
        let k = (t / f64::from(d)).floor();
        let local = (t - k * f64::from(d)) as f32;
        // Extracted + remaining = original, continued loop after loop: Lᵏ · R(local).
        let expected =
            loop_motion_pow(&loop_motion, k as i32) * reference_root(&model, clip, j, local);
        let got = accumulated(&a) * a.model_matrices()[j].as_dmat4();
        let e = (got.w_axis - expected.w_axis).truncate().length() / size;
        let r = (got.x_axis - expected.x_axis)
            .length()
            .max((got.z_axis - expected.z_axis).length());
        worst = worst.max(e).max(r / 1e2);
        assert!(
            e < 1e-5 && r < 1e-3,
            "{joint_name} t {t}: position {e} of the size, axes {r}"
        );
    }
    // k loops = k × one loop.
    let mut b = Animator::with_base_layer(rig.clone()).unwrap();
    b.play(0, MotionId(clip as u32), &Play::repeat(1.0))
        .unwrap();
    for _ in 0..5 {
        b.update(f64::from(d));
    }
    let five = accumulated(&b);
    let expected = loop_motion_pow(&loop_motion, 5);
    let e = (five.w_axis - expected.w_axis).truncate().length() / size;
    assert!(e < 1e-5, "5 loops: {e} of the size");
    // Rate −1 from the end negates one loop.
    let mut c = Animator::with_base_layer(rig).unwrap();
    c.play(0, MotionId(clip as u32), &Play::repeat(-1.0))
        .unwrap();
    c.update(f64::from(d));
    let back = accumulated(&c);
    let expected = loop_motion.inverse();
    let e = (back.w_axis - expected.w_axis).truncate().length() / size;
    assert!(e < 1e-5, "rate -1: {e} of the size");
    println!(
        "{joint_name}: one loop moves {:.3} units (size {size:.1}); worst identity error {worst:.2e} of the size",
        loop_motion.w_axis.truncate().length()
    );
}

fn loop_motion_pow(l: &DMat4, k: i32) -> DMat4 {
    let mut m = DMat4::IDENTITY;
    for _ in 0..k {
        m *= *l;
    }
    m
}

#[test]
fn root_motion_extracted_plus_remaining_is_the_original() {
    check_root_motion(fox(), "b_Hip_01", 60.0);
    check_root_motion(walk_131(), "Hips", 120.0);
}

#[test]
fn inertialization_starts_as_the_source_and_ends_as_the_target() {
    let model = fox();
    let rig = Arc::new(Rig::new(model.clone()).unwrap());
    let (walk, run) = (MotionId(1), MotionId(2));
    let t0_steps = 300; // 0.3 s at 1 ms
    let h = 0.001;
    let mut a = Animator::with_base_layer(rig.clone()).unwrap();
    let mut source = Animator::with_base_layer(rig.clone()).unwrap();
    let mut target = Animator::with_base_layer(rig.clone()).unwrap();
    a.play(0, walk, &Play::repeat(1.0)).unwrap();
    source.play(0, walk, &Play::repeat(1.0)).unwrap();
    for _ in 0..t0_steps {
        a.update(h);
        source.update(h);
    }
    let before: Vec<Mat4> = a.model_matrices().to_vec();
    a.transition(0, run, &Play::repeat(1.0), &Transition::inertialize(0.25))
        .unwrap();
    target.play(0, run, &Play::repeat(1.0)).unwrap();
    let scale = before
        .iter()
        .map(|m| m.w_axis.truncate().length())
        .fold(1.0f32, f32::max);
    // At the start: the source's pose.
    let start = a
        .model_matrices()
        .iter()
        .zip(&before)
        .map(|(x, y)| (x.w_axis - y.w_axis).truncate().length())
        .fold(0.0, f32::max)
        / scale;
    assert!(
        start < 1e-5,
        "pose at the start differs by {start} of the size"
    );
    // Velocity at the start: the source's. Estimated on both by Richardson extrapolation
    // of forward differences, `2·D(h/2) − D(h)` (error O(h²), so the decay's own
    // acceleration does not show up as a velocity difference).
    let velocity = |x: &Animator| -> Vec<glam::Vec3> {
        let p0: Vec<glam::Vec3> = x
            .model_matrices()
            .iter()
            .map(|m| m.w_axis.truncate())
            .collect();
        let at = |dt: f64| -> Vec<glam::Vec3> {
            let mut c = x.clone();
            c.update(dt);
            c.model_matrices()
                .iter()
                .map(|m| m.w_axis.truncate())
                .collect()
        };
        let (full, half) = (at(h), at(h / 2.0));
        p0.iter()
            .zip(full.iter().zip(&half))
            .map(|(p, (f, hh))| 2.0 * (*hh - *p) / (h as f32 / 2.0) - (*f - *p) / h as f32)
            .collect()
    };
    let (va, vs) = (velocity(&a), velocity(&source));
    let v_err = va
        .iter()
        .zip(&vs)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f32::max);
    let speed = vs.iter().map(|v| v.length()).fold(0.0, f32::max);
    println!("velocity at the start differs by {v_err:.4} units/s (source's fastest joint {speed:.1} units/s)");
    // Measured 2.4e-4 of the fastest joint's speed: the f32 floor of a 1 ms difference
    // quotient on positions of ~100 units.
    assert!(
        v_err < 1e-3 * speed,
        "velocity at the start differs by {v_err} units/s (speed {speed})"
    );
    a.update(h);
    source.update(h);
    // From the blend time on: exactly the target's.
    target.update(h);
    for step in 2..=400 {
        a.update(h);
        target.update(h);
        if step >= 250 {
            assert_eq!(a.model_matrices(), target.model_matrices(), "step {step}");
        }
    }
}

#[test]
fn events_fire_exactly_once_across_loops_reverse_and_fades() {
    let model = fox();
    let mut rig = Rig::new(model.clone()).unwrap();
    let ev = |name: &str, t: f64| ClipEvent {
        name: name.into(),
        time_secs: t,
    };
    rig.set_events(1, vec![ev("step_l", 0.1), ev("step_r", 0.45)])
        .unwrap();
    rig.set_events(2, vec![ev("run_step", 0.3)]).unwrap();
    let rig = Arc::new(rig);
    let (walk, run) = (MotionId(1), MotionId(2));
    let dw = f64::from(model.clips[1].duration);
    let dr = f64::from(model.clips[2].duration);
    // Forward, uneven steps: each event once per loop.
    for steps in [1.0 / 60.0, 0.013, 0.25, 1.7] {
        let mut a = Animator::with_base_layer(rig.clone()).unwrap();
        a.play(0, walk, &Play::repeat(1.0)).unwrap();
        let mut names = Vec::new();
        let mut t = 0.0;
        while t + steps <= 10.0 * dw + 1e-9 {
            a.update(steps);
            t += steps;
            names.extend(a.events().iter().map(|e| a.event_name(e).to_string()));
        }
        let loops = (t / dw).floor() as usize;
        let count = |n: &str| names.iter().filter(|x| *x == n).count();
        // Occurrences in (0, t]: at 0.1 + k·d and 0.45 + k·d.
        let expect = |e: f64| ((t - e) / dw).floor() as usize + 1;
        assert_eq!(count("step_l"), expect(0.1), "dt {steps}: {names:?}");
        assert_eq!(count("step_r"), expect(0.45), "dt {steps}");
        assert!(loops >= 9);
    }
    // Reverse: the same events, in reverse order.
    let mut a = Animator::with_base_layer(rig.clone()).unwrap();
    a.play(0, walk, &Play::repeat(-1.0)).unwrap();
    let mut names = Vec::new();
    for _ in 0..(2.0 * dw * 100.0) as usize {
        a.update(0.01);
        names.extend(a.events().iter().map(|e| a.event_name(e).to_string()));
    }
    assert_eq!(names.len(), 4, "{names:?}");
    assert_eq!(names[0], "step_r");
    // During a fade both clips report, with their weights, and the layer and clip.
    let mut a = Animator::with_base_layer(rig.clone()).unwrap();
    a.play(0, walk, &Play::repeat(1.0)).unwrap();
    a.update(0.05);
    a.transition(0, run, &Play::repeat(1.0), &Transition::cross_fade(0.6))
        .unwrap();
    let mut fired = Vec::new();
    for _ in 0..100 {
        a.update(0.01);
        fired.extend(a.events().iter().copied());
    }
    let walk_events: Vec<_> = fired.iter().filter(|e| e.clip == 1).collect();
    let run_events: Vec<_> = fired.iter().filter(|e| e.clip == 2).collect();
    assert!(!walk_events.is_empty() && !run_events.is_empty());
    assert!(walk_events.iter().all(|e| e.weight < 1.0 && e.layer == 0));
    assert_eq!(run_events.len(), ((1.05 - 0.3) / dr).floor() as usize + 1);
    let _ = LoopMode::Repeat;
}
