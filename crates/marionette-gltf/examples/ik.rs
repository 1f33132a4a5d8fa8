//! IK in a game loop: arnaud walks over a bumpy height field with his feet placed on it,
//! and his head, neck and upper spine follow a target that circles in front of him.
//!
//! `cargo run --release -p marionette-gltf --example ik`
use std::sync::Arc;

use glam::Vec3;
use marionette_core::animator::{Animator, IkGoal, IkJob, IkStep, Play, Rig};
use marionette_core::ik::{
    mid_axis_from_pose, AimAxes, AimGoal, FootPlacement, Ground, Leg, LookAtChain, TwoBoneIk,
    TwoBoneSettings,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/peer/arnaud.glb");
    let model = Arc::new(marionette_gltf::load(path)?.model);
    let sk = &model.skeleton;
    let joint = |name: &str| sk.find_by_name(name).ok_or(format!("no joint {name}"));

    // Set-up, once: the legs' knee hinges from the rest pose, the feet, the look-at chain.
    let mut rest = model.pose_buffers();
    rest.local.copy_from_slice(model.rest_local());
    model.finish_pose(&mut rest)?;
    let leg = |side: &str| -> Result<Leg, Box<dyn std::error::Error>> {
        let (hip, knee, ankle) = (
            joint(&format!("{side}UpLeg"))?,
            joint(&format!("{side}Leg"))?,
            joint(&format!("{side}Foot"))?,
        );
        let m = |j: u32| &rest.model[j as usize];
        let mid_axis =
            mid_axis_from_pose(m(hip), m(knee), m(ankle), Vec3::Z).ok_or("straight leg")?;
        let settings = TwoBoneSettings {
            mid_axis,
            soften: 0.97,
        };
        Ok(Leg {
            ik: TwoBoneIk::new(sk, hip, knee, ankle, settings)?,
            knee_forward: Vec3::Z,
        })
    };
    let feet = FootPlacement::new(sk, joint("Hips")?, [leg("Left")?, leg("Right")?])?;
    let head = joint("Head")?;
    // The head looks along model +Z at rest: that axis, in the head's own space.
    let to_head = rest.model[head as usize].inverse();
    let axes = AimAxes {
        forward: to_head.transform_vector3(Vec3::Z).normalize(),
        up: to_head.transform_vector3(Vec3::Y).normalize(),
        offset: Vec3::ZERO,
    };
    let chain = [head, joint("Neck")?, joint("Spine3")?, joint("Spine2")?];
    let look = LookAtChain::new(sk, &chain, &[0.4, 0.4, 0.4, 1.0], axes)?;
    let mut ik = IkStep::new(sk);
    let feet_job = ik.push(sk, IkJob::Feet(feet))?;
    let look_job = ik.push(sk, IkJob::LookAt(look))?;

    let rig = Rig::new(model.clone())?;
    let walk = rig.find("walk")?;
    let mut arnaud = Animator::with_base_layer(Arc::new(rig))?;
    arnaud.play(0, walk, &Play::repeat(1.0))?;
    arnaud.set_ik(ik)?;
    let bumps = Ground::Height(Arc::new(|x: f32, z: f32| {
        let h = 0.04 * (4.0 * x).sin() * (3.0 * z).cos();
        let (dx, dz) = (
            0.16 * (4.0 * x).cos() * (3.0 * z).cos(),
            -0.12 * (4.0 * x).sin() * (3.0 * z).sin(),
        );
        (h, Vec3::new(-dx, 1.0, -dz).normalize())
    }));

    for frame in 0..120 {
        let t = frame as f32 / 60.0;
        let target = Vec3::new(1.2 * (1.5 * t).sin(), 1.5, 2.0);
        // The game sets goals whenever it likes (no allocation), then updates.
        let step = arnaud.ik_mut().ok_or("no IK")?;
        step.set_goal(
            feet_job,
            IkGoal::Feet {
                ground: bumps.clone(),
                weight: 1.0,
            },
        )?;
        step.set_goal(look_job, IkGoal::Aim(AimGoal::new(target, Vec3::Y)))?;
        arnaud.update(1.0 / 60.0);
        if frame % 20 == 0 {
            let ik = arnaud.ik().ok_or("no IK")?;
            let (f, l) = (ik.outcome(feet_job), ik.outcome(look_job));
            println!(
                "{t:.2} s: feet {} (ankles within {:.1e} m), head {} ({:.1e} m off its line of sight)",
                if f.reached { "placed" } else { "short" },
                f.error_m,
                if l.reached { "on target" } else { "off" },
                l.error_m
            );
        }
    }
    Ok(())
}
