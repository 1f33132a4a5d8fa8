//! The IK jobs against the cases of ozz-animation's own tests
//! (`ik_two_bone_job_tests.cc`, `ik_aim_job_tests.cc`): same poses, same expectations,
//! tolerance 2e-3 on quaternion components as there (compared as rotations: `q` and `−q`
//! are the same).

use super::*;
use glam::{EulerRot, Mat4, Quat, Vec3, Vec4};
use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};

fn assert_rot(q: Quat, expected: Quat, what: &str) {
    let d = (Vec4::from(q) - Vec4::from(expected))
        .abs()
        .max_element()
        .min((Vec4::from(q) + Vec4::from(expected)).abs().max_element());
    assert!(d <= 2e-3, "{what}: {q:?} vs {expected:?}");
}

fn axis_angle(axis: Vec3, angle: f32) -> Quat {
    Quat::from_axis_angle(axis, angle)
}

/// ozz's chain: start at the origin, mid at +Y turned 90° about Z, end at (1, 1, 0).
fn chain() -> (Mat4, Mat4, Mat4, Vec3) {
    let start = Mat4::IDENTITY;
    let mid = Mat4::from_rotation_translation(axis_angle(Vec3::Z, FRAC_PI_2), Vec3::Y);
    let end = Mat4::from_translation(Vec3::new(1.0, 1.0, 0.0));
    let mid_axis = (start.w_axis - mid.w_axis)
        .truncate()
        .cross((end.w_axis - mid.w_axis).truncate());
    (start, mid, end, mid_axis)
}

fn settings(mid_axis: Vec3, soften: f32) -> TwoBoneSettings {
    TwoBoneSettings { mid_axis, soften }
}

/// End position after the corrections, the way ozz's `_ExpectReached` rebuilds it.
fn corrected_end(start: &Mat4, mid: &Mat4, end: &Mat4, c: &TwoBoneCorrection) -> Vec3 {
    let mid_local = start.inverse() * *mid;
    let end_local = mid.inverse() * *end;
    let s = *start * Mat4::from_quat(c.start);
    let m = s * mid_local * Mat4::from_quat(c.mid);
    (m * end_local).w_axis.truncate()
}

fn expect_reached(
    start: &Mat4,
    mid: &Mat4,
    end: &Mat4,
    goal: &TwoBoneGoal,
    c: &TwoBoneCorrection,
    yes: bool,
) {
    let d = (corrected_end(start, mid, end, c) - goal.target).length();
    assert_eq!(d < 1e-2, yes, "distance {d}");
    assert_eq!(c.reached, yes);
}

#[test]
fn two_bone_validity() {
    assert!(settings(Vec3::Z, 1.0).validate().is_ok());
    assert!(matches!(
        settings(Vec3::new(0.0, 0.0, 2.0), 1.0).validate(),
        Err(IkError::NotNormalized { .. })
    ));
    assert!(settings(Vec3::Z, f32::NAN).validate().is_err());
}

#[test]
fn two_bone_start_joint_correction_under_parents() {
    let (bs, bm, be, mid_axis) = chain();
    let parents = [
        Mat4::IDENTITY,
        Mat4::from_translation(Vec3::Y),
        Mat4::from_euler(EulerRot::YXZ, PI / 3.0, 0.0, 0.0),
        Mat4::from_scale(Vec3::splat(2.0)),
        Mat4::from_scale(Vec3::new(1.0, 2.0, 1.0)),
        Mat4::from_scale(Vec3::splat(-3.0)),
    ];
    for parent in parents {
        let (s, m, e) = (parent * bs, parent * bm, parent * be);
        let set = settings(mid_axis, 1.0);
        let pole = parent.transform_vector3(Vec3::Y);
        for (t, expected) in [
            (Vec3::new(1.0, 1.0, 0.0), Quat::IDENTITY),
            (Vec3::new(0.0, 1.0, 1.0), axis_angle(Vec3::Y, -FRAC_PI_2)),
            (Vec3::new(0.0, 1.0, -1.0), axis_angle(Vec3::Y, FRAC_PI_2)),
        ] {
            let goal = TwoBoneGoal::new(parent.transform_point3(t), pole);
            let c = two_bone(&s, &m, &e, &set, &goal);
            expect_reached(&s, &m, &e, &goal, &c, true);
            assert_rot(c.start, expected, "start");
            assert_rot(c.mid, Quat::IDENTITY, "mid");
        }
    }
}

#[test]
fn two_bone_pole() {
    let (s, m, e, mid_axis) = chain();
    let set = settings(mid_axis, 1.0);
    for (pole, t, expected) in [
        (Vec3::Y, Vec3::new(1.0, 1.0, 0.0), Quat::IDENTITY),
        (
            Vec3::Z,
            Vec3::new(1.0, 0.0, 1.0),
            axis_angle(Vec3::X, FRAC_PI_2),
        ),
        (
            -Vec3::Z,
            Vec3::new(1.0, 0.0, -1.0),
            axis_angle(Vec3::X, -FRAC_PI_2),
        ),
        (
            Vec3::X,
            Vec3::new(1.0, -1.0, 0.0),
            axis_angle(Vec3::Z, -FRAC_PI_2),
        ),
        (
            -Vec3::X,
            Vec3::new(-1.0, 1.0, 0.0),
            axis_angle(Vec3::Z, FRAC_PI_2),
        ),
    ] {
        let goal = TwoBoneGoal::new(t, pole);
        let c = two_bone(&s, &m, &e, &set, &goal);
        expect_reached(&s, &m, &e, &goal, &c, true);
        assert_rot(c.start, expected, "start");
        assert_rot(c.mid, Quat::IDENTITY, "mid");
    }
}

#[test]
fn two_bone_zero_scale() {
    let z = Mat4::from_scale(Vec3::ZERO);
    let c = two_bone(
        &z,
        &z,
        &z,
        &TwoBoneSettings::default(),
        &TwoBoneGoal::new(Vec3::ZERO, Vec3::Y),
    );
    assert_rot(c.start, Quat::IDENTITY, "start");
    assert_rot(c.mid, Quat::IDENTITY, "mid");
}

#[test]
fn two_bone_soften() {
    let (s, m, e, mid_axis) = chain();
    let cases = [
        (2.0, 1.0, true),
        (2.0 * 0.5, 0.5, true),
        (2.0 * 0.4, 0.5, true),
        (2.0 * 0.6, 0.5, false),
        (2.0 * 0.6, 0.0, false),
        (2.0, 0.5, false),
        (3.0, 1.0, false),
    ];
    for (x, soften, reached) in cases {
        let goal = TwoBoneGoal::new(Vec3::new(x, 0.0, 0.0), Vec3::Y);
        let c = two_bone(&s, &m, &e, &settings(mid_axis, soften), &goal);
        expect_reached(&s, &m, &e, &goal, &c, reached);
        if x == 2.0 && soften == 1.0 {
            assert_rot(c.start, axis_angle(Vec3::Z, -FRAC_PI_2), "start");
            assert_rot(c.mid, axis_angle(Vec3::Z, FRAC_PI_2), "mid");
        }
    }
}

#[test]
fn two_bone_twist() {
    let (s, m, e, mid_axis) = chain();
    let diagonal = Vec3::new(1.0, 1.0, 0.0).normalize();
    for (twist, expected) in [
        (0.0, Quat::IDENTITY),
        (FRAC_PI_2, axis_angle(diagonal, FRAC_PI_2)),
        (PI, axis_angle(diagonal, -PI)),
        (2.0 * PI, Quat::IDENTITY),
    ] {
        let goal = TwoBoneGoal {
            twist_rad: twist,
            ..TwoBoneGoal::new(Vec3::new(1.0, 1.0, 0.0), Vec3::Y)
        };
        let c = two_bone(&s, &m, &e, &settings(mid_axis, 1.0), &goal);
        expect_reached(&s, &m, &e, &goal, &c, true);
        assert_rot(c.start, expected, "start");
        assert_rot(c.mid, Quat::IDENTITY, "mid");
    }
}

#[test]
fn two_bone_weight() {
    let (s, m, e, mid_axis) = chain();
    for (weight, reached) in [
        (1.0, true),
        (1.1, true),
        (0.0, false),
        (-0.1, false),
        (0.5, false),
    ] {
        let goal = TwoBoneGoal {
            weight,
            ..TwoBoneGoal::new(Vec3::new(2.0, 0.0, 0.0), Vec3::Y)
        };
        let c = two_bone(&s, &m, &e, &settings(mid_axis, 1.0), &goal);
        expect_reached(&s, &m, &e, &goal, &c, reached);
        let w = weight.clamp(0.0, 1.0);
        assert_rot(c.start, axis_angle(Vec3::Z, -FRAC_PI_2 * w), "start");
        assert_rot(c.mid, axis_angle(Vec3::Z, FRAC_PI_2 * w), "mid");
        if w == 0.0 {
            assert_eq!((c.start, c.mid), (Quat::IDENTITY, Quat::IDENTITY));
        }
    }
}

#[test]
fn two_bone_pole_target_alignment() {
    let (s, m, e, mid_axis) = chain();
    let set = settings(mid_axis, 1.0);
    // Pole along the target: the start rotation is not unique, the end still reaches.
    let goal = TwoBoneGoal::new(Vec3::new(0.0, SQRT_2, 0.0), Vec3::Y);
    let c = two_bone(&s, &m, &e, &set, &goal);
    expect_reached(&s, &m, &e, &goal, &c, true);
    assert_rot(c.mid, Quat::IDENTITY, "mid");
    let goal = TwoBoneGoal::new(Vec3::new(0.001, SQRT_2, 0.0), Vec3::Y);
    let c = two_bone(&s, &m, &e, &set, &goal);
    expect_reached(&s, &m, &e, &goal, &c, true);
    assert_rot(c.start, axis_angle(Vec3::Z, FRAC_PI_4), "start");
    assert_rot(c.mid, Quat::IDENTITY, "mid");
    // Full extent along the pole: straight, not reached.
    let goal = TwoBoneGoal::new(Vec3::new(0.0, 3.0, 0.0), Vec3::Y);
    let c = two_bone(&s, &m, &e, &set, &goal);
    assert!(!c.reached);
    assert_rot(c.mid, axis_angle(Vec3::Z, FRAC_PI_2), "mid");
}

#[test]
fn two_bone_mid_axis() {
    let (s, m, e, mid_axis) = chain();
    let goal = TwoBoneGoal::new(Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
    let c = two_bone(&s, &m, &e, &settings(mid_axis, 1.0), &goal);
    expect_reached(&s, &m, &e, &goal, &c, true);
    assert_rot(c.start, Quat::IDENTITY, "start");
    assert_rot(c.mid, Quat::IDENTITY, "mid");
    // The opposite axis: the chain counts as bent backwards and folds through straight.
    let c = two_bone(&s, &m, &e, &settings(-mid_axis, 1.0), &goal);
    expect_reached(&s, &m, &e, &goal, &c, true);
    assert_rot(c.start, axis_angle(Vec3::Y, PI), "start");
    assert_rot(c.mid, axis_angle(Vec3::Z, PI), "mid");
    // Aligned joints: the axis alone decides the bend.
    let aligned_end = Mat4::from_translation(Vec3::new(0.0, 2.0, 0.0));
    let c = two_bone(&s, &m, &aligned_end, &settings(mid_axis, 1.0), &goal);
    expect_reached(&s, &m, &aligned_end, &goal, &c, true);
    assert_rot(c.start, Quat::IDENTITY, "start");
    assert_rot(c.mid, axis_angle(Vec3::Z, -FRAC_PI_2), "mid");
}

#[test]
fn two_bone_aligned_joints_and_target() {
    let s = Mat4::IDENTITY;
    let m = Mat4::from_translation(Vec3::X);
    let e = Mat4::from_translation(Vec3::new(2.0, 0.0, 0.0));
    let set = settings(Vec3::Z, 1.0);
    let goal = TwoBoneGoal::new(Vec3::new(2.0, 0.0, 0.0), Vec3::Y);
    let c = two_bone(&s, &m, &e, &set, &goal);
    expect_reached(&s, &m, &e, &goal, &c, true);
    assert_rot(c.start, Quat::IDENTITY, "start");
    assert_rot(c.mid, Quat::IDENTITY, "mid");
    let goal = TwoBoneGoal::new(Vec3::new(3.0, 0.0, 0.0), Vec3::Y);
    let c = two_bone(&s, &m, &e, &set, &goal);
    expect_reached(&s, &m, &e, &goal, &c, false);
    assert_rot(c.start, Quat::IDENTITY, "start");
    assert_rot(c.mid, Quat::IDENTITY, "mid");
}

#[test]
fn two_bone_zero_length_start_target() {
    let (s, m, e, mid_axis) = chain();
    let c = two_bone(
        &s,
        &m,
        &e,
        &settings(mid_axis, 1.0),
        &TwoBoneGoal::new(Vec3::ZERO, Vec3::Y),
    );
    assert_rot(c.start, Quat::IDENTITY, "start");
    // Folded completely to reach the start.
    assert_rot(c.mid, axis_angle(Vec3::Z, -FRAC_PI_2), "mid");
}

#[test]
fn two_bone_zero_length_bone_chain() {
    let i = Mat4::IDENTITY;
    let goal = TwoBoneGoal::new(Vec3::X, Vec3::Y);
    let c = two_bone(&i, &i, &i, &TwoBoneSettings::default(), &goal);
    assert!(c.start.is_finite() && c.mid.is_finite());
    expect_reached(&i, &i, &i, &goal, &c, false);
}

#[test]
fn two_bone_non_finite_goal_is_no_correction() {
    let (s, m, e, mid_axis) = chain();
    let goal = TwoBoneGoal::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y);
    assert_eq!(
        two_bone(&s, &m, &e, &settings(mid_axis, 1.0), &goal),
        TwoBoneCorrection::NONE
    );
}

// ---- aim (ik_aim_job_tests.cc) ----

fn aim_q(joint: &Mat4, forward: Vec3, up: Vec3, offset: Vec3, goal: AimGoal) -> AimCorrection {
    aim(
        joint,
        &AimAxes {
            forward,
            up,
            offset,
        },
        &goal,
    )
}

#[test]
fn aim_validity() {
    assert!(AimAxes::default().validate().is_ok());
    let bad = AimAxes {
        forward: Vec3::new(0.5, 0.0, 0.0),
        ..AimAxes::default()
    };
    assert!(matches!(bad.validate(), Err(IkError::NotNormalized { .. })));
}

#[test]
fn aim_correction_under_parents() {
    let parents = [
        Mat4::IDENTITY,
        Mat4::from_translation(Vec3::Y),
        Mat4::from_euler(EulerRot::YXZ, PI / 3.0, 0.0, 0.0),
        Mat4::from_scale(Vec3::splat(2.0)),
        Mat4::from_scale(Vec3::new(1.0, 2.0, 1.0)),
        Mat4::from_scale(Vec3::splat(-3.0)),
    ];
    for parent in parents {
        let pole = parent.transform_vector3(Vec3::Y);
        for (t, expected) in [
            (Vec3::X, Quat::IDENTITY),
            (-Vec3::X, axis_angle(Vec3::Y, PI)),
            (Vec3::Z, axis_angle(Vec3::Y, -FRAC_PI_2)),
            (-Vec3::Z, axis_angle(Vec3::Y, FRAC_PI_2)),
            (Vec3::new(1.0, 1.0, 0.0), axis_angle(Vec3::Z, FRAC_PI_4)),
            (Vec3::new(2.0, 2.0, 0.0), axis_angle(Vec3::Z, FRAC_PI_4)),
        ] {
            let goal = AimGoal::new(parent.transform_point3(t), pole);
            let c = aim_q(&parent, Vec3::X, Vec3::Y, Vec3::ZERO, goal);
            assert_rot(c.rotation, expected, "aim");
        }
    }
}

#[test]
fn aim_forward() {
    let goal = AimGoal::new(Vec3::X, Vec3::Y);
    for (forward, expected) in [
        (Vec3::X, Quat::IDENTITY),
        (-Vec3::X, axis_angle(Vec3::Y, -PI)),
        (Vec3::Z, axis_angle(Vec3::Y, FRAC_PI_2)),
    ] {
        let c = aim_q(&Mat4::IDENTITY, forward, Vec3::Y, Vec3::ZERO, goal);
        assert_rot(c.rotation, expected, "forward");
    }
}

#[test]
fn aim_up() {
    let goal = AimGoal::new(Vec3::X, Vec3::Y);
    for (up, expected) in [
        (Vec3::Y, Quat::IDENTITY),
        (-Vec3::Y, axis_angle(Vec3::X, PI)),
        (Vec3::Z, axis_angle(Vec3::X, -FRAC_PI_2)),
        (Vec3::Z * 2.0, axis_angle(Vec3::X, -FRAC_PI_2)),
        (Vec3::Z * 1e-9, axis_angle(Vec3::X, -FRAC_PI_2)),
        (Vec3::ZERO, Quat::IDENTITY),
    ] {
        let c = aim_q(&Mat4::IDENTITY, Vec3::X, up, Vec3::ZERO, goal);
        assert_rot(c.rotation, expected, "up");
    }
}

#[test]
fn aim_pole() {
    for (pole, expected) in [
        (Vec3::Y, Quat::IDENTITY),
        (-Vec3::Y, axis_angle(Vec3::X, PI)),
        (Vec3::Z, axis_angle(Vec3::X, FRAC_PI_2)),
        (Vec3::Z * 2.0, axis_angle(Vec3::X, FRAC_PI_2)),
        (Vec3::Z * 1e-9, axis_angle(Vec3::X, FRAC_PI_2)),
    ] {
        let c = aim_q(
            &Mat4::IDENTITY,
            Vec3::X,
            Vec3::Y,
            Vec3::ZERO,
            AimGoal::new(Vec3::X, pole),
        );
        assert_rot(c.rotation, expected, "pole");
    }
}

#[test]
fn aim_offset() {
    let goal = AimGoal::new(Vec3::X, Vec3::Y);
    let h = std::f32::consts::FRAC_1_SQRT_2;
    for (offset, expected, reached) in [
        (Vec3::ZERO, Quat::IDENTITY, true),
        (
            Vec3::new(0.0, h, 0.0),
            axis_angle(Vec3::Z, -FRAC_PI_4),
            true,
        ),
        (
            Vec3::new(0.5, 0.5, 0.0),
            axis_angle(Vec3::Z, -PI / 6.0),
            true,
        ),
        (
            Vec3::new(-0.5, 0.5, 0.0),
            axis_angle(Vec3::Z, -PI / 6.0),
            true,
        ),
        (
            Vec3::new(0.5, 0.0, 0.5),
            axis_angle(Vec3::Y, PI / 6.0),
            true,
        ),
        (
            Vec3::new(0.0, 1.0, 0.0),
            axis_angle(Vec3::Z, -FRAC_PI_2),
            true,
        ),
        (Vec3::new(0.0, 2.0, 0.0), Quat::IDENTITY, false),
    ] {
        let c = aim_q(&Mat4::IDENTITY, Vec3::X, Vec3::Y, offset, goal);
        assert_rot(c.rotation, expected, "offset");
        assert_eq!(c.reached, reached, "offset {offset}");
    }
    let translated = Mat4::from_translation(Vec3::Y);
    let c = aim_q(&translated, Vec3::X, Vec3::Y, Vec3::Y, goal);
    assert_rot(c.rotation, axis_angle(Vec3::Z, -FRAC_PI_2), "translated");
    assert!(c.reached);
}

#[test]
fn aim_twist() {
    for (twist, expected) in [
        (0.0, Quat::IDENTITY),
        (FRAC_PI_2, axis_angle(Vec3::X, FRAC_PI_2)),
        (-FRAC_PI_2, axis_angle(Vec3::X, -FRAC_PI_2)),
    ] {
        let goal = AimGoal {
            twist_rad: twist,
            ..AimGoal::new(Vec3::X, Vec3::Y)
        };
        let c = aim_q(&Mat4::IDENTITY, Vec3::X, Vec3::Y, Vec3::ZERO, goal);
        assert_rot(c.rotation, expected, "twist");
    }
}

#[test]
fn aim_aligned_target_up() {
    for (t, expected) in [
        (Vec3::X, Quat::IDENTITY),
        (Vec3::Y, axis_angle(Vec3::Z, FRAC_PI_2)),
        (Vec3::Y * 2.0, axis_angle(Vec3::Z, FRAC_PI_2)),
        (Vec3::Y * -2.0, axis_angle(Vec3::Z, -FRAC_PI_2)),
    ] {
        let c = aim_q(
            &Mat4::IDENTITY,
            Vec3::X,
            Vec3::Y,
            Vec3::ZERO,
            AimGoal::new(t, Vec3::Y),
        );
        assert_rot(c.rotation, expected, "aligned up");
    }
}

#[test]
fn aim_aligned_target_pole() {
    let c = aim_q(
        &Mat4::IDENTITY,
        Vec3::X,
        Vec3::Y,
        Vec3::ZERO,
        AimGoal::new(Vec3::X, Vec3::Y),
    );
    assert_rot(c.rotation, Quat::IDENTITY, "not aligned");
    let c = aim_q(
        &Mat4::IDENTITY,
        Vec3::X,
        Vec3::Y,
        Vec3::ZERO,
        AimGoal::new(Vec3::Y, Vec3::Y),
    );
    assert_rot(c.rotation, axis_angle(Vec3::Z, FRAC_PI_2), "aligned");
}

#[test]
fn aim_target_too_close() {
    let c = aim_q(
        &Mat4::IDENTITY,
        Vec3::X,
        Vec3::Y,
        Vec3::ZERO,
        AimGoal::new(Vec3::ZERO, Vec3::Y),
    );
    assert_rot(c.rotation, Quat::IDENTITY, "too close");
}

#[test]
fn aim_weight() {
    for (weight, expected) in [
        (1.0, axis_angle(Vec3::Y, -FRAC_PI_2)),
        (2.0, axis_angle(Vec3::Y, -FRAC_PI_2)),
        (0.5, axis_angle(Vec3::Y, -FRAC_PI_4)),
        (0.0, Quat::IDENTITY),
        (-0.5, Quat::IDENTITY),
    ] {
        let goal = AimGoal {
            weight,
            ..AimGoal::new(Vec3::Z, Vec3::Y)
        };
        let c = aim_q(&Mat4::IDENTITY, Vec3::X, Vec3::Y, Vec3::ZERO, goal);
        assert_rot(c.rotation, expected, "weight");
    }
}

#[test]
fn aim_zero_scale() {
    let z = Mat4::from_scale(Vec3::ZERO);
    let c = aim_q(
        &z,
        Vec3::X,
        Vec3::Y,
        Vec3::ZERO,
        AimGoal::new(Vec3::ZERO, Vec3::Y),
    );
    assert_rot(c.rotation, Quat::IDENTITY, "zero scale");
}

#[test]
fn arc_and_axis_rotations_keep_f32_precision_up_to_half_turns() {
    let mut s = 0x9e3779b97f4a7c15u64;
    let mut r = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    };
    let mut worst = 0.0f64;
    let mut worst_cs = 0.0f64;
    for _ in 0..100000 {
        let a = glam::Vec3A::new(r(), r(), r());
        let b = glam::Vec3A::new(r(), r(), r());
        let q = super::math::arc(a, b, glam::Vec3A::Z);
        let ra = (q.as_dquat() * glam::DVec3::new(a.x as f64, a.y as f64, a.z as f64)).normalize();
        let bb = glam::DVec3::new(b.x as f64, b.y as f64, b.z as f64).normalize();
        worst = worst.max((ra - bb).length());
        let axis = glam::Vec3A::new(r(), r(), r()).normalize();
        let ang = r() * 3.1;
        let q2 = super::math::axis_cos_sin(axis, ang.cos(), ang.sin());
        let q3 = glam::Quat::from_axis_angle(axis.into(), ang);
        worst_cs = worst_cs.max((q2.as_dquat().dot(q3.as_dquat()).abs() - 1.0).abs());
    }
    // Random pairs include nearly opposite vectors, where `(a × b, |a||b| + a·b)` alone
    // loses ~1e-4 rad.
    assert!(worst <= 1e-6, "arc {worst}");
    assert!(worst_cs <= 1e-6, "axis_cos_sin {worst_cs}");
}

#[test]
fn rsqrt4_stays_within_its_stated_error() {
    // Lengths² from 1e-12 to 1e12, the range the solvers feed it, against f64.
    let mut worst = 0.0f64;
    let mut x = 1e-12f32;
    while x < 1e12 {
        let v = glam::Vec4::new(x, x * 1.37, x * 2.71, x * 3.99);
        let r = super::math::rsqrt4(v);
        for (xi, ri) in v.to_array().iter().zip(r.to_array()) {
            let exact = 1.0 / f64::from(*xi).sqrt();
            worst = worst.max((f64::from(ri) - exact).abs() / exact);
        }
        x *= 1.0001;
    }
    assert!(worst < 5e-7, "rsqrt4 relative error {worst}");
}

/// f64 check of an aim: the forward axis turned onto the target direction and the up
/// axis into the target/pole half-plane (joint space = model space here).
fn aim_error(forward: Vec3, up: Vec3, target: Vec3, pole: Vec3, q: Quat) -> (f64, f64) {
    let q = q.as_dquat().normalize();
    let f = q * forward.as_dvec3();
    let u = q * up.as_dvec3();
    let t = target.as_dvec3().normalize();
    let along = f.angle_between(t);
    let perp = |v: glam::DVec3| v - t * v.dot(t);
    let plane = perp(u).angle_between(perp(pole.as_dvec3()));
    (along, plane)
}

#[test]
fn aim_frame_turn_is_exact_through_half_turns() {
    // Targets all around the joint, many near the half turn from forward (where Shepperd's
    // method must leave the w column), on the joint's frame set up once ([`AimIk`] path)
    // and per call ([`aim`]), against the general solve.
    let mut s = 0x2545f4914f6cdd1du64;
    let mut r = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    };
    let skeleton = crate::Skeleton::new(&[crate::JointDef {
        name: "j".into(),
        parent: None,
        rest: crate::Transform::IDENTITY,
    }])
    .unwrap()
    .0;
    let (mut worst_along, mut worst_plane) = (0.0f64, 0.0f64);
    for i in 0..20000 {
        let forward = Vec3::new(r(), r(), r()).normalize();
        let up = Vec3::new(r(), r(), r());
        let near_half = i % 2 == 0;
        let target = if near_half {
            -forward * 2.0 + Vec3::new(r(), r(), r()) * 1e-3
        } else {
            Vec3::new(r(), r(), r()) * 3.0
        };
        let pole = Vec3::new(r(), r(), r());
        let axes = AimAxes {
            forward,
            up,
            offset: Vec3::ZERO,
        };
        let ik = AimIk::new(&skeleton, 0, axes).unwrap();
        let goal = AimGoal::new(target, pole);
        let c = ik.solve(&[Mat4::IDENTITY], &goal);
        let c_free = aim(&Mat4::IDENTITY, &axes, &goal);
        assert_eq!(c.rotation, c_free.rotation);
        assert!(c.reached);
        assert!(
            (c.rotation.length() - 1.0).abs() < 1e-6,
            "{}",
            c.rotation.length()
        );
        let (along, plane) = aim_error(forward, up, target, pole, c.rotation);
        worst_along = worst_along.max(along);
        if up.cross(forward).length() > 1e-2 && pole.cross(target).length() > 1e-2 * target.length()
        {
            worst_plane = worst_plane.max(plane);
        }
    }
    assert!(worst_along < 1e-5, "forward off the target {worst_along}");
    assert!(
        worst_plane < 1e-4,
        "up off the pole half-plane {worst_plane}"
    );
}
