//! A small synthetic character for graph tests: two joints, clips that swing the root out
//! and back (so each loops without a jump) with a turn of the child.

#![allow(dead_code)]

use std::sync::Arc;

use glam::{Quat, Vec3};
use marionette_core::{
    Clip, Interpolation, JointDef, Model, Rig, RotationTrack, Skeleton, Transform, Vec3Track,
};

/// A clip of `duration` s: the root goes 0 → `reach` → 0 along x, the child turns by
/// `turn` rad about z and back.
pub fn clip(name: &str, duration: f32, reach: f32, turn: f32) -> Clip {
    let times = vec![0.0, duration / 2.0, duration];
    let t = Vec3Track::new(
        "root",
        0,
        Interpolation::Linear,
        times.clone(),
        vec![Vec3::ZERO, Vec3::new(reach, 0.0, 0.0), Vec3::ZERO],
        1,
    )
    .unwrap();
    let r = RotationTrack::new_rotation(
        "child",
        1,
        Interpolation::Linear,
        times,
        vec![Quat::IDENTITY, Quat::from_rotation_z(turn), Quat::IDENTITY],
    )
    .unwrap();
    Clip::new(name, vec![t], vec![r], vec![], vec![])
}

/// A rig of `clips` on the two-joint skeleton.
pub fn rig_of(clips: Vec<Clip>) -> Rig {
    let defs = [
        JointDef {
            name: "root".into(),
            parent: None,
            rest: Transform::IDENTITY,
        },
        JointDef {
            name: "child".into(),
            parent: Some(0),
            rest: Transform {
                translation: Vec3::new(0.0, 1.0, 0.0),
                ..Transform::IDENTITY
            },
        },
    ];
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let model = Model::new(skeleton, vec![], vec![], vec![], vec![], vec![], clips).unwrap();
    Rig::new(Arc::new(model)).unwrap()
}

/// The default clip set: A 1 s, B 0.8 s, C 0.5 s, Window 0.5 s, Success 0.6 s, Failure
/// 0.7 s (indices 0..6).
pub fn rig() -> Rig {
    rig_of(vec![
        clip("A", 1.0, 1.0, 0.5),
        clip("B", 0.8, 2.0, -0.5),
        clip("C", 0.5, -1.0, 1.0),
        clip("Window", 0.5, 0.5, 0.2),
        clip("Success", 0.6, 3.0, 0.8),
        clip("Failure", 0.7, -2.0, -0.8),
    ])
}
