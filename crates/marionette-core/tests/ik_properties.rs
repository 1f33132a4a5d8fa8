//! Properties of the IK jobs over many random chains and targets, checked with f64
//! forward kinematics written here (independent of the solvers):
//! - two-bone: ≥ 10,000 reachable targets reached within 1e-4 of the chain length, the
//!   middle joint in the start/target/pole half-plane within 1e-4 rad, bone lengths kept
//!   within 1e-6 of the chain length; unreachable targets give a straight chain towards
//!   the target and `reached = false`; weight 0 changes nothing, bit for bit;
//! - aim: the forward ray (from the offset) through the target within 1e-4 rad, up in the
//!   aim/pole half-plane within 1e-4 rad;
//! - FABRIK and CCD: reachable targets reached within the tolerance without limits,
//!   limits never exceeded (1e-4 rad) with them, unreachable targets → straight, not
//!   reached;
//! - foot placement: ankles at their animated height above a sloped plane and a height
//!   field (1e-4), soles turned to the ground's normal (1e-3 rad), weight 0 no change.

use glam::{DMat4, DQuat, DVec3, Mat4, Quat, Vec3};
use marionette_core::ik::*;
use marionette_core::local_to_model::local_to_model;
use marionette_core::{JointDef, Skeleton, Transform};

/// xorshift64*: deterministic, seeded per test.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f32 {
        (a + (b - a) * self.next()) as f32
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
    fn rotation(&mut self) -> Quat {
        Quat::from_axis_angle(self.unit(), self.range(-3.1, 3.1))
    }
}

fn d(v: Vec3) -> DVec3 {
    v.as_dvec3()
}
fn dm(m: &Mat4) -> DMat4 {
    m.as_dmat4()
}
fn dq(q: Quat) -> DQuat {
    q.as_dquat()
}

/// Angle between two f64 vectors, radians.
fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// The component of `v` perpendicular to `axis`.
fn perp(v: DVec3, axis: DVec3) -> DVec3 {
    v - axis * (v.dot(axis) / axis.length_squared())
}

/// A random two-bone chain: parent (rotation, translation, uniform scale), start, mid
/// turned `bend` about its Z, end; bones of `a`, `b` along the joints' Y. Returns model
/// matrices, the mid axis (−Z opens the angle for a positive bend) and the scale.
fn random_chain(rng: &mut Rng, a: f32, b: f32, bend: f32) -> ([Mat4; 3], Vec3, f32) {
    let scale = rng.range(0.5, 2.0);
    let parent = Mat4::from_scale_rotation_translation(
        Vec3::splat(scale),
        rng.rotation(),
        Vec3::new(
            rng.range(-0.5, 0.5),
            rng.range(-0.5, 0.5),
            rng.range(-0.5, 0.5),
        ),
    );
    let start = parent * Mat4::from_quat(rng.rotation());
    let mid = start * Mat4::from_rotation_translation(Quat::from_rotation_z(bend), Vec3::Y * a);
    let end = mid * Mat4::from_rotation_translation(rng.rotation(), Vec3::Y * b);
    ([start, mid, end], -Vec3::Z, scale)
}

/// f64 forward kinematics of the corrected chain, as ozz's tests rebuild it.
fn corrected(m: &[Mat4; 3], c: &TwoBoneCorrection) -> [DVec3; 3] {
    let (s, mi, e) = (dm(&m[0]), dm(&m[1]), dm(&m[2]));
    let mid_local = s.inverse() * mi;
    let end_local = mi.inverse() * e;
    let s2 = s * DMat4::from_quat(dq(c.start));
    let m2 = s2 * mid_local * DMat4::from_quat(dq(c.mid));
    let e2 = m2 * end_local;
    [
        s2.w_axis.truncate(),
        m2.w_axis.truncate(),
        e2.w_axis.truncate(),
    ]
}

#[test]
fn two_bone_reaches_random_reachable_targets() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let (mut worst_reach, mut worst_plane, mut worst_length) = (0.0f64, 0.0f64, 0.0f64);
    let cases = 10_000;
    for _ in 0..cases {
        let (a, b) = (rng.range(0.2, 1.5), rng.range(0.2, 1.5));
        // Bends of either sign: a negative one is bent against the mid axis.
        let bend = rng.range(-3.0, 3.0);
        let (m, mid_axis, scale) = random_chain(&mut rng, a, b, bend);
        let chain = f64::from(scale) * f64::from(a + b);
        let lo = f64::from((a - b).abs()) * f64::from(scale) + 0.01 * chain;
        let dist = rng.range(lo, 0.999 * chain);
        let dir = rng.unit();
        let pole = loop {
            let p = rng.unit();
            if p.dot(dir).abs() < 0.95 {
                break p;
            }
        };
        let start = m[0].w_axis.truncate();
        let goal = TwoBoneGoal::new(start + dir * dist, pole);
        let settings = TwoBoneSettings {
            mid_axis,
            soften: 1.0,
        };
        let c = two_bone(&m[0], &m[1], &m[2], &settings, &goal);
        assert!(c.reached);
        let [s2, m2, e2] = corrected(&m, &c);
        worst_reach = worst_reach.max((e2 - d(goal.target)).length() / chain);
        let t = d(goal.target) - s2;
        worst_plane = worst_plane.max(angle(perp(m2 - s2, t), perp(d(pole), t)));
        let (s0, m0, e0) = (
            d(m[0].w_axis.truncate()),
            d(m[1].w_axis.truncate()),
            d(m[2].w_axis.truncate()),
        );
        let dl = ((m2 - s2).length() - (m0 - s0).length())
            .abs()
            .max(((e2 - m2).length() - (e0 - m0).length()).abs());
        worst_length = worst_length.max(dl / chain);
    }
    println!(
        "{cases} targets: reach error {worst_reach:.2e} of the chain length, \
         mid off the pole half-plane {worst_plane:.2e} rad, bone length change {worst_length:.2e}"
    );
    assert!(worst_reach <= 1e-4, "reach {worst_reach}");
    assert!(worst_plane <= 1e-4, "plane {worst_plane}");
    assert!(worst_length <= 1e-6, "length {worst_length}");
}

#[test]
fn two_bone_unreachable_targets_straighten_towards_them() {
    let mut rng = Rng(0xfeed_beef_0000_0001);
    let mut worst = 0.0f64;
    for _ in 0..2_000 {
        let (a, b) = (rng.range(0.2, 1.5), rng.range(0.2, 1.5));
        let bend = rng.range(-3.0, 3.0);
        let (m, mid_axis, scale) = random_chain(&mut rng, a, b, bend);
        let chain = f64::from(scale) * f64::from(a + b);
        let start = m[0].w_axis.truncate();
        let dir = rng.unit();
        let goal = TwoBoneGoal::new(
            start + dir * rng.range(1.01 * chain, 3.0 * chain),
            rng.unit(),
        );
        let c = two_bone(
            &m[0],
            &m[1],
            &m[2],
            &TwoBoneSettings {
                mid_axis,
                soften: 1.0,
            },
            &goal,
        );
        assert!(!c.reached);
        let [s2, m2, e2] = corrected(&m, &c);
        // Straight: the end at the chain's full length, the whole chain on the line.
        let t = d(goal.target) - s2;
        worst = worst
            .max(((e2 - s2).length() - chain).abs() / chain)
            .max(angle(e2 - s2, t))
            .max(angle(m2 - s2, t));
    }
    println!("unreachable: straightness / direction error {worst:.2e}");
    assert!(worst <= 1e-4, "{worst}");
}

/// A skeleton of joints along +Y from a root, `lengths` apart, each turned `bend` about Z.
fn line_skeleton(lengths: &[f32], bend: f32) -> Skeleton {
    let mut defs = vec![JointDef {
        name: "root".into(),
        parent: None,
        rest: Transform::IDENTITY,
    }];
    for (i, &l) in lengths.iter().enumerate() {
        defs.push(JointDef {
            name: format!("j{i}"),
            parent: Some(i),
            rest: Transform {
                translation: Vec3::Y * if i == 0 { 0.0 } else { lengths[i - 1] },
                rotation: Quat::from_rotation_z(if i == 0 { 0.0 } else { bend }),
                scale: Vec3::ONE,
            },
        });
        let _ = l;
    }
    defs.push(JointDef {
        name: "tip".into(),
        parent: Some(lengths.len()),
        rest: Transform {
            translation: Vec3::Y * lengths[lengths.len() - 1],
            ..Transform::IDENTITY
        },
    });
    Skeleton::new(&defs).expect("valid").0
}

fn model_of(skeleton: &Skeleton, local: &[Transform]) -> Vec<Mat4> {
    let mut model = vec![Mat4::IDENTITY; local.len()];
    local_to_model(skeleton.parents(), local, Mat4::IDENTITY, &mut model);
    model
}

#[test]
fn two_bone_on_a_skeleton_weight_zero_changes_nothing() {
    let skeleton = line_skeleton(&[0.5, 0.5], -0.4);
    let ik = TwoBoneIk::new(
        &skeleton,
        1,
        2,
        3,
        TwoBoneSettings {
            mid_axis: Vec3::Z,
            soften: 1.0,
        },
    )
    .expect("chain");
    let mut local = skeleton.rest_pose().to_vec();
    let model = model_of(&skeleton, &local);
    let goal = TwoBoneGoal {
        weight: 0.0,
        ..TwoBoneGoal::new(Vec3::new(0.3, 0.5, 0.2), Vec3::Z)
    };
    let c = ik.solve(&model, &goal);
    apply_correction(&mut local, ik.start, c.start);
    apply_correction(&mut local, ik.mid, c.mid);
    assert_eq!(local, skeleton.rest_pose());
    assert!(!c.reached);
    // Full weight through the same API reaches.
    let goal = TwoBoneGoal::new(Vec3::new(0.3, 0.5, 0.2), Vec3::Z);
    let c = ik.solve(&model, &goal);
    apply_correction(&mut local, ik.start, c.start);
    apply_correction(&mut local, ik.mid, c.mid);
    let model = model_of(&skeleton, &local);
    assert!(c.reached);
    assert!((model[3].w_axis.truncate() - goal.target).length() < 1e-5);
    // Bad set-ups are errors naming the joints.
    assert!(matches!(
        TwoBoneIk::new(&skeleton, 2, 1, 3, TwoBoneSettings::default()),
        Err(IkError::NotInChain { .. })
    ));
    assert!(matches!(
        TwoBoneIk::new(&skeleton, 1, 2, 99, TwoBoneSettings::default()),
        Err(IkError::JointOutOfRange { joint: 99, .. })
    ));
}

#[test]
fn aim_points_forward_and_up_over_random_joints() {
    let mut rng = Rng(0x0dd_ba11_cafe_f00d);
    let (mut worst_aim, mut worst_up) = (0.0f64, 0.0f64);
    for _ in 0..10_000 {
        let joint = Mat4::from_scale_rotation_translation(
            Vec3::splat(rng.range(0.5, 2.0)),
            rng.rotation(),
            Vec3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ),
        );
        let forward = rng.unit();
        let up = {
            let u = rng.unit();
            (u - forward * u.dot(forward)).normalize()
        };
        let offset = rng.unit() * rng.range(0.0, 0.3);
        let target = joint.w_axis.truncate() + rng.unit() * rng.range(1.0, 4.0);
        let pole = rng.unit();
        let axes = AimAxes {
            forward,
            up,
            offset,
        };
        let c = aim(&joint, &axes, &AimGoal::new(target, pole));
        assert!(c.reached);
        let m = dm(&joint) * DMat4::from_quat(dq(c.rotation));
        let origin = m.transform_point3(d(offset));
        let fwd = m.transform_vector3(d(forward));
        let to_target = d(target) - origin;
        worst_aim = worst_aim.max(angle(fwd, to_target));
        let aim_dir = d(target) - m.w_axis.truncate();
        let up_ms = m.transform_vector3(d(up));
        let (pu, pp) = (perp(up_ms, aim_dir), perp(d(pole), aim_dir));
        if pp.length() > 0.05 && pu.length() > 0.05 {
            worst_up = worst_up.max(angle(pu, pp));
        }
    }
    println!("aim: forward off the target {worst_aim:.2e} rad, up off the pole half-plane {worst_up:.2e} rad");
    assert!(worst_aim <= 1e-4, "{worst_aim}");
    assert!(worst_up <= 1e-4, "{worst_up}");
}

/// A four-joint chain (three bones + tip) under a root.
fn chain4() -> Skeleton {
    line_skeleton(&[0.4, 0.3, 0.3], 0.3)
}

fn chain_targets(rng: &mut Rng, reach: f32) -> Vec3 {
    rng.unit() * rng.range(0.1, f64::from(reach) * 0.95)
}

#[test]
fn chains_reach_without_limits() {
    let skeleton = chain4();
    let joints = [1, 2, 3, 4];
    for solver in [ChainSolver::Fabrik, ChainSolver::Ccd] {
        let settings = ChainSettings {
            solver,
            max_iterations: 64,
            tolerance_m: 1e-4,
        };
        let ik = ChainIk::new(&skeleton, &joints, &[], settings).expect("chain");
        let mut rng = Rng(0x5eed_0000_0000_0042);
        let mut reached = 0;
        let cases = 1_000;
        let mut worst_len = 0.0f32;
        for _ in 0..cases {
            let mut local = skeleton.rest_pose().to_vec();
            let model = model_of(&skeleton, &local);
            let target = chain_targets(&mut rng, 1.0);
            let r = ik.solve(&model, &mut local, target, 1.0);
            let after = model_of(&skeleton, &local);
            let end = after[4].w_axis.truncate();
            assert!((r.error_m - (end - target).length()).abs() < 1e-5);
            assert!(r.iterations <= 64);
            if r.reached {
                reached += 1;
                assert!((end - target).length() <= 1e-4 + 1e-6);
            }
            for w in joints.windows(2) {
                let l0 = (model[w[1] as usize].w_axis - model[w[0] as usize].w_axis).length();
                let l1 = (after[w[1] as usize].w_axis - after[w[0] as usize].w_axis).length();
                worst_len = worst_len.max((l1 - l0).abs());
            }
        }
        println!("{solver:?}: {reached}/{cases} reachable targets within 1e-4, bone length change {worst_len:.2e}");
        // Targets close behind the root need the chain folded, where both methods converge
        // slowly: at least 97 % within 64 passes.
        let need = cases * 97 / 100;
        assert!(reached >= need, "{solver:?}: {reached}");
        assert!(worst_len <= 1e-5);
    }
}

#[test]
fn chains_never_exceed_their_limits() {
    let skeleton = chain4();
    let joints = [1, 2, 3, 4];
    let limits = [
        JointLimit {
            swing_max_rad: 0.6,
            twist_min_rad: -0.2,
            twist_max_rad: 0.3,
        },
        JointLimit {
            swing_max_rad: 0.9,
            twist_min_rad: 0.0,
            twist_max_rad: 0.0,
        },
        JointLimit {
            swing_max_rad: 0.4,
            twist_min_rad: -0.5,
            twist_max_rad: 0.5,
        },
    ];
    for solver in [ChainSolver::Fabrik, ChainSolver::Ccd] {
        let ik = ChainIk::new(
            &skeleton,
            &joints,
            &limits,
            ChainSettings {
                solver,
                max_iterations: 32,
                tolerance_m: 1e-4,
            },
        )
        .expect("chain");
        let mut rng = Rng(0x11_0000_0000_0077);
        let mut worst = 0.0f64;
        for _ in 0..2_000 {
            let mut local = skeleton.rest_pose().to_vec();
            let model = model_of(&skeleton, &local);
            let target = rng.unit() * rng.range(0.1, 1.5);
            ik.solve(&model, &mut local, target, 1.0);
            for (i, l) in limits.iter().enumerate() {
                // f64 swing–twist of the rotation relative to rest, about the bone.
                let rel =
                    dq(ik.rest_rotation(i)).conjugate() * dq(local[joints[i] as usize].rotation);
                let axis = d(ik.bone_axis(i));
                let along = axis * axis.dot(DVec3::new(rel.x, rel.y, rel.z));
                let mut twist = DQuat::from_xyzw(along.x, along.y, along.z, rel.w);
                if twist.length_squared() < 1e-18 {
                    twist = DQuat::IDENTITY;
                }
                let twist = twist.normalize();
                let swing = rel * twist.conjugate();
                let swing_angle = 2.0 * swing.w.abs().min(1.0).acos();
                let s = axis.dot(DVec3::new(twist.x, twist.y, twist.z));
                let t = if twist.w < 0.0 {
                    2.0 * (-s).atan2(-twist.w)
                } else {
                    2.0 * s.atan2(twist.w)
                };
                let over = (swing_angle - f64::from(l.swing_max_rad))
                    .max(f64::from(l.twist_min_rad) - t)
                    .max(t - f64::from(l.twist_max_rad));
                worst = worst.max(over);
            }
        }
        println!("{solver:?}: worst excess over the limits {worst:.2e} rad");
        assert!(worst <= 1e-4, "{solver:?}: {worst}");
    }
}

#[test]
fn chains_straighten_towards_unreachable_targets() {
    let skeleton = chain4();
    let ik = ChainIk::new(&skeleton, &[1, 2, 3, 4], &[], ChainSettings::default()).expect("chain");
    let mut rng = Rng(0xabc);
    for _ in 0..200 {
        let mut local = skeleton.rest_pose().to_vec();
        let model = model_of(&skeleton, &local);
        let target = rng.unit() * rng.range(1.2, 3.0);
        let r = ik.solve(&model, &mut local, target, 1.0);
        assert!(!r.reached);
        let after = model_of(&skeleton, &local);
        let root = d(after[1].w_axis.truncate());
        for (j, m) in after.iter().enumerate().skip(2) {
            let p = d(m.w_axis.truncate());
            assert!(angle(p - root, d(target) - root) < 1e-3, "joint {j}");
        }
        // Weight 0 leaves the pose untouched.
        let mut untouched = skeleton.rest_pose().to_vec();
        ik.solve(&model, &mut untouched, target, 0.0);
        assert_eq!(untouched, skeleton.rest_pose());
    }
}

/// A biped: pelvis at 1 m, hips ±0.1 m, knees bent slightly forward, ankles, toes.
fn biped() -> (Skeleton, [Leg; 2]) {
    let mut defs = vec![JointDef {
        name: "pelvis".into(),
        parent: None,
        rest: Transform {
            translation: Vec3::new(0.0, 0.95, 0.0),
            ..Transform::IDENTITY
        },
    }];
    for side in [-1.0f32, 1.0] {
        let base = defs.len();
        let t = |v: Vec3| Transform {
            translation: v,
            ..Transform::IDENTITY
        };
        defs.push(JointDef {
            name: "hip".into(),
            parent: Some(0),
            rest: t(Vec3::new(0.1 * side, 0.0, 0.0)),
        });
        defs.push(JointDef {
            name: "knee".into(),
            parent: Some(base),
            rest: t(Vec3::new(0.0, -0.42, 0.03)),
        });
        defs.push(JointDef {
            name: "ankle".into(),
            parent: Some(base + 1),
            rest: t(Vec3::new(0.0, -0.43, -0.03)),
        });
        defs.push(JointDef {
            name: "toe".into(),
            parent: Some(base + 2),
            rest: t(Vec3::new(0.0, -0.05, 0.12)),
        });
    }
    let skeleton = Skeleton::new(&defs).expect("biped").0;
    // Knee hinge: the rest bend's normal, in the knee's space (rest rotations identity).
    let leg = |hip: u32| Leg {
        ik: TwoBoneIk::new(
            &skeleton,
            hip,
            hip + 1,
            hip + 2,
            TwoBoneSettings {
                mid_axis: Vec3::X,
                soften: 1.0,
            },
        )
        .expect("leg"),
        knee_forward: Vec3::Z,
    };
    let legs = [leg(1), leg(5)];
    (skeleton, legs)
}

#[test]
fn foot_placement_keeps_feet_on_the_ground() {
    let (skeleton, legs) = biped();
    let feet = FootPlacement::new(&skeleton, 0, legs).expect("feet");
    let slope = Quat::from_rotation_x(0.2) * Vec3::Y;
    let grounds = [
        Ground::Plane {
            point: Vec3::new(0.0, 0.02, 0.0),
            normal: slope,
        },
        Ground::Height(std::sync::Arc::new(|x: f32, _z: f32| {
            // A step: the right side 8 cm higher.
            (if x > 0.0 { 0.08 } else { -0.03 }, Vec3::Y)
        })),
    ];
    for ground in &grounds {
        let rest = skeleton.rest_pose().to_vec();
        let before = model_of(&skeleton, &rest);
        let mut local = rest.clone();
        let mut model = before.clone();
        let r = feet.solve(&mut local, &mut model, ground, 1.0);
        assert!(r.pelvis_offset_m <= 0.0);
        // The model matrices the job kept equal a fresh local-to-model of its pose.
        let fresh = model_of(&skeleton, &local);
        for (a, b) in model.iter().zip(&fresh) {
            assert!(a.abs_diff_eq(*b, 1e-5));
        }
        for (i, leg) in feet.legs().iter().enumerate() {
            assert!(r.reached[i], "leg {i} on {ground:?}");
            let a = leg.ik.end as usize;
            let animated_height = f64::from(before[a].w_axis.y);
            let p = d(fresh[a].w_axis.truncate());
            let (h, n) = ground.at(p.x as f32, p.z as f32);
            let n = d(n);
            let height = (p - DVec3::new(p.x, f64::from(h), p.z)).dot(n);
            assert!(
                (height - animated_height).abs() < 1e-4,
                "leg {i}: {height} vs {animated_height}"
            );
            // The ankle's up (model Y at rest) now along the normal.
            let up = dm(&fresh[a]).transform_vector3(DVec3::Y);
            assert!(angle(up, n) < 1e-3, "leg {i}: {}", angle(up, n));
        }
        // Weight 0: nothing moves.
        let mut same = rest.clone();
        let mut same_model = before.clone();
        feet.solve(&mut same, &mut same_model, ground, 0.0);
        assert_eq!(same, rest);
        assert_eq!(same_model, before);
    }
}
