//! `marionette convert`: BVH → glb, glTF re-export and `.mcc` → glb pass the Khronos
//! glTF-Validator with 0 errors and read back sample for sample (local poses, model
//! matrices, skinning palettes and morph weights within 1e-6, relative to the pose's size).

mod common;
mod validator;

use common::{assets, run};
use marionette_core::{Model, SamplingContext};
use std::path::{Path, PathBuf};

fn out_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("marionette-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn convert(input: &Path, out: &Path) {
    let (code, stdout, stderr) = run(&[
        "convert",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "convert {}: {stderr}", input.display());
    assert!(stdout.contains("wrote"), "{stdout}");
}

/// Times to compare at: every key time of the clip and the midpoints between them, at most
/// about 3,000 of them (evenly thinned), plus 0 and the duration.
fn sample_times(model: &Model, clip: usize) -> Vec<f32> {
    let c = &model.clips[clip];
    let mut times: Vec<f32> = c.all_times().flatten().copied().collect();
    times.push(0.0);
    times.push(c.duration);
    times.sort_by(f32::total_cmp);
    times.dedup();
    let mids: Vec<f32> = times.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
    times.extend(mids);
    times.sort_by(f32::total_cmp);
    let step = times.len().div_ceil(3000).max(1);
    times.into_iter().step_by(step).collect()
}

fn rel_error(a: &[glam::Mat4], b: &[glam::Mat4]) -> f32 {
    let scale = b
        .iter()
        .flat_map(|m| m.to_cols_array())
        .fold(1.0f32, |s, x| s.max(x.abs()));
    let diff = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| (*x - *y).to_cols_array())
        .fold(0.0f32, |s, x| s.max(x.abs()));
    diff / scale
}

/// Asserts that `back` (read from the exported file) plays every clip of `original` as it
/// does, and returns the largest error seen.
fn assert_same_motion(what: &str, original: &Model, back: &Model) -> f32 {
    let (s0, s1) = (&original.skeleton, &back.skeleton);
    assert_eq!(s0.joint_count(), s1.joint_count(), "{what}: joints");
    assert_eq!(s0.names(), s1.names(), "{what}: joint names");
    assert_eq!(s0.parents(), s1.parents(), "{what}: parents");
    assert_eq!(original.clips.len(), back.clips.len(), "{what}: clips");
    assert_eq!(original.skins.len(), back.skins.len(), "{what}: skins");
    assert_eq!(original.meshes.len(), back.meshes.len(), "{what}: meshes");
    let mut worst = 0.0f32;
    for clip in 0..original.clips.len() {
        assert!(
            (original.clips[clip].duration - back.clips[clip].duration).abs() <= 1e-6,
            "{what}: clip {clip} duration"
        );
        let (mut b0, mut b1) = (original.pose_buffers(), back.pose_buffers());
        let mut c0 = SamplingContext::new(&original.clips[clip]);
        let mut c1 = SamplingContext::new(&back.clips[clip]);
        for t in sample_times(original, clip) {
            original.evaluate_clip(clip, &mut c0, t, &mut b0).unwrap();
            back.evaluate_clip(clip, &mut c1, t, &mut b1).unwrap();
            let locals = |b: &marionette_core::PoseBuffers| -> Vec<glam::Mat4> {
                b.local.iter().map(|l| l.to_mat4()).collect()
            };
            let mut e = rel_error(&locals(&b1), &locals(&b0));
            e = e.max(rel_error(&b1.model, &b0.model));
            for (p1, p0) in b1.palettes.iter().zip(&b0.palettes) {
                e = e.max(rel_error(p1, p0));
            }
            for (w1, w0) in b1.weights.iter().zip(&b0.weights) {
                e = e.max((w1 - w0).abs());
            }
            assert!(e <= 1e-6, "{what}: clip {clip} at {t} s differs by {e:e}");
            worst = worst.max(e);
        }
    }
    worst
}

#[test]
fn bvh_gltf_and_mcc_export_validate_and_read_back_sample_for_sample() {
    let dir = out_dir();
    let a = assets();
    let mut written = Vec::new();
    // BVH → glb.
    for name in ["131_01", "01_01", "pirouette"] {
        let input = a.join(format!("bvh/{name}.bvh"));
        let out = dir.join(format!("{name}.glb"));
        convert(&input, &out);
        let original = marionette_bvh::load_model(&input).unwrap();
        let back = marionette_gltf::load(&out).unwrap().model;
        let e = assert_same_motion(name, &original, &back);
        println!("{name}.bvh → glb: largest difference {e:e}");
        written.push(out);
    }
    // glTF re-export: meshes, skins, materials, textures and clips kept.
    for name in [
        "RobotExpressive.glb",
        "CesiumMan.glb",
        "Fox.glb",
        "InterpolationTest.glb",
        "AnimatedMorphCube.glb",
        "SimpleSkin.gltf",
        "AnimatedCube/AnimatedCube.gltf",
    ] {
        let input = a.join("gltf").join(name);
        let stem = Path::new(name).file_stem().unwrap().to_str().unwrap();
        let out = dir.join(format!("{stem}.reexport.glb"));
        convert(&input, &out);
        let original = marionette_gltf::load(&input).unwrap();
        let back = marionette_gltf::load(&out).unwrap();
        let e = assert_same_motion(name, &original.model, &back.model);
        println!("{name} re-export: largest difference {e:e}");
        // Materials, texture coordinates and images (embedded now) are the same.
        let m0 = marionette_gltf::load_materials(&input).unwrap();
        let m1 = marionette_gltf::load_materials(&out).unwrap();
        assert!(m0.primitives == m1.primitives, "{name}: materials differ");
        written.push(out);
    }
    // .mcc → glb: the decoded clip.
    let mcc = dir.join("131_01.mcc");
    let (code, _, stderr) = run(&[
        "compress",
        a.join("bvh/131_01.bvh").to_str().unwrap(),
        "--units-per-cm",
        "0.177165",
        "--out",
        mcc.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let out = dir.join("131_01.mcc.glb");
    convert(&mcc, &out);
    let original =
        marionette_core::compress::CompressedAsset::from_bytes(&std::fs::read(&mcc).unwrap())
            .unwrap()
            .to_model()
            .unwrap();
    let back = marionette_gltf::load(&out).unwrap().model;
    let e = assert_same_motion("131_01.mcc", &original, &back);
    println!("131_01.mcc → glb: largest difference {e:e}");
    written.push(out);

    let files: Vec<&Path> = written.iter().map(PathBuf::as_path).collect();
    validator::assert_valid(&files);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn convert_refuses_bad_outputs_in_one_line() {
    let a = assets();
    let input = a.join("bvh/131_01.bvh");
    let (code, _, stderr) = run(&["convert", input.to_str().unwrap(), "--out", "/tmp/x.gltf"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains(".glb") && stderr.lines().count() == 1,
        "{stderr}"
    );
    let (code, _, stderr) = run(&["convert", "nowhere.bvh", "--out", "/tmp/x.glb"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("nowhere.bvh") && stderr.lines().count() == 1,
        "{stderr}"
    );
}

#[test]
fn export_errors_are_one_line_and_name_the_clip() {
    let path = assets().join("gltf/CesiumMan.glb");
    let bytes = std::fs::read(&path).unwrap();
    let asset = marionette_gltf::load_slice(&bytes, None).unwrap();
    // A clip whose track targets a joint the character does not have.
    let mut clip = asset.model.clips[0].clone();
    clip.name = "stray".into();
    clip.rotations[0].target = 9999;
    let e = marionette_gltf::append_clips_glb(&bytes, None, None, &asset, &[clip]).unwrap_err();
    let message = e.to_string();
    assert!(
        message.starts_with("clip 'stray': ") && message.contains("9999"),
        "{message}"
    );
    assert_eq!(message.lines().count(), 1);
    // A .gltf whose external buffer is missing.
    let dir =
        std::env::temp_dir().join(format!("marionette-export-missing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gltf = std::fs::read(assets().join("gltf/AnimatedCube/AnimatedCube.gltf")).unwrap();
    let asset =
        marionette_gltf::load(assets().join("gltf/AnimatedCube/AnimatedCube.gltf")).unwrap();
    let e = marionette_gltf::append_clips_glb(&gltf, Some(&dir), None, &asset, &[]).unwrap_err();
    let message = e.to_string();
    assert!(message.contains("AnimatedCube.bin"), "{message}");
    assert_eq!(message.lines().count(), 1);
    std::fs::remove_dir_all(&dir).ok();
}
