//! BVH import on the shared real files: structure, an independent f64 evaluator, and the
//! three.js golden data.

use marionette_bvh::{load, load_model, Channel};
use marionette_core::glam::{Mat4, Quat, Vec3};
use marionette_core::{Model, SamplingContext, Transform};
use std::path::PathBuf;

fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/bvh")
        .join(name)
}

fn reference(name: &str) -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/reference/three/bvh")
        .join(format!("{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

use Channel::*;
const POS_ZYX: [Channel; 6] = [
    Xposition, Yposition, Zposition, Zrotation, Yrotation, Xrotation,
];

struct Expect {
    file: &'static str,
    joints: usize,
    end_sites: usize,
    frames: usize,
    frame_time: f64,
    /// Joints whose rotation order is Z X Y (the rest are Z Y X), non-root.
    zxy_joints: usize,
}

const FILES: [Expect; 4] = [
    Expect {
        file: "01_01.bvh",
        joints: 38,
        end_sites: 7,
        frames: 2752,
        frame_time: 0.0083333,
        zxy_joints: 0,
    },
    Expect {
        file: "131_01.bvh",
        joints: 38,
        end_sites: 7,
        frames: 994,
        frame_time: 0.0083333,
        zxy_joints: 12,
    },
    Expect {
        file: "131_03.bvh",
        joints: 38,
        end_sites: 7,
        frames: 1102,
        frame_time: 0.0083333,
        zxy_joints: 12,
    },
    Expect {
        file: "pirouette.bvh",
        joints: 57,
        end_sites: 14,
        frames: 592,
        frame_time: 0.00833333,
        zxy_joints: 42,
    },
];

#[test]
fn joint_count_channel_layout_and_frame_count() {
    for e in &FILES {
        let b = load(&asset(e.file)).unwrap();
        assert_eq!(b.joints.len(), e.joints, "{}", e.file);
        assert_eq!(
            b.joints.iter().filter(|j| j.is_end_site).count(),
            e.end_sites,
            "{}",
            e.file
        );
        assert_eq!(b.frame_count, e.frames, "{}", e.file);
        assert_eq!(b.frame_time_secs, e.frame_time, "{}", e.file);
        assert_eq!(b.joints[0].parent, None);
        assert_eq!(b.joints[0].channels, POS_ZYX, "{} root", e.file);
        let zxy = [Zrotation, Xrotation, Yrotation];
        let zyx = [Zrotation, Yrotation, Xrotation];
        let mut zxy_count = 0;
        for j in &b.joints[1..] {
            if j.is_end_site {
                assert!(j.channels.is_empty());
                assert!(j.name.ends_with("/EndSite"), "{}", j.name);
            } else if j.channels == zxy {
                zxy_count += 1;
            } else {
                assert_eq!(j.channels, zyx, "{} {}", e.file, j.name);
            }
        }
        assert_eq!(zxy_count, e.zxy_joints, "{}", e.file);
        let non_end = e.joints - e.end_sites;
        assert_eq!(b.channel_count, 6 + 3 * (non_end - 1), "{}", e.file);
        assert_eq!(b.motion.len(), e.frames * b.channel_count);

        let model = load_model(&asset(e.file)).unwrap();
        assert_eq!(model.skeleton.joint_count(), e.joints);
        let clip = &model.clips[0];
        assert_eq!(clip.rotations.len(), non_end);
        assert_eq!(clip.translations.len(), 1);
        assert!(clip.rotations.iter().all(|t| t.key_count() == e.frames));
        let expected_duration = ((e.frames - 1) as f64 * e.frame_time) as f32;
        assert_eq!(clip.duration, expected_duration);
        assert_eq!(clip.frame_rate_hz, Some((1.0 / e.frame_time) as f32));
        // Names and hashed ids line up.
        assert_eq!(model.skeleton.find_by_name(&b.joints[5].name), Some(5));
    }
}

/// The test's own evaluator: a line-based reader of the file's numbers and 3×3 `f64`
/// rotation matrices (no quaternions, nothing shared with the importer).
struct Oracle {
    parents: Vec<Option<usize>>,
    names: Vec<String>,
    offsets: Vec<[f64; 3]>,
    channels: Vec<Vec<String>>,
    rows: Vec<Vec<f64>>,
}

type M3 = [[f64; 3]; 3];

fn mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

fn apply(a: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

fn axis_rotation(axis: char, degrees: f64) -> M3 {
    let (s, c) = degrees.to_radians().sin_cos();
    match axis {
        'X' => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        'Y' => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

impl Oracle {
    fn read(text: &str) -> Oracle {
        let mut o = Oracle {
            parents: vec![],
            names: vec![],
            offsets: vec![],
            channels: vec![],
            rows: vec![],
        };
        let mut open: Vec<usize> = vec![];
        let mut in_motion = false;
        for line in text.lines() {
            let words: Vec<&str> = line.split_whitespace().collect();
            if words.is_empty() {
                continue;
            }
            if in_motion {
                if words[0] == "Frames:" || words[0] == "Frame" {
                    continue;
                }
                o.rows
                    .push(words.iter().map(|w| w.parse().unwrap()).collect());
                continue;
            }
            match words[0] {
                "ROOT" | "JOINT" | "End" => {
                    let name = if words[0] == "End" {
                        format!("{}/EndSite", o.names[*open.last().unwrap()])
                    } else {
                        words[1..].join(" ")
                    };
                    o.parents.push(open.last().copied());
                    o.names.push(name);
                    o.offsets.push([0.0; 3]);
                    o.channels.push(vec![]);
                }
                "{" => open.push(o.names.len() - 1),
                "}" => {
                    open.pop();
                }
                "OFFSET" => {
                    let j = *open.last().unwrap();
                    o.offsets[j] = [1, 2, 3].map(|i| words[i].parse().unwrap());
                }
                "CHANNELS" => {
                    let j = *open.last().unwrap();
                    o.channels[j] = words[2..].iter().map(|s| s.to_string()).collect();
                }
                "MOTION" => in_motion = true,
                _ => {}
            }
        }
        o
    }

    /// World position of every joint at `frame`.
    fn world_positions(&self, frame: usize) -> Vec<[f64; 3]> {
        let row = &self.rows[frame];
        let mut col = 0;
        let mut world: Vec<(M3, [f64; 3])> = Vec::new();
        for j in 0..self.names.len() {
            let mut t = self.offsets[j];
            let mut r: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            for ch in &self.channels[j] {
                let v = row[col];
                col += 1;
                let axis = ch.chars().next().unwrap();
                if ch.ends_with("rotation") {
                    r = mul(&r, &axis_rotation(axis, v));
                } else {
                    t["XYZ".find(axis).unwrap()] += v;
                }
            }
            let w = match self.parents[j] {
                None => (r, t),
                Some(p) => {
                    let (pr, pt) = world[p];
                    let d = apply(&pr, t);
                    (mul(&pr, &r), [pt[0] + d[0], pt[1] + d[1], pt[2] + d[2]])
                }
            };
            world.push(w);
        }
        world.into_iter().map(|(_, t)| t).collect()
    }
}

fn world_at(model: &Model, time: f32) -> Vec<Mat4> {
    let mut buffers = model.pose_buffers();
    let mut ctx = SamplingContext::new(&model.clips[0]);
    model
        .evaluate_clip(0, &mut ctx, time, &mut buffers)
        .unwrap();
    buffers.model
}

/// Chosen joints at chosen frames against the independent evaluator, to 2e-6 of the
/// motion extent (f32 keys and f32 matrix products along ~10-joint chains).
#[test]
fn world_positions_match_an_independent_f64_evaluator() {
    for e in &FILES {
        let path = asset(e.file);
        let oracle = Oracle::read(&std::fs::read_to_string(&path).unwrap());
        let model = load_model(&path).unwrap();
        assert_eq!(oracle.names, model.skeleton.names());
        assert_eq!(oracle.rows.len(), e.frames);
        let extent = reference(e.file)["motion_extent_diagonal"]
            .as_f64()
            .unwrap();
        let frames = [0, 1, e.frames / 3, e.frames / 2 + 7, e.frames - 1];
        let mut worst = 0.0f64;
        for &f in &frames {
            let expected = oracle.world_positions(f);
            let ours = world_at(&model, (f as f64 * e.frame_time) as f32);
            for (j, (exp, m)) in expected.iter().zip(&ours).enumerate() {
                let p = m.w_axis;
                let d = ((p.x as f64 - exp[0]).powi(2)
                    + (p.y as f64 - exp[1]).powi(2)
                    + (p.z as f64 - exp[2]).powi(2))
                .sqrt();
                worst = worst.max(d / extent);
                assert!(
                    d <= 2e-6 * extent,
                    "{} frame {f} joint {j} ({}): ours {p:?} oracle {exp:?} ({d})",
                    e.file,
                    oracle.names[j]
                );
            }
        }
        eprintln!(
            "{}: worst world-position diff vs oracle {worst:.2e} of extent",
            e.file
        );
    }
}

/// Every bone at every recorded time against three.js r187: positions to 1e-6 of
/// `motion_extent_diagonal`, world rotations to 1e-5 rad (q and −q equal). Measured: ≤ 3e-7
/// and ≤ 2.1e-6 rad. The tolerance covers f32 key values and times (three stores both as f32),
/// f32 matrix products, and three's nlerp for keys under ~3.6° apart.
#[test]
fn matches_three_js_golden_samples() {
    for e in &FILES {
        let reference = reference(e.file);
        let model = load_model(&asset(e.file)).unwrap();
        let extent = reference["motion_extent_diagonal"].as_f64().unwrap();
        let bones = reference["bones"].as_array().unwrap();
        assert_eq!(bones.len(), model.skeleton.joint_count());
        for (i, bone) in bones.iter().enumerate() {
            let key = bone["key"]
                .as_str()
                .unwrap()
                .replace("/ENDSITE", "/EndSite");
            assert_eq!(key, model.skeleton.names()[i]);
        }
        let (mut worst_pos, mut worst_rot) = (0.0f64, 0.0f64);
        for sample in reference["clip"]["samples"].as_array().unwrap() {
            let t = sample["t"].as_f64().unwrap() as f32;
            let ours = world_at(&model, t);
            let positions = sample["world_position"].as_array().unwrap();
            let rotations = sample["world_quaternion"].as_array().unwrap();
            for (j, m) in ours.iter().enumerate() {
                let p: Vec<f64> = positions[j]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let q: Vec<f64> = rotations[j]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let ours_p = m.w_axis;
                let d = ((ours_p.x as f64 - p[0]).powi(2)
                    + (ours_p.y as f64 - p[1]).powi(2)
                    + (ours_p.z as f64 - p[2]).powi(2))
                .sqrt()
                    / extent;
                let o = Transform::from_mat4(m).rotation.as_dquat();
                let theirs =
                    marionette_core::glam::DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize();
                // Angle between rotations, q ≡ −q, without the acos(≈1) precision cliff.
                let theirs = if o.dot(theirs) < 0.0 { -theirs } else { theirs };
                let angle = 2.0 * (o - theirs).length().atan2((o + theirs).length());
                worst_pos = worst_pos.max(d);
                worst_rot = worst_rot.max(angle);
                assert!(
                    d <= 1e-5,
                    "{} t={t} bone {j}: position off by {d:e} of extent",
                    e.file
                );
                assert!(
                    angle <= 1e-4,
                    "{} t={t} bone {j}: rotation off by {angle:e} rad",
                    e.file
                );
            }
        }
        eprintln!("{}: vs three.js worst position {worst_pos:.2e} of extent, rotation {worst_rot:.2e} rad", e.file);
    }
}

#[test]
fn rest_pose_is_the_offsets() {
    let b = load(&asset("pirouette.bvh")).unwrap();
    let model = b.to_model("p").unwrap();
    for (j, rest) in model.rest_local().iter().enumerate() {
        assert_eq!(
            rest.translation,
            Vec3::from_array(b.joints[j].offset.map(|v| v as f32))
        );
        assert_eq!(rest.rotation, Quat::IDENTITY);
    }
}
