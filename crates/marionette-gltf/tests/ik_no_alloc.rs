//! The IK step allocates nothing: 1,000 animator updates of arnaud walking with every kind
//! of IK job running (two-bone leg, head aim, look-at chain, FABRIK and CCD arm chains
//! with limits, foot placement on a height field) and new goals set before each update,
//! under a counting global allocator that counts this thread's allocations
//! (`common/counting_alloc.rs`).

use glam::{Mat4, Vec3};
use marionette_core::animator::{Animator, IkGoal, IkJob, IkStep, MotionId, Play, Rig};
use marionette_core::ik::{
    mid_axis_from_pose, AimAxes, AimGoal, AimIk, ChainIk, ChainSettings, ChainSolver,
    FootPlacement, Ground, JointLimit, Leg, LookAtChain, TwoBoneGoal, TwoBoneIk, TwoBoneSettings,
};
use std::sync::Arc;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::mine;

#[test]
fn ik_step_allocates_nothing() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let model = marionette_gltf::load(dir.join("peer/arnaud.glb"))
        .unwrap()
        .model;
    let sk = &model.skeleton;
    let j = |n: &str| sk.find_by_name(n).unwrap();
    let mut rest = model.pose_buffers();
    rest.local.copy_from_slice(model.rest_local());
    model.finish_pose(&mut rest).unwrap();
    let r = |x: u32| -> &Mat4 { &rest.model[x as usize] };
    let leg = |side: &str| {
        let (h, k, a) = (
            j(&format!("{side}UpLeg")),
            j(&format!("{side}Leg")),
            j(&format!("{side}Foot")),
        );
        let mid_axis = mid_axis_from_pose(r(h), r(k), r(a), Vec3::Z).unwrap();
        TwoBoneIk::new(
            sk,
            h,
            k,
            a,
            TwoBoneSettings {
                mid_axis,
                soften: 0.97,
            },
        )
        .unwrap()
    };
    let mut step = IkStep::new(sk);
    let two_bone = step.push(sk, IkJob::TwoBone(leg("Left"))).unwrap();
    let aim = step
        .push(
            sk,
            IkJob::Aim(AimIk::new(sk, j("Head"), AimAxes::default()).unwrap()),
        )
        .unwrap();
    let look = step
        .push(
            sk,
            IkJob::LookAt(
                LookAtChain::new(
                    sk,
                    &[j("Head"), j("Neck"), j("Spine3")],
                    &[0.5, 0.5, 1.0],
                    AimAxes::default(),
                )
                .unwrap(),
            ),
        )
        .unwrap();
    let arm = [j("LeftArm"), j("LeftForeArm"), j("Lefthand")];
    let limit = JointLimit {
        swing_max_rad: 1.2,
        twist_min_rad: -0.3,
        twist_max_rad: 0.3,
    };
    let mut chains = Vec::new();
    for solver in [ChainSolver::Fabrik, ChainSolver::Ccd] {
        let c = ChainIk::new(
            sk,
            &arm,
            &[limit, limit],
            ChainSettings {
                solver,
                max_iterations: 8,
                tolerance_m: 1e-4,
            },
        )
        .unwrap();
        chains.push(step.push(sk, IkJob::Chain(c)).unwrap());
    }
    let feet = FootPlacement::new(
        sk,
        j("Hips"),
        [
            Leg {
                ik: leg("Left"),
                knee_forward: Vec3::Z,
            },
            Leg {
                ik: leg("Right"),
                knee_forward: Vec3::Z,
            },
        ],
    )
    .unwrap();
    let feet = step.push(sk, IkJob::Feet(feet)).unwrap();
    let ground = Ground::Height(Arc::new(|x: f32, z: f32| {
        (0.05 * (3.0 * x).sin() * z.cos(), Vec3::Y)
    }));

    let rig = Arc::new(Rig::new(Arc::new(model.clone())).unwrap());
    let mut a = Animator::with_base_layer(rig).unwrap();
    a.play(0, MotionId(0), &Play::repeat(1.0)).unwrap();
    a.set_ik(step).unwrap();
    let hip = j("LeftUpLeg") as usize;
    let frame = |f: usize, a: &mut Animator| {
        let t = f as f32 * 0.01;
        let hip_now = a.model_matrices()[hip].w_axis.truncate();
        let ik = a.ik_mut().unwrap();
        let target = hip_now + Vec3::new(0.1 * t.sin(), -0.7, 0.2 * t.cos());
        ik.set_goal(two_bone, IkGoal::TwoBone(TwoBoneGoal::new(target, Vec3::Z)))
            .unwrap();
        let look_at = Vec3::new(t.sin(), 1.6, 2.0);
        ik.set_goal(aim, IkGoal::Aim(AimGoal::new(look_at, Vec3::Y)))
            .unwrap();
        ik.set_goal(look, IkGoal::Aim(AimGoal::new(look_at, Vec3::Y)))
            .unwrap();
        for &c in &chains {
            let hand = Vec3::new(0.4, 1.2 + 0.1 * t.cos(), 0.3);
            ik.set_goal(
                c,
                IkGoal::Chain {
                    target: hand,
                    weight: 1.0,
                },
            )
            .unwrap();
        }
        ik.set_goal(
            feet,
            IkGoal::Feet {
                ground: ground.clone(),
                weight: 0.8,
            },
        )
        .unwrap();
        a.update(1.0 / 60.0);
    };
    frame(0, &mut a); // warm-up: the thread's scratch is sized by the first update
    let before = mine();
    for f in 1..=1000 {
        frame(f, &mut a);
    }
    let n = mine() - before;
    assert_eq!(n, 0, "1,000 updates with IK allocated {n} times");
    // The jobs did run.
    assert!(a.ik().unwrap().outcome(two_bone).reached);
}
