//! 1D blend space: at a point's parameter the space is that clip's pose exactly; between
//! two points both neighbours are sampled at one shared phase (synced) and blended.

use glam::{Quat, Vec3};
use marionette_core::{
    cycle_secs, BlendSpace1D, Clip, Interpolation, JointAccum, RotationTrack, SamplingContext,
    SamplingJob, SyncGroup, SyncedBlendJob, Transform, Vec3Track,
};

/// One joint: x goes 0 → `reach` linearly over `duration`, rotation 0 → `turn` about Z.
fn clip(name: &str, duration: f32, reach: f32, turn: f32) -> Clip {
    let t = Vec3Track::new(
        name,
        0,
        Interpolation::Linear,
        vec![0.0, duration],
        vec![Vec3::ZERO, Vec3::new(reach, 0.0, 0.0)],
        1,
    )
    .unwrap();
    let r = RotationTrack::new_rotation(
        name,
        0,
        Interpolation::Linear,
        vec![0.0, duration],
        vec![Quat::IDENTITY, Quat::from_rotation_z(turn)],
    )
    .unwrap();
    Clip::new(name, vec![t], vec![r], vec![], vec![])
}

fn clips() -> Vec<Clip> {
    vec![
        clip("walk", 1.0, 1.0, 0.5),
        clip("run", 2.0, 10.0, 1.0),
        clip("sprint", 0.5, 4.0, 1.5),
    ]
}

/// The space at `parameter` and shared phase `ratio`, one joint.
fn evaluate(space: &BlendSpace1D, clips: &[Clip], parameter: f32, ratio: f64) -> Transform {
    let [(a, wa), (b, wb)] = space.weights(parameter).unwrap();
    let members = [&clips[a], &clips[b]];
    let rest = [Transform::IDENTITY];
    let mut contexts = [
        SamplingContext::new(members[0]),
        SamplingContext::new(members[1]),
    ];
    let mut poses = [rest.to_vec(), rest.to_vec()];
    let mut scratch = [JointAccum::default()];
    let mut out = [Transform::IDENTITY];
    SyncedBlendJob {
        clips: &members,
        weights: &[wa, wb],
        ratio,
        contexts: &mut contexts,
        poses: &mut poses,
        rest: &rest,
        morph_weights: &mut [],
        weight_offsets: &[],
        scratch: &mut scratch,
        output: &mut out,
    }
    .run()
    .unwrap();
    out[0]
}

/// `clip` alone at local `time`.
fn alone(clip: &Clip, time: f32) -> Transform {
    let mut local = [Transform::IDENTITY];
    SamplingJob {
        clip,
        context: &mut SamplingContext::new(clip),
        time,
        local: &mut local,
        weights: &mut [],
        weight_offsets: &[],
    }
    .run()
    .unwrap();
    local[0]
}

fn space() -> BlendSpace1D {
    // Given out of order on purpose.
    BlendSpace1D::new(vec![(3.5, 1), (1.2, 0), (6.0, 2)]).unwrap()
}

#[test]
fn at_a_point_it_is_that_clips_pose() {
    let (space, clips) = (space(), clips());
    for &(parameter, clip) in space.points() {
        for ratio in [0.0, 0.3, 0.75, 1.0] {
            let got = evaluate(&space, &clips, parameter, ratio);
            let want = alone(
                &clips[clip],
                (ratio * f64::from(clips[clip].duration)) as f32,
            );
            assert_eq!(got, want, "parameter {parameter}, ratio {ratio}");
        }
    }
    // Beyond the ends: the end clips.
    let low = evaluate(&space, &clips, -5.0, 0.4);
    assert_eq!(low, alone(&clips[0], 0.4));
    let high = evaluate(&space, &clips, 60.0, 0.4);
    assert_eq!(high, alone(&clips[2], 0.2));
}

#[test]
fn between_two_points_both_are_sampled_at_one_phase() {
    let (space, clips) = (space(), clips());
    // 2.35 is half way between walk (1.2) and run (3.5); 4.75 half way between run and sprint.
    for (parameter, (reach_a, turn_a), (reach_b, turn_b)) in [
        (2.35f32, (1.0f32, 0.5f32), (10.0f32, 1.0f32)),
        (4.75, (10.0, 1.0), (4.0, 1.5)),
    ] {
        for u in [0.1f64, 0.3, 0.62, 0.9] {
            let got = evaluate(&space, &clips, parameter, u);
            // Independent math: each clip at the same phase u is at u·reach, u·turn; the blend
            // is the 50/50 lerp (nlerp of two rotations about Z is the mean angle).
            let uf = u as f32;
            let x = 0.5 * uf * reach_a + 0.5 * uf * reach_b;
            assert!(
                (got.translation.x - x).abs() < 1e-5,
                "{parameter} {u}: {got:?} vs {x}"
            );
            let angle = 0.5 * uf * (turn_a + turn_b);
            let want = Quat::from_rotation_z(angle);
            assert!(
                got.rotation.dot(want).abs() > 1.0 - 1e-6,
                "{parameter} {u}: {got:?}"
            );
        }
    }
}

#[test]
fn the_blended_cycle_completes_together() {
    let clips = clips();
    let space = space();
    let [(a, wa), (b, wb)] = space.weights(2.35).unwrap();
    let durations = [f64::from(clips[a].duration), f64::from(clips[b].duration)];
    // Σ wᵢ·dᵢ = 0.5·1 + 0.5·2.
    let cycle = cycle_secs(&[wa, wb], &durations).unwrap();
    assert!((cycle - 1.5).abs() < 1e-6);
    let mut g = SyncGroup::default();
    for _ in 0..150 {
        g.advance(0.01, &[wa, wb], &durations).unwrap();
    }
    // After one group cycle both clips have completed exactly one cycle of their own.
    assert!(g.ratio() < 1e-6 || g.ratio() > 1.0 - 1e-6, "{}", g.ratio());
    assert_eq!(g.cycles() + u64::from(g.ratio() > 0.5), 1);
}
