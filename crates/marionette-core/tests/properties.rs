//! Invariants of the core, checked on random inputs.

use glam::{Mat4, Quat, Vec3};
use marionette_core::clip::Track;
use marionette_core::local_to_model::local_to_model;
use marionette_core::{
    Clip, Interpolation, JointDef, SamplingContext, SamplingJob, Skeleton, Transform,
};
use proptest::prelude::*;

fn quat() -> impl Strategy<Value = Quat> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -3.1f32..3.1).prop_map(|(x, y, z, a)| {
        let axis = Vec3::new(x, y, z + 1e-3).normalize();
        Quat::from_axis_angle(axis, a)
    })
}

fn transform() -> impl Strategy<Value = Transform> {
    (
        proptest::array::uniform3(-2.0f32..2.0),
        quat(),
        proptest::array::uniform3(0.5f32..1.5),
    )
        .prop_map(|(t, r, s)| Transform {
            translation: Vec3::from(t),
            rotation: r,
            scale: Vec3::from(s),
        })
}

/// Random skeletons: joint i's parent is any earlier joint or none.
fn skeleton() -> impl Strategy<Value = (Vec<Option<usize>>, Vec<Transform>)> {
    (1usize..40).prop_flat_map(|n| {
        let parents = (0..n)
            .map(|i| {
                if i == 0 {
                    Just(None).boxed()
                } else {
                    prop_oneof![1 => Just(None), 6 => (0..i).prop_map(Some)].boxed()
                }
            })
            .collect::<Vec<_>>();
        (parents, proptest::collection::vec(transform(), n))
    })
}

/// Keys at strictly increasing times from random positive intervals.
fn times(n: usize) -> impl Strategy<Value = Vec<f32>> {
    proptest::collection::vec(0.05f32..0.5, n).prop_map(|steps| {
        let mut t = 0.0;
        steps
            .into_iter()
            .map(|d| {
                let now = t;
                t += d;
                now
            })
            .collect()
    })
}

fn interpolation() -> impl Strategy<Value = Interpolation> {
    prop_oneof![
        Just(Interpolation::Step),
        Just(Interpolation::Linear),
        Just(Interpolation::CubicSpline)
    ]
}

fn rotation_clip(interp: Interpolation, times: Vec<f32>, values: Vec<Quat>) -> Clip {
    let track = Track::new_rotation("test", 0, interp, times, values).unwrap();
    Clip::new("r", vec![], vec![track], vec![], vec![])
}

fn sample_rotation(clip: &Clip, t: f32, ctx: &mut SamplingContext) -> Quat {
    let mut local = [Transform::IDENTITY];
    SamplingJob {
        clip,
        context: ctx,
        time: t,
        local: &mut local,
        weights: &mut [],
        weight_offsets: &[],
    }
    .run()
    .unwrap();
    local[0].rotation
}

fn translation_track(interp: Interpolation, times: Vec<f32>, values: Vec<Vec3>) -> Clip {
    let track = Track::new("test", 0, interp, times, values, 1).unwrap();
    Clip::new("t", vec![track], vec![], vec![], vec![])
}

fn sample_translation(clip: &Clip, t: f32, ctx: &mut SamplingContext) -> Vec3 {
    let mut local = [Transform::IDENTITY];
    SamplingJob {
        clip,
        context: ctx,
        time: t,
        local: &mut local,
        weights: &mut [],
        weight_offsets: &[],
    }
    .run()
    .unwrap();
    local[0].translation
}

proptest! {
    #[test]
    fn local_to_model_equals_naive_recursive_product((parents, locals) in skeleton()) {
        let defs: Vec<JointDef> = parents.iter().zip(&locals).enumerate().map(|(i, (&parent, &rest))| JointDef {
            name: format!("j{i}"), parent, rest,
        }).collect();
        let (skel, remap) = Skeleton::new(&defs).unwrap();
        let mut out = vec![Mat4::IDENTITY; skel.joint_count()];
        local_to_model(skel.parents(), skel.rest_pose(), Mat4::IDENTITY, &mut out);
        fn naive(i: usize, parents: &[Option<usize>], locals: &[Transform]) -> Mat4 {
            let m = locals[i].to_mat4();
            match parents[i] { Some(p) => naive(p, parents, locals) * m, None => m }
        }
        for i in 0..defs.len() {
            let expected = naive(i, &parents, &locals);
            let ours = out[remap[i] as usize];
            let scale = expected.abs().to_cols_array().iter().fold(1.0f32, |a, &b| a.max(b));
            prop_assert!(ours.abs_diff_eq(expected, 1e-4 * scale), "joint {i}: {ours} vs {expected}");
        }
    }

    #[test]
    fn shuffled_input_is_resorted_parent_first((parents, locals) in skeleton(), seed in any::<u64>()) {
        // Reverse-ish permutation: children are listed before parents.
        let n = parents.len();
        let perm: Vec<usize> = (0..n).map(|i| (i * 7 + seed as usize) % n).collect();
        if (0..n).collect::<std::collections::HashSet<_>>() != perm.iter().copied().collect() { return Ok(()); }
        let mut inv = vec![0; n];
        for (new, &old) in perm.iter().enumerate() { inv[old] = new; }
        let defs: Vec<JointDef> = perm.iter().map(|&old| JointDef {
            name: format!("j{old}"), parent: parents[old].map(|p| inv[p]), rest: locals[old],
        }).collect();
        let (skel, _) = Skeleton::new(&defs).unwrap();
        for (i, &p) in skel.parents().iter().enumerate() {
            prop_assert!(p == marionette_core::NO_PARENT || (p as usize) < i);
        }
    }

    #[test]
    fn sampling_at_a_key_returns_that_key(interp in interpolation(), (times, values) in (2usize..12).prop_flat_map(|n| (times(n), proptest::collection::vec(quat(), n * 3)))) {
        let n = times.len();
        let values = if interp == Interpolation::CubicSpline { values } else { values[..n].to_vec() };
        let clip = rotation_clip(interp, times.clone(), values.clone());
        let mut ctx = SamplingContext::new(&clip);
        for (k, &t) in times.iter().enumerate() {
            let key = if interp == Interpolation::CubicSpline { values[3 * k + 1] } else { values[k] };
            let q = sample_rotation(&clip, t, &mut ctx);
            prop_assert!(q.dot(key.normalize()).abs() > 1.0 - 1e-6, "key {k}: {q} vs {key}");
        }
    }

    #[test]
    fn rotations_stay_unit(interp in interpolation(), (times, values) in (2usize..12).prop_flat_map(|n| (times(n), proptest::collection::vec(quat(), n * 3))), probes in proptest::collection::vec(-0.5f32..7.0, 20)) {
        let n = times.len();
        let values = if interp == Interpolation::CubicSpline { values } else { values[..n].to_vec() };
        let clip = rotation_clip(interp, times, values);
        let mut ctx = SamplingContext::new(&clip);
        for t in probes {
            let q = sample_rotation(&clip, t, &mut ctx);
            prop_assert!((q.length() - 1.0).abs() < 1e-5, "t={t}: |q| = {}", q.length());
        }
    }

    #[test]
    fn linear_and_cubic_sampling_is_continuous(
        cubic in any::<bool>(),
        (times, values) in (2usize..10).prop_flat_map(|n| (times(n), proptest::collection::vec(proptest::array::uniform3(-10.0f32..10.0), n * 3))),
        probe in 0.0f32..1.0,
    ) {
        let n = times.len();
        let interp = if cubic { Interpolation::CubicSpline } else { Interpolation::Linear };
        let values: Vec<Vec3> = values.into_iter().map(Vec3::from).collect();
        let values = if cubic { values } else { values[..n].to_vec() };
        let t = probe * times[n - 1];
        let clip = translation_track(interp, times, values);
        let mut ctx = SamplingContext::new(&clip);
        let a = sample_translation(&clip, t, &mut ctx);
        let b = sample_translation(&clip, t + 1e-5, &mut ctx);
        // |slope| <= 1.5·20/0.05 + 2·10 ≈ 620 per second for these ranges.
        prop_assert!(a.distance(b) < 1e-2, "jump {} at t={t}", a.distance(b));

        let rot: Vec<Quat> = (0..clip.translations[0].values.len()).map(|i| Quat::from_rotation_y(i as f32 * 0.7)).collect();
        let rclip = rotation_clip(interp, clip.translations[0].times.clone(), rot);
        let mut rctx = SamplingContext::new(&rclip);
        let qa = sample_rotation(&rclip, t, &mut rctx);
        let qb = sample_rotation(&rclip, t + 1e-5, &mut rctx);
        prop_assert!(qa.angle_between(qb) < 1e-2);
    }
}
