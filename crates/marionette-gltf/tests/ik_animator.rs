//! IK as a step of the animator, on arnaud (ozz's character, `assets/peer/arnaud.glb`)
//! walking:
//! - jobs with weight-0 goals leave every output bit for bit as without IK;
//! - a two-bone goal on the left leg puts the ankle on its target (1e-4 of the leg's
//!   length) at every frame, and the palettes follow (1e-6 of the model matrices);
//! - foot placement on a sloped plane keeps both ankles at their animated height above the
//!   plane (0.01 mm) and each foot's orientation the animated one turned by the slope
//!   (1e-5 rad), every frame of the walk;
//! - a look-at chain (head, neck, spine) turns the head's forward onto the target
//!   (1e-4 rad) while each joint takes only its share.

use glam::{Mat4, Quat, Vec3};
use marionette_core::animator::{Animator, IkGoal, IkJob, IkStep, MotionId, Play, Rig};
use marionette_core::ik::{
    mid_axis_from_pose, AimAxes, AimGoal, FootPlacement, Ground, Leg, LookAtChain, TwoBoneGoal,
    TwoBoneIk, TwoBoneSettings,
};
use marionette_core::Model;
use std::sync::Arc;

/// Angle between two rotations, f64 (`atan2`, exact near 0 where `acos` of f32 is not).
fn rot_angle(a: Quat, b: Quat) -> f64 {
    let d = a.as_dquat().conjugate() * b.as_dquat();
    2.0 * glam::DVec3::new(d.x, d.y, d.z).length().atan2(d.w.abs())
}

/// Angle between two vectors, f64.
fn vec_angle(a: Vec3, b: Vec3) -> f64 {
    let (a, b) = (a.as_dvec3(), b.as_dvec3());
    a.cross(b).length().atan2(a.dot(b))
}

fn arnaud() -> Model {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    marionette_gltf::load(dir.join("peer/arnaud.glb"))
        .unwrap()
        .model
}

fn joint(model: &Model, name: &str) -> u32 {
    model.skeleton.find_by_name(name).unwrap()
}

fn rest_model(model: &Model) -> Vec<Mat4> {
    let mut b = model.pose_buffers();
    b.local.copy_from_slice(model.rest_local());
    model.finish_pose(&mut b).unwrap();
    b.model
}

fn leg(model: &Model, side: &str) -> TwoBoneIk {
    let (h, k, a) = (
        joint(model, &format!("{side}UpLeg")),
        joint(model, &format!("{side}Leg")),
        joint(model, &format!("{side}Foot")),
    );
    let rest = rest_model(model);
    let mid_axis = mid_axis_from_pose(
        &rest[h as usize],
        &rest[k as usize],
        &rest[a as usize],
        Vec3::Z,
    )
    .unwrap();
    TwoBoneIk::new(
        &model.skeleton,
        h,
        k,
        a,
        TwoBoneSettings {
            mid_axis,
            soften: 1.0,
        },
    )
    .unwrap()
}

fn walker(model: &Model) -> Animator {
    let rig = Arc::new(Rig::new(Arc::new(model.clone())).unwrap());
    let mut a = Animator::with_base_layer(rig).unwrap();
    a.play(0, MotionId(0), &Play::repeat(1.0)).unwrap();
    a
}

#[test]
fn weight_zero_jobs_change_nothing() {
    let model = arnaud();
    let mut plain = walker(&model);
    let mut with_ik = walker(&model);
    let mut step = IkStep::new(&model.skeleton);
    step.push(&model.skeleton, IkJob::TwoBone(leg(&model, "Left")))
        .unwrap();
    let feet = FootPlacement::new(
        &model.skeleton,
        joint(&model, "Hips"),
        [
            Leg {
                ik: leg(&model, "Left"),
                knee_forward: Vec3::Z,
            },
            Leg {
                ik: leg(&model, "Right"),
                knee_forward: Vec3::Z,
            },
        ],
    )
    .unwrap();
    step.push(&model.skeleton, IkJob::Feet(feet)).unwrap();
    with_ik.set_ik(step).unwrap();
    for _ in 0..50 {
        plain.update(1.0 / 30.0);
        with_ik.update(1.0 / 30.0);
        assert_eq!(plain.model_matrices(), with_ik.model_matrices());
        assert_eq!(plain.palettes(), with_ik.palettes());
        assert_eq!(plain.local_pose_soa(), with_ik.local_pose_soa());
    }
}

#[test]
fn two_bone_in_the_animator_puts_the_ankle_on_target() {
    let model = arnaud();
    let mut a = walker(&model);
    let ik = leg(&model, "Left");
    let (hip, ankle) = (ik.start as usize, ik.end as usize);
    let mut step = IkStep::new(&model.skeleton);
    let job = step.push(&model.skeleton, IkJob::TwoBone(ik)).unwrap();
    a.set_ik(step).unwrap();
    let rest = rest_model(&model);
    let leg_len = (rest[hip].w_axis - rest[ankle].w_axis).length() * 1.02;
    let skin = &model.skins[0];
    let mut worst = 0.0f32;
    let mut worst_palette = 0.0f32;
    for f in 0..120 {
        // A target circling in front of the hip, always within reach.
        let phase = f as f32 * 0.1;
        let hip_now = a.model_matrices()[hip].w_axis.truncate();
        let target = hip_now + Vec3::new(0.1 * phase.cos(), -0.75, 0.2 + 0.1 * phase.sin());
        a.ik_mut()
            .unwrap()
            .set_goal(job, IkGoal::TwoBone(TwoBoneGoal::new(target, Vec3::Z)))
            .unwrap();
        a.update(0.0);
        let m = a.model_matrices();
        let o = a.ik().unwrap().outcome(job);
        assert!(o.reached, "frame {f}");
        let err = (m[ankle].w_axis.truncate() - target).length();
        assert!((o.error_m - err).abs() < 1e-6);
        worst = worst.max(err / leg_len);
        for ((p, &j), ibm) in a
            .palette(0)
            .iter()
            .zip(&skin.joints)
            .zip(&skin.inverse_bind)
        {
            let expected = m[j as usize] * *ibm;
            worst_palette = worst_palette.max(
                (*p - expected)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .fold(0.0f32, |x, &y| x.max(y)),
            );
        }
        a.update(1.0 / 30.0);
    }
    println!("two-bone in the animator: ankle off target {worst:.2e} of the leg, palette {worst_palette:.2e}");
    assert!(worst <= 1e-4);
    assert!(worst_palette <= 1e-6);
}

#[test]
fn foot_placement_keeps_arnauds_feet_on_a_slope() {
    let model = arnaud();
    let mut plain = walker(&model);
    let mut a = walker(&model);
    let legs = [
        Leg {
            ik: leg(&model, "Left"),
            knee_forward: Vec3::Z,
        },
        Leg {
            ik: leg(&model, "Right"),
            knee_forward: Vec3::Z,
        },
    ];
    let ankles = [legs[0].ik.end as usize, legs[1].ik.end as usize];
    let feet = FootPlacement::new(&model.skeleton, joint(&model, "Hips"), legs).unwrap();
    let mut step = IkStep::new(&model.skeleton);
    let job = step.push(&model.skeleton, IkJob::Feet(feet)).unwrap();
    a.set_ik(step).unwrap();
    // 6° across the walk, lower on the character's left.
    let normal = Quat::from_rotation_z(0.1) * Vec3::Y;
    let ground = Ground::Plane {
        point: Vec3::ZERO,
        normal,
    };
    a.ik_mut()
        .unwrap()
        .set_goal(
            job,
            IkGoal::Feet {
                ground: ground.clone(),
                weight: 1.0,
            },
        )
        .unwrap();
    let (mut worst_h, mut worst_angle) = (0.0f32, 0.0f64);
    for f in 0..80 {
        plain.update(1.0 / 60.0);
        a.update(1.0 / 60.0);
        let o = a.ik().unwrap().outcome(job);
        assert!(o.reached, "frame {f}");
        for &ankle in &ankles {
            let animated = plain.model_matrices()[ankle];
            let placed = a.model_matrices()[ankle];
            let p = placed.w_axis.truncate();
            let (h, n) = ground.at(p.x, p.z);
            let height = (p - Vec3::new(p.x, h, p.z)).dot(n);
            worst_h = worst_h.max((height - animated.w_axis.y).abs());
            // The foot's orientation: the animated one turned by the slope.
            let (_, r_anim, _) = animated.to_scale_rotation_translation();
            let (_, r_placed, _) = placed.to_scale_rotation_translation();
            let slope = Quat::from_rotation_arc(Vec3::Y, n);
            worst_angle = worst_angle.max(rot_angle(slope * r_anim, r_placed));
        }
    }
    println!("foot placement on a 0.1 rad slope: ankle height off {worst_h:.2e} m, foot orientation off {worst_angle:.2e} rad");
    assert!(worst_h <= 1e-5);
    assert!(worst_angle <= 1e-5);
}

#[test]
fn look_at_chain_turns_the_head_onto_the_target() {
    let model = arnaud();
    let mut a = walker(&model);
    let chain = ["Head", "Neck", "Spine3", "Spine2"].map(|n| joint(&model, n));
    // The head's forward: model +Z at rest, in the head's space.
    let rest = rest_model(&model);
    let head_rest = rest[chain[0] as usize];
    let forward = head_rest.inverse().transform_vector3(Vec3::Z).normalize();
    let up = head_rest.inverse().transform_vector3(Vec3::Y).normalize();
    let axes = AimAxes {
        forward,
        up,
        offset: Vec3::ZERO,
    };
    let look = LookAtChain::new(&model.skeleton, &chain, &[0.5, 0.5, 0.5, 1.0], axes).unwrap();
    let mut step = IkStep::new(&model.skeleton);
    let job = step.push(&model.skeleton, IkJob::LookAt(look)).unwrap();
    a.set_ik(step).unwrap();
    let mut worst = 0.0f64;
    for f in 0..60 {
        let t = f as f32 * 0.05;
        let target = Vec3::new(1.5 * t.sin(), 1.2 + 0.4 * t.cos(), 2.0);
        a.ik_mut()
            .unwrap()
            .set_goal(job, IkGoal::Aim(AimGoal::new(target, Vec3::Y)))
            .unwrap();
        a.update(1.0 / 60.0);
        let m = a.model_matrices()[chain[0] as usize];
        let fwd = m.transform_vector3(forward);
        let to = target - m.w_axis.truncate();
        worst = worst.max(vec_angle(fwd, to));
    }
    println!("look-at chain: head forward off the target {worst:.2e} rad");
    assert!(worst <= 1e-4);
}
