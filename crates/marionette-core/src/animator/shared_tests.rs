//! The shared-sample evaluation (a clip sampled once for every slot and member that plays
//! it at the same local time) gives the general path's very bits.

use std::sync::Arc;

use glam::{Quat, Vec2, Vec3};

use super::layer::shared;
use super::{Animator, LayerSpec, MotionId, Play, Rig, SyncMode, Transition};
use crate::graph::BlendSpace2D;
use crate::soa::SoaTransform;
use crate::{Clip, Interpolation, JointDef, Model, RotationTrack, Skeleton, Transform, Vec3Track};

/// A clip of a 6-joint chain (two SoA groups): the root moves out and back along x by
/// `reach`, every other joint turns by `turn` about z and back.
fn clip(name: &str, duration: f32, reach: f32, turn: f32) -> Clip {
    let times = vec![0.0, duration / 3.0, duration];
    let t = Vec3Track::new(
        "root",
        0,
        Interpolation::Linear,
        times.clone(),
        vec![Vec3::ZERO, Vec3::new(reach, 0.0, 0.0), Vec3::ZERO],
        1,
    )
    .unwrap();
    let rotations = (1..6)
        .map(|j| {
            let k = turn * j as f32 / 5.0;
            RotationTrack::new_rotation(
                &format!("j{j}"),
                j,
                Interpolation::Linear,
                times.clone(),
                vec![Quat::IDENTITY, Quat::from_rotation_z(k), Quat::IDENTITY],
            )
            .unwrap()
        })
        .collect();
    Clip::new(name, vec![t], rotations, vec![], vec![])
}

fn rig() -> Rig {
    let defs: Vec<JointDef> = (0..6)
        .map(|j: usize| JointDef {
            name: if j == 0 {
                "root".into()
            } else {
                format!("j{j}")
            },
            parent: j.checked_sub(1),
            rest: Transform {
                translation: Vec3::new(0.0, if j == 0 { 0.0 } else { 0.5 }, 0.0),
                ..Transform::IDENTITY
            },
        })
        .collect();
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let clips = vec![
        clip("A", 1.0, 1.0, 0.9),
        clip("B", 0.8, 2.0, -0.7),
        clip("C", 0.5, -1.0, 1.2),
    ];
    let model = Model::new(skeleton, vec![], vec![], vec![], vec![], vec![], clips).unwrap();
    let mut rig = Rig::new(Arc::new(model)).unwrap();
    // Motion 3: the bench's plane, A and B at opposite corners; motion 4: B twice.
    let space = BlendSpace2D::freeform(&[
        (Vec2::new(0.0, 0.0), 0),
        (Vec2::new(1.0, 0.0), 1),
        (Vec2::new(0.0, 1.0), 1),
        (Vec2::new(1.0, 1.0), 0),
    ])
    .unwrap();
    assert_eq!(rig.add_blend_space_2d("plane", space).unwrap(), PLANE);
    let blend = rig.add_blend("mix", &[(0, 0.3), (1, 0.5), (1, 0.2)], true);
    assert_eq!(blend.unwrap(), MIX);
    rig
}

const PLANE: MotionId = MotionId(3);
const MIX: MotionId = MotionId(4);

fn bits(pose: &[SoaTransform]) -> Vec<u32> {
    pose.iter()
        .flat_map(|g| {
            let (t, r, s) = (&g.translation, &g.rotation, &g.scale);
            [t.x, t.y, t.z, r.x, r.y, r.z, r.w, s.x, s.y, s.z]
        })
        .flat_map(|v| v.to_array())
        .map(f32::to_bits)
        .collect()
}

/// Runs `script` (commands at given update indices) on one animator with the shared path
/// and one without, comparing the local poses bit for bit after every update; returns how
/// many evaluations took the shared path.
fn compare(script: impl Fn(&mut Animator, usize)) -> usize {
    let rig = Arc::new(rig());
    let run = |off: bool| {
        shared::OFF.with(|o| o.set(off));
        shared::RUNS.with(|r| r.set(0));
        let mut a = Animator::new(rig.clone(), &[LayerSpec::base("base")]).unwrap();
        let mut poses = Vec::new();
        for k in 0..240 {
            script(&mut a, k);
            a.update(1.0 / 60.0);
            poses.push(bits(a.local_pose_soa()));
        }
        shared::OFF.with(|o| o.set(false));
        (poses, shared::RUNS.with(std::cell::Cell::get))
    };
    let (general, none) = run(true);
    let (fast, runs) = run(false);
    assert_eq!(none, 0);
    for (k, (g, f)) in general.iter().zip(&fast).enumerate() {
        assert_eq!(
            g, f,
            "update {k}: the shared path differs from the general path"
        );
    }
    runs
}

#[test]
fn a_source_clip_inside_the_target_space_is_sampled_once_with_the_same_bits() {
    let runs = compare(|a, k| {
        match k {
            0 => a.play(0, MotionId(0), &Play::repeat(1.0)).unwrap(),
            10 => {
                let fade = Transition::cross_fade(2.0).synced(SyncMode::Phase);
                a.transition(0, PLANE, &Play::repeat(1.0), &fade).unwrap();
            }
            // An interruption: three slots, the space and A both still fading.
            90 => a
                .transition(
                    0,
                    MotionId(1),
                    &Play::repeat(1.0),
                    &Transition::cross_fade(1.0),
                )
                .unwrap(),
            _ => {}
        }
        if (10..90).contains(&k) {
            let x = (k % 16) as f32 / 16.0;
            a.set_blend_parameters_2d(0, Vec2::new(x, 0.6)).unwrap();
        }
    });
    assert!(runs > 100, "{runs} shared evaluations");
}

#[test]
fn a_blend_with_a_clip_twice_is_sampled_once_per_clip_with_the_same_bits() {
    let runs = compare(|a, k| {
        if k == 0 {
            a.play(0, MIX, &Play::repeat(1.0)).unwrap();
        }
        if k == 50 {
            let fade = Transition::cross_fade(1.5).synced(SyncMode::Phase);
            a.transition(0, MotionId(2), &Play::repeat(1.0), &fade)
                .unwrap();
        }
    });
    // The blend alone (50 updates), then the fade to C (90).
    assert!(runs >= 139, "{runs} shared evaluations");
}
