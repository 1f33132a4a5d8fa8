//! Retargeting on real skeletons, checked against the source clip with independent
//! arithmetic (the core's scalar sampling and local-to-model, not the retargeter's f64
//! path).

use glam::{Quat, Vec3};
use marionette_core::{Clip, Model, SamplingContext, Skeleton, Transform};
use marionette_retarget::{retarget, JointMap, MapSource, RetargetSettings};
use std::path::PathBuf;

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

fn bvh(name: &str) -> Model {
    marionette_bvh::load_model(&assets().join("bvh").join(name)).unwrap()
}

/// A model with `skeleton` and one clip, to evaluate the clip with the core's jobs.
fn with_clip(skeleton: &Skeleton, mut clip: Clip) -> Model {
    clip.weights.clear();
    Model::new(
        skeleton.clone(),
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![clip],
    )
    .unwrap()
}

/// Local and model poses of clip 0 of `model` at `t`.
fn pose(model: &Model, ctx: &mut SamplingContext, t: f32) -> (Vec<Transform>, Vec<glam::Mat4>) {
    let mut b = model.pose_buffers();
    model.evaluate_clip(0, ctx, t, &mut b).unwrap();
    (b.local, b.model)
}

fn quat_diff(a: Quat, b: Quat) -> f32 {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    (a - b).length()
}

/// Largest differences (rotation components, translation relative to max(1, |t|)) between
/// two clips on the same skeleton, at `times`.
fn clip_diff(skeleton: &Skeleton, a: &Clip, b: &Clip, times: &[f32]) -> (f32, f32) {
    let (ma, mb) = (
        with_clip(skeleton, a.clone()),
        with_clip(skeleton, b.clone()),
    );
    let (mut ca, mut cb) = (SamplingContext::new(a), SamplingContext::new(b));
    let (mut rot, mut tra) = (0.0f32, 0.0f32);
    for &t in times {
        let (la, _) = pose(&ma, &mut ca, t);
        let (lb, _) = pose(&mb, &mut cb, t);
        for (x, y) in la.iter().zip(&lb) {
            rot = rot.max(quat_diff(x.rotation, y.rotation));
            let scale = 1.0f32.max(y.translation.abs().max_element());
            tra = tra.max((x.translation - y.translation).abs().max_element() / scale);
            tra = tra.max((x.scale - y.scale).abs().max_element());
        }
    }
    (rot, tra)
}

fn key_times(clip: &Clip) -> Vec<f32> {
    let mut t: Vec<f32> = clip.all_times().flatten().copied().collect();
    t.sort_by(f32::total_cmp);
    t.dedup();
    let mids: Vec<f32> = t.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
    t.extend(mids);
    t
}

#[test]
fn a_clip_onto_its_own_skeleton_is_unchanged() {
    // BVH (identity rest rotations) and RobotExpressive (rest rotations everywhere, a
    // ×100 armature, animated translations and scales).
    let m = bvh("131_01.bvh");
    let map = JointMap::automatic(&m.skeleton, &m.skeleton).unwrap();
    assert_eq!(map.how, MapSource::SameNames);
    let r = retarget(
        &m.skeleton,
        &m.clips[0],
        &m.skeleton,
        &map,
        &RetargetSettings::default(),
    )
    .unwrap();
    assert_eq!(r.hip_height_ratio, 1.0);
    let (rot, tra) = clip_diff(&m.skeleton, &r.clip, &m.clips[0], &key_times(&m.clips[0]));
    println!("131_01 onto itself: rotation {rot:e}, translation {tra:e}");
    assert!(
        rot <= 1e-6 && tra <= 1e-6,
        "rotation {rot:e}, translation {tra:e}"
    );

    let robot = marionette_gltf::load(assets().join("gltf/RobotExpressive.glb"))
        .unwrap()
        .model;
    let map = JointMap::automatic(&robot.skeleton, &robot.skeleton).unwrap();
    assert_eq!(map.pairs.len(), robot.skeleton.joint_count());
    for clip in ["Walking", "Running", "Dance"] {
        let c = &robot.clips[robot.find_clip(clip).unwrap()];
        let r = retarget(
            &robot.skeleton,
            c,
            &robot.skeleton,
            &map,
            &RetargetSettings::default(),
        )
        .unwrap();
        let (rot, tra) = clip_diff(&robot.skeleton, &r.clip, c, &key_times(c));
        println!("RobotExpressive {clip} onto itself: rotation {rot:e}, translation {tra:e}");
        assert!(
            rot <= 1e-6 && tra <= 1e-6,
            "{clip}: rotation {rot:e}, translation {tra:e}"
        );
    }
}

#[test]
fn onto_the_scaled_skeleton_rotations_are_equal_and_the_root_is_scaled() {
    let source = bvh("131_01.bvh");
    let scaled = bvh("scaled_131_01.bvh");
    let map = JointMap::automatic(&source.skeleton, &scaled.skeleton).unwrap();
    let r = retarget(
        &source.skeleton,
        &source.clips[0],
        &scaled.skeleton,
        &map,
        &RetargetSettings::default(),
    )
    .unwrap();
    // The scaled file says 0.056444 (its offsets are printed to 5–6 digits).
    println!("hip-height ratio {}", r.hip_height_ratio);
    assert!(
        (r.hip_height_ratio - 0.056444).abs() < 2e-6,
        "{}",
        r.hip_height_ratio
    );
    let ratio = r.hip_height_ratio as f32;
    let (ms, mr, mz) = (
        &source,
        with_clip(&scaled.skeleton, r.clip.clone()),
        &scaled,
    );
    let (mut cs, mut cr, mut cz) = (
        SamplingContext::new(&ms.clips[0]),
        SamplingContext::new(&mr.clips[0]),
        SamplingContext::new(&mz.clips[0]),
    );
    let frames = source.clips[0].rotations[0].times.clone();
    let scaled_times = scaled.clips[0].rotations[0].times.clone();
    let (mut rot_vs_source, mut rot_vs_file, mut root_vs_ratio, mut root_vs_file) =
        (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for (f, &t) in frames.iter().enumerate() {
        let (ls, _) = pose(ms, &mut cs, t);
        let (lr, _) = pose(&mr, &mut cr, t);
        let (lz, _) = pose(mz, &mut cz, scaled_times[f]);
        for j in 0..ls.len() {
            rot_vs_source = rot_vs_source.max(quat_diff(lr[j].rotation, ls[j].rotation));
            rot_vs_file = rot_vs_file.max(quat_diff(lr[j].rotation, lz[j].rotation));
        }
        let expected: Vec3 = ratio * ls[0].translation;
        root_vs_ratio = root_vs_ratio.max((lr[0].translation - expected).abs().max_element());
        root_vs_file =
            root_vs_file.max((lr[0].translation - lz[0].translation).abs().max_element());
    }
    println!(
        "local rotations: {rot_vs_source:e} from 131_01, {rot_vs_file:e} from scaled_131_01's own; \
         root: {root_vs_ratio:e} m from ratio × source, {root_vs_file:e} m from scaled_131_01's own"
    );
    // The two files' offsets are printed to different digits, so bone directions differ
    // by ~1e-5 rad and the rest alignment turns by that much.
    assert!(rot_vs_source <= 5e-5, "{rot_vs_source:e}");
    assert!(rot_vs_file <= 1e-4, "{rot_vs_file:e}");
    assert!(root_vs_ratio <= 1e-6, "{root_vs_ratio:e}");
    assert!(root_vs_file <= 1e-4, "{root_vs_file:e}");
}

#[test]
fn motionbuilder_names_onto_3dsmax_names_through_the_built_in_maps() {
    let source = bvh("01_01.bvh");
    let target = bvh("131_01.bvh");
    let map = JointMap::automatic(&source.skeleton, &target.skeleton).unwrap();
    assert_eq!(
        map.how,
        MapSource::Conventions {
            source: "CMU MotionBuilder-friendly",
            target: "CMU 3dsMax-friendly"
        }
    );
    // Every joint but the end sites is placed.
    let unmapped = map.unmapped_targets(&target.skeleton);
    assert!(
        unmapped.iter().all(|n| n.ends_with("/EndSite")),
        "{unmapped:?}"
    );
    assert_eq!(map.pairs.len(), 31);
    let r = retarget(
        &source.skeleton,
        &source.clips[0],
        &target.skeleton,
        &map,
        &RetargetSettings::default(),
    )
    .unwrap();
    // Independent check: every target bone with one mapped child points, in model space,
    // where its source bone points (the core's f32 local-to-model on both sides).
    let mr = with_clip(&target.skeleton, r.clip.clone());
    let (mut cs, mut cr) = (
        SamplingContext::new(&source.clips[0]),
        SamplingContext::new(&r.clip),
    );
    let src_of = |k: u32| map.pairs.iter().find(|p| p.0 == k).map(|p| p.1);
    let bones: Vec<(usize, usize, usize, usize)> = (0..target.skeleton.joint_count())
        .filter_map(|m| {
            let k = target.skeleton.parents()[m];
            let (jm, jk) = (src_of(m as u32)?, src_of(k)?);
            let len = target.skeleton.rest_pose()[m].translation.length();
            (len > 1e-3).then_some((k as usize, m, jk as usize, jm as usize))
        })
        .collect();
    assert!(bones.len() >= 20, "{} bones", bones.len());
    let mut worst = 0.0f32;
    let mut root = 0.0f32;
    for &t in r.times_secs.iter().step_by(4) {
        let (_, ps) = pose(&source, &mut cs, t);
        let (_, pr) = pose(&mr, &mut cr, t);
        for &(k, m, jk, jm) in &bones {
            // atan2(|a × b|, a · b): f32 `acos` near 1 is only good to ~5e-4 rad.
            let dt = (pr[m].w_axis - pr[k].w_axis).truncate().as_dvec3();
            let ds = (ps[jm].w_axis - ps[jk].w_axis).truncate().as_dvec3();
            worst = worst.max(dt.cross(ds).length().atan2(dt.dot(ds)) as f32);
        }
        let expected = r.hip_height_ratio as f32 * ps[0].w_axis.truncate();
        root = root.max((pr[0].w_axis.truncate() - expected).length() / expected.length());
    }
    println!(
        "{} bones: largest direction difference {worst:e} rad; hips {root:e} relative",
        bones.len()
    );
    assert!(worst <= 1e-4, "{worst:e} rad");
    assert!(root <= 1e-5, "{root:e}");
}

#[test]
fn without_alignment_rotations_follow_the_rest_poses_as_they_are() {
    // With rest-relative transfer only, the root turns exactly as the source's.
    let source = bvh("01_01.bvh");
    let target = bvh("131_01.bvh");
    let map = JointMap::automatic(&source.skeleton, &target.skeleton).unwrap();
    let settings = RetargetSettings {
        align_rest_directions: false,
        ..RetargetSettings::default()
    };
    let r = retarget(
        &source.skeleton,
        &source.clips[0],
        &target.skeleton,
        &map,
        &settings,
    )
    .unwrap();
    let k = target.skeleton.find_by_name("Hips").unwrap();
    let track = r.clip.rotations.iter().find(|t| t.target == k).unwrap();
    let source_track = source.clips[0]
        .rotations
        .iter()
        .find(|t| t.target == 0)
        .unwrap();
    for (a, b) in track.values.iter().zip(&source_track.values) {
        assert!(quat_diff(*a, *b) <= 1e-6);
    }
}

/// Largest angle between a target bone (with a mapped parent) and its source bone in model
/// space over the clip, and how many bones were compared.
fn direction_error(
    source: &Model,
    target: &Skeleton,
    map: &JointMap,
    clip: &Clip,
    times: &[f32],
) -> (usize, f32) {
    let mr = with_clip(target, clip.clone());
    let (mut cs, mut cr) = (
        SamplingContext::new(&source.clips[0]),
        SamplingContext::new(clip),
    );
    let src_of = |k: u32| map.pairs.iter().find(|p| p.0 == k).map(|p| p.1);
    let bones: Vec<(usize, usize, usize, usize)> = (0..target.joint_count())
        .filter_map(|m| {
            let k = target.parents()[m];
            let (jm, jk) = (src_of(m as u32)?, src_of(k)?);
            (target.rest_pose()[m].translation.length() > 1e-3).then_some((
                k as usize,
                m,
                jk as usize,
                jm as usize,
            ))
        })
        .collect();
    let mut worst = 0.0f32;
    for &t in times {
        let (_, ps) = pose(source, &mut cs, t);
        let (_, pr) = pose(&mr, &mut cr, t);
        for &(k, m, jk, jm) in &bones {
            let dt = (pr[m].w_axis - pr[k].w_axis).truncate().as_dvec3();
            let ds = (ps[jm].w_axis - ps[jk].w_axis).truncate().as_dvec3();
            worst = worst.max(dt.cross(ds).length().atan2(dt.dot(ds)) as f32);
        }
    }
    (bones.len(), worst)
}

#[test]
fn daz_names_onto_3dsmax_names_through_the_built_in_maps() {
    let source = bvh("pirouette.bvh");
    let target = bvh("131_01.bvh");
    let map = JointMap::automatic(&source.skeleton, &target.skeleton).unwrap();
    assert_eq!(
        map.how,
        MapSource::Conventions {
            source: "DAZ-style",
            target: "CMU 3dsMax-friendly"
        }
    );
    assert_eq!(
        map.pairs.len(),
        21,
        "{:?}",
        map.unmapped_targets(&target.skeleton)
    );
    let r = retarget(
        &source.skeleton,
        &source.clips[0],
        &target.skeleton,
        &map,
        &RetargetSettings::default(),
    )
    .unwrap();
    // Every bone between two mapped joints points where its source bone points.
    let (bones, worst) = direction_error(&source, &target.skeleton, &map, &r.clip, &r.times_secs);
    println!("pirouette onto 131: {bones} bones, largest direction difference {worst:e} rad");
    assert!(bones >= 12);
    assert!(worst <= 1e-4, "{worst:e}");
}

#[test]
fn a_map_written_for_one_cmu_release_reads_the_other_role_by_role() {
    // robot_expressive.toml names 3dsMax-friendly joints; 01_01 is MotionBuilder-friendly,
    // where `LeftShoulder` is the collar, not the upper arm.
    let source = bvh("01_01.bvh");
    let robot = marionette_gltf::load(assets().join("gltf/RobotExpressive.glb"))
        .unwrap()
        .model;
    let text = std::fs::read_to_string(assets().join("retarget/robot_expressive.toml")).unwrap();
    let map = JointMap::from_toml(&text, &source.skeleton, &robot.skeleton).unwrap();
    assert_eq!(
        map.how,
        MapSource::FileTranslated {
            written_for: "CMU 3dsMax-friendly",
            source: "CMU MotionBuilder-friendly"
        }
    );
    let driver = |target: &str| {
        let k = robot.skeleton.find_by_name(target).unwrap();
        let j = map.pairs.iter().find(|p| p.0 == k).unwrap().1;
        source.skeleton.names()[j as usize].clone()
    };
    assert_eq!(driver("Shoulder.L"), "LeftShoulder");
    assert_eq!(driver("UpperArm.L"), "LeftArm");
    assert_eq!(driver("LowerLeg.R"), "RightLeg");
    assert_eq!(driver("Torso"), "Spine1");
}

#[test]
fn a_target_joint_without_a_source_between_mapped_joints_takes_its_share_of_the_bend() {
    // 01_01 onto the 131 skeleton with its `Chest` left out of the map: `Chest` lies between
    // `lowerback` and `Chest2`, halfway down the chain.
    let source = bvh("01_01.bvh");
    let target = bvh("131_01.bvh");
    let mut map = JointMap::automatic(&source.skeleton, &target.skeleton).unwrap();
    let [lower, chest, chest2] =
        ["lowerback", "Chest", "Chest2"].map(|n| target.skeleton.find_by_name(n).unwrap());
    map.pairs.retain(|p| p.0 != chest);
    let model_rotations = |clip: &Clip, t: f32| -> Vec<Quat> {
        let m = with_clip(&target.skeleton, clip.clone());
        let mut ctx = SamplingContext::new(clip);
        pose(&m, &mut ctx, t)
            .1
            .iter()
            .map(|x| x.to_scale_rotation_translation().1)
            .collect()
    };
    let rest: Vec<Quat> = {
        let mut b = target.pose_buffers();
        target.reset_to_rest(&mut b).unwrap();
        target.finish_pose(&mut b).unwrap();
        b.model
            .iter()
            .map(|x| x.to_scale_rotation_translation().1)
            .collect()
    };
    let turn = |g: &[Quat], k: u32| (g[k as usize] * rest[k as usize].inverse()).normalize();
    // 2 atan2(|v|, |w|) of a⁻¹b in f64: f32 `acos` near 1 is only good to ~5e-4 rad.
    let angle = |a: Quat, b: Quat| {
        let d = a.as_dquat().inverse() * b.as_dquat();
        (2.0 * d.xyz().length().atan2(d.w.abs())) as f32
    };
    let on = retarget(
        &source.skeleton,
        &source.clips[0],
        &target.skeleton,
        &map,
        &RetargetSettings::default(),
    )
    .unwrap();
    let off_settings = RetargetSettings {
        distribute_unmapped: false,
        ..RetargetSettings::default()
    };
    let off = retarget(
        &source.skeleton,
        &source.clips[0],
        &target.skeleton,
        &map,
        &off_settings,
    )
    .unwrap();
    let (mut worst_half, mut worst_same, mut worst_c2, mut largest_bend) =
        (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for &t in on.times_secs.iter().step_by(50) {
        let (g_on, g_off) = (model_rotations(&on.clip, t), model_rotations(&off.clip, t));
        let (tl, tc, t2) = (turn(&g_on, lower), turn(&g_on, chest), turn(&g_on, chest2));
        let bend = angle(tl, t2);
        largest_bend = largest_bend.max(bend);
        // Halfway along the arc from the lower end's turn to the upper end's.
        worst_half = worst_half
            .max((angle(tl, tc) - 0.5 * bend).abs())
            .max((angle(tc, t2) - 0.5 * bend).abs());
        // Without distribution, `Chest` turns with `lowerback`.
        worst_same = worst_same.max(angle(turn(&g_off, chest), turn(&g_off, lower)));
        // Either way the mapped joint above ends where the source says.
        worst_c2 = worst_c2.max(angle(g_on[chest2 as usize], g_off[chest2 as usize]));
    }
    println!(
        "bend up to {largest_bend:.3} rad: Chest halfway within {worst_half:e} rad; undistributed {worst_same:e}; Chest2 {worst_c2:e}"
    );
    assert!(
        largest_bend > 0.05,
        "the clip should bend the spine: {largest_bend}"
    );
    assert!(worst_half <= 1e-5 && worst_same <= 1e-5 && worst_c2 <= 1e-5);
}
