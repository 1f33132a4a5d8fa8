//! What LINEAR-rotation slerp vs nlerp changes on real assets.
//!
//! marionette samples LINEAR rotations with slerp (the glTF definition). nlerp is cheaper
//! and is what ozz uses. This measures the angle between the two at a quarter, half and
//! three quarters of every key interval of every rotation track in the bundled assets, and
//! the displacement it causes at the joint's farthest child (angle × bone length), so the
//! choice is a measured one. Results are printed (`--nocapture`) and recorded in
//! ARCHITECTURE.md.

mod common;
use common::*;
use marionette_core::sampling::{nlerp_shortest, slerp_shortest};
use marionette_core::Interpolation;

/// Rotation angle between two unit quaternions, robust for tiny angles (f64, atan2 form).
fn angle_between(p: glam::Quat, q: glam::Quat) -> f32 {
    let (p, q) = (p.to_array().map(f64::from), q.to_array().map(f64::from));
    let sign = if p.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let diff: f64 = p
        .iter()
        .zip(&q)
        .map(|(a, b)| (a - sign * b).powi(2))
        .sum::<f64>()
        .sqrt();
    let sum: f64 = p
        .iter()
        .zip(&q)
        .map(|(a, b)| (a + sign * b).powi(2))
        .sum::<f64>()
        .sqrt();
    (4.0 * diff.atan2(sum)) as f32
}

#[test]
fn nlerp_error_on_bundled_assets() {
    let assets = [
        "CesiumMan.glb",
        "Fox.glb",
        "RiggedSimple.glb",
        "RobotExpressive.glb",
        "BoxAnimated.glb",
        "InterpolationTest.glb",
        "../peer/pab_walk.glb",
        "../peer/pab_jog.glb",
        "../peer/pab_crossarms.glb",
    ];
    let mut overall = 0.0f32;
    for name in assets {
        let asset = load(name);
        let skel = &asset.model.skeleton;
        // Longest child offset per joint (bone length), in the asset's units.
        let mut bone = vec![0.0f32; skel.joint_count()];
        for (i, &p) in skel.parents().iter().enumerate() {
            if p != marionette_core::NO_PARENT {
                let len = skel.rest_pose()[i].translation.length();
                bone[p as usize] = bone[p as usize].max(len);
            }
        }
        let (mut worst_angle, mut worst_disp, mut intervals) = (0.0f32, 0.0f32, 0usize);
        for clip in &asset.model.clips {
            for track in clip
                .rotations
                .iter()
                .filter(|t| t.interpolation == Interpolation::Linear)
            {
                for k in 0..track.values.len().saturating_sub(1) {
                    let (a, b) = (track.values[k], track.values[k + 1]);
                    // Arc between the keys on the 4D sphere (rotation angle is twice this).
                    let phi = a.dot(b).abs().min(1.0).acos() as f64;
                    for alpha in [0.25f32, 0.5, 0.75] {
                        let angle =
                            angle_between(slerp_shortest(a, b, alpha), nlerp_shortest(a, b, alpha));
                        // Analytic: nlerp lands at arc atan2(α·sin φ, 1 − α + α·cos φ), slerp at α·φ.
                        let al = alpha as f64;
                        let nl = (al * phi.sin()).atan2(1.0 - al + al * phi.cos());
                        let expected = 2.0 * (nl - al * phi).abs();
                        assert!(
                            (angle as f64 - expected).abs() < 1e-5,
                            "{name}: measured {angle}, analytic {expected}"
                        );
                        worst_angle = worst_angle.max(angle);
                        worst_disp = worst_disp.max(angle * bone[track.target as usize]);
                    }
                    intervals += 1;
                }
            }
        }
        eprintln!(
            "{name}: {intervals} key intervals, max slerp-nlerp angle {worst_angle:.3e} rad, max displacement at child {worst_disp:.3e} (asset units)"
        );
        overall = overall.max(worst_angle);
    }
    assert!(
        overall > 0.0,
        "the two methods never differed: the measurement is broken"
    );
}
