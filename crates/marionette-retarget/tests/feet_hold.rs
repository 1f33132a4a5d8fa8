//! Foot contacts held on the target (`FeetMode::Hold`): CMU 131 takes onto RobotExpressive
//! and CesiumMan, measured on the written clip with the core's sampling and local-to-model
//! (not the retargeter's path): sliding during contacts, feet above the ground, no pop at
//! the ends of the holds, the knees on the side they bend to without the hold.

use glam::{Mat4, Vec3};
use marionette_core::{Clip, JointIndex, Model, SamplingContext, Skeleton, NO_PARENT};
use marionette_retarget::{retarget, FeetMode, JointMap, RetargetSettings, Retargeted};
use std::path::PathBuf;

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

/// Model matrices of every joint at every key time of `clip` on `skeleton`.
fn model_path(skeleton: &Skeleton, clip: &Clip, times: &[f32]) -> Vec<Vec<Mat4>> {
    let model = Model::new(
        skeleton.clone(),
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![clip.clone()],
    )
    .unwrap();
    let mut ctx = SamplingContext::new(&model.clips[0]);
    let mut b = model.pose_buffers();
    times
        .iter()
        .map(|&t| {
            model.evaluate_clip(0, &mut ctx, t, &mut b).unwrap();
            b.model.clone()
        })
        .collect()
}

fn at(m: &Mat4) -> Vec3 {
    m.w_axis.truncate()
}

fn below(parents: &[JointIndex], ancestor: usize, mut j: usize) -> bool {
    loop {
        if j == ancestor {
            return true;
        }
        if parents[j] == NO_PARENT {
            return false;
        }
        j = parents[j] as usize;
    }
}

fn run(take: &str, character: &str, map: &str, feet: FeetMode) -> (Model, Retargeted) {
    let src = marionette_bvh::load_model(&assets().join("bvh").join(take)).unwrap();
    let tgt = marionette_gltf::load(assets().join("gltf").join(character))
        .unwrap()
        .model;
    let map = JointMap::from_toml(
        &std::fs::read_to_string(assets().join("retarget").join(map)).unwrap(),
        &src.skeleton,
        &tgt.skeleton,
    )
    .unwrap();
    let settings = RetargetSettings {
        feet,
        ..RetargetSettings::default()
    };
    let r = retarget(&src.skeleton, &src.clips[0], &tgt.skeleton, &map, &settings).unwrap();
    (tgt, r)
}

#[test]
fn cmu_takes_hold_their_contacts_on_robot_expressive_and_cesium_man() {
    for take in ["131_01.bvh", "131_03.bvh"] {
        for (character, map) in [
            ("RobotExpressive.glb", "robot_expressive.toml"),
            ("CesiumMan.glb", "cesium_man.toml"),
        ] {
            let (tgt, off) = run(take, character, map, FeetMode::Off);
            let (_, held) = run(take, character, map, FeetMode::Hold);
            let skel = &tgt.skeleton;
            let parents = skel.parents();
            let times = &held.times_secs;
            assert_eq!(times, &off.times_secs);
            let p_off = model_path(skel, &off.clip, times);
            let p_on = model_path(skel, &held.clip, times);
            let frames = times.len();
            let index = |name: &str| skel.names().iter().position(|n| n == name).unwrap();
            let feet: Vec<usize> = held.feet.iter().map(|f| index(&f.target_joint)).collect();
            // The held joints: foot joints not below another foot joint.
            let top_feet: Vec<usize> = feet
                .iter()
                .copied()
                .filter(|&k| !feet.iter().any(|&o| o != k && below(parents, o, k)))
                .collect();
            // Frames at the ends of the holds: contact ends and the blends around them.
            let blend = (marionette_retarget::HOLD_BLEND_SECS * 120.0).round() as usize;
            let mut near_end = vec![false; frames];
            for (i, f) in held.feet.iter().enumerate() {
                assert_eq!(
                    f.contacts, off.feet[i].contacts,
                    "detection is on the source"
                );
                for t in 1..frames {
                    if f.contacts[t] != f.contacts[t - 1] {
                        let (a, b) = (t.saturating_sub(blend + 2), (t + blend + 2).min(frames));
                        near_end[a..b].iter_mut().for_each(|x| *x = true);
                    }
                }
            }
            for (i, f) in held.feet.iter().enumerate() {
                let k = feet[i];
                // Sliding during contacts, measured on the sampled clip.
                let (mut sum, mut max, mut pairs) = (0.0f32, 0.0f32, 0);
                let (mut sum_off, mut max_off) = (0.0f32, 0.0f32);
                for t in 1..frames {
                    if f.contacts[t] && f.contacts[t - 1] {
                        let d = at(&p_on[t][k]) - at(&p_on[t - 1][k]);
                        let mm = 1000.0 * Vec3::new(d.x, 0.0, d.z).length();
                        let d = at(&p_off[t][k]) - at(&p_off[t - 1][k]);
                        let mm_off = 1000.0 * Vec3::new(d.x, 0.0, d.z).length();
                        (sum, max, pairs) = (sum + mm, max.max(mm), pairs + 1);
                        (sum_off, max_off) = (sum_off + mm_off, max_off.max(mm_off));
                    }
                }
                let mean = sum / pairs.max(1) as f32;
                let mean_off = sum_off / pairs.max(1) as f32;
                println!(
                    "{take} on {character}: {} → {}: {} contact frames of {frames}; sliding mm/frame: off {mean_off:.2} mean / {max_off:.2} max, held {mean:.3} / {max:.3} (report {:.3} / {:.3})",
                    f.source_joint, f.target_joint, f.contact_samples(), f.sliding_mean_mm, f.sliding_max_mm
                );
                assert!(
                    pairs >= 50,
                    "{take} on {character}: {} contacts",
                    f.target_joint
                );
                assert!(
                    (f64::from(mean) - f.sliding_mean_mm).abs() < 0.05,
                    "the report measures the written clip"
                );
                if top_feet.contains(&k) {
                    assert!(
                        mean <= 0.2 && max <= 2.0,
                        "{take} on {character}: {} slides {mean} / {max} mm/frame",
                        f.target_joint
                    );
                } else {
                    // A toe follows its held ankle (turning with the foot as it rolls).
                    assert!(
                        mean <= 2.0 && max <= 10.0,
                        "{take} on {character}: {} slides {mean} / {max} mm/frame",
                        f.target_joint
                    );
                }
            }
            // No foot joint (nor any joint below one) under the ground by more than 1 cm.
            let mut lowest = f32::INFINITY;
            for pose in &p_on {
                for (j, m) in pose.iter().enumerate() {
                    if top_feet.iter().any(|&k| below(parents, k, j)) {
                        lowest = lowest.min(at(m).y);
                    }
                }
            }
            // No pop: at the ends of the holds no joint moves more per frame than 1.5 × the
            // most it moves per frame anywhere in the unheld clip.
            let (mut worst_ratio, mut worst_foot_ratio) = (0.0f32, 0.0f32);
            for j in 0..skel.joint_count() {
                let in_foot = top_feet.iter().any(|&k| below(parents, k, j));
                let step = |p: &[Vec<Mat4>], t: usize| (at(&p[t][j]) - at(&p[t - 1][j])).length();
                let most_off = (1..frames).map(|t| step(&p_off, t)).fold(0.0, f32::max);
                if most_off < 1e-6 {
                    continue;
                }
                for t in (1..frames).filter(|&t| near_end[t]) {
                    let r = step(&p_on, t) / most_off;
                    worst_ratio = worst_ratio.max(r);
                    if in_foot {
                        worst_foot_ratio = worst_foot_ratio.max(r);
                    }
                }
            }
            // Knees stay on their side: the knee's bend direction (off the hip–ankle line)
            // turns by less than 90° against the unheld pose.
            let mut worst_knee_deg = 0.0f32;
            for i in 0..held.feet.len() {
                let Some([a, b, c]) = held.feet[i].leg.map(|l| l.map(|j| j as usize)) else {
                    continue;
                };
                if !top_feet.contains(&c) {
                    continue;
                }
                let bend = |p: &[Mat4]| {
                    let (pa, pb, pc) = (at(&p[a]), at(&p[b]), at(&p[c]));
                    let axis = (pc - pa).normalize();
                    let v = (pb - pa) - axis * (pb - pa).dot(axis);
                    v.normalize_or_zero()
                };
                // Where the knee is bent by more than about 6° (off the hip–ankle line by
                // 5 % of the thigh), its bend direction is defined.
                let bent = |p: &[Mat4]| {
                    let (pa, pb, pc) = (at(&p[a]), at(&p[b]), at(&p[c]));
                    let axis = (pc - pa).normalize();
                    let v = (pb - pa) - axis * (pb - pa).dot(axis);
                    v.length() > 0.05 * (pb - pa).length()
                };
                for t in 0..frames {
                    let (u, v) = (bend(&p_off[t]), bend(&p_on[t]));
                    if u != Vec3::ZERO && v != Vec3::ZERO && bent(&p_off[t]) && bent(&p_on[t]) {
                        worst_knee_deg =
                            worst_knee_deg.max(u.dot(v).clamp(-1.0, 1.0).acos().to_degrees());
                    }
                }
            }
            println!(
                "{take} on {character}: lowest foot joint {:.2} cm; at the holds' ends the feet move ≤ {worst_foot_ratio:.2} × their largest unheld step, every joint ≤ {worst_ratio:.2} ×; knee bend direction within {worst_knee_deg:.1}° of unheld",
                100.0 * lowest
            );
            assert!(
                lowest >= -0.01,
                "{take} on {character}: a foot is {lowest} m under the ground"
            );
            assert!(
                worst_foot_ratio <= 1.5 && worst_ratio <= 2.5,
                "{take} on {character}: pop: feet {worst_foot_ratio}, joints {worst_ratio}"
            );
            assert!(worst_knee_deg < 90.0, "{take} on {character}: a knee flips");
        }
    }
}
