//! `marionette retarget`: CMU walks onto RobotExpressive and CesiumMan (map files), with
//! foot sliding during detected contacts reported, and held with `--feet auto`; the written files pass the
//! glTF-Validator, keep the character's meshes, skins and clips, and read back with the
//! new clip last, sample for sample; bad inputs are one-line errors with exit code 1.

mod common;
mod validator;

use common::{assets, run};
use marionette_core::{Model, SamplingContext};
use std::path::{Path, PathBuf};

fn out_dir(test: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("marionette-retarget-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Largest relative difference of the model matrices of `a`'s clip `ca` and `b`'s clip
/// `cb` (same skeleton) at `times`.
fn motion_diff(a: &Model, ca: usize, b: &Model, cb: usize, times: &[f32]) -> f32 {
    let (mut ba, mut bb) = (a.pose_buffers(), b.pose_buffers());
    let (mut xa, mut xb) = (
        SamplingContext::new(&a.clips[ca]),
        SamplingContext::new(&b.clips[cb]),
    );
    let mut worst = 0.0f32;
    for &t in times {
        a.evaluate_clip(ca, &mut xa, t, &mut ba).unwrap();
        b.evaluate_clip(cb, &mut xb, t, &mut bb).unwrap();
        let scale = bb
            .model
            .iter()
            .flat_map(|m| m.to_cols_array())
            .fold(1.0f32, |s, x| s.max(x.abs()));
        for (x, y) in ba.model.iter().zip(&bb.model) {
            worst = worst.max(
                (*x - *y)
                    .abs()
                    .to_cols_array()
                    .into_iter()
                    .fold(0.0, f32::max)
                    / scale,
            );
        }
    }
    worst
}

#[test]
fn cmu_walk_onto_robot_expressive_and_cesium_man() {
    let a = assets();
    let dir = out_dir("walks");
    let source = a.join("bvh/131_01.bvh");
    let mut written = Vec::new();
    for (character, map) in [
        ("RobotExpressive.glb", "robot_expressive.toml"),
        ("CesiumMan.glb", "cesium_man.toml"),
    ] {
        let onto = a.join("gltf").join(character);
        let out = dir.join(format!("walk_on_{character}"));
        let (code, stdout, stderr) = run(&[
            "retarget",
            s(&source),
            "--onto",
            s(&onto),
            "--map",
            s(&a.join("retarget").join(map)),
            "--feet",
            "off",
            "--out",
            s(&out),
            "--json",
        ]);
        assert_eq!(code, 0, "{character}: {stderr}");
        let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(report["map"], "map file");
        let original = marionette_gltf::load(&onto).unwrap();
        let back = marionette_gltf::load(&out).unwrap();
        // The character is kept; the new clip is last.
        let n = original.model.clips.len();
        assert_eq!(back.model.clips.len(), n + 1, "{character}");
        assert_eq!(report["clip"]["index"], n);
        assert_eq!(back.model.meshes.len(), original.model.meshes.len());
        assert_eq!(back.model.skins.len(), original.model.skins.len());
        assert_eq!(back.model.skeleton.names(), original.model.skeleton.names());
        for c in 0..n {
            let times: Vec<f32> = (0..=40)
                .map(|i| original.model.clips[c].duration * i as f32 / 40.0)
                .collect();
            let e = motion_diff(&back.model, c, &original.model, c, &times);
            assert!(e <= 1e-6, "{character}: clip {c} changed by {e:e}");
        }
        // The new clip reads back sample for sample: the same clip computed here.
        let src = marionette_bvh::load_model(&source).unwrap();
        let map = marionette_retarget::JointMap::from_toml(
            &std::fs::read_to_string(a.join("retarget").join(map)).unwrap(),
            &src.skeleton,
            &original.model.skeleton,
        )
        .unwrap();
        let r = marionette_retarget::retarget(
            &src.skeleton,
            &src.clips[0],
            &original.model.skeleton,
            &map,
            &Default::default(),
        )
        .unwrap();
        let mut expected = original.model.clone();
        expected.clips.push(r.clip.clone());
        let e = motion_diff(&back.model, n, &expected, n, &r.times_secs);
        assert!(e <= 1e-6, "{character}: the written clip differs by {e:e}");
        // Feet: contacts found, sliding during them and height above the floor reported.
        let feet = report["feet"].as_array().unwrap();
        assert!(feet.len() >= 2, "{character}: {feet:?}");
        for f in feet {
            let contacts = f["contact_samples"].as_u64().unwrap();
            let mean = f["sliding_mean_mm_per_frame"].as_f64().unwrap();
            let max = f["sliding_max_mm_per_frame"].as_f64().unwrap();
            let lowest = f["lowest_height_m"].as_f64().unwrap();
            println!(
                "131_01 on {character}: {} → {}: {contacts} contact samples of {}, sliding {mean:.2} mm/frame mean, {max:.2} max (120 Hz; source {:.2}), lowest {:.1} cm",
                f["source_joint"], f["target_joint"], report["clip"]["samples"],
                f["source_sliding_mean_mm_per_frame"].as_f64().unwrap(), 100.0 * lowest
            );
            assert!(contacts >= 100, "{character}: {f}");
            assert!(mean <= 2.0, "{character}: {f}");
            assert!(
                lowest >= -0.01,
                "{character}: a foot goes below the floor: {f}"
            );
        }
        written.push(out);
    }
    let files: Vec<&Path> = written.iter().map(PathBuf::as_path).collect();
    validator::assert_valid(&files);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cmu_takes_with_feet_auto_hold_their_contacts() {
    let a = assets();
    let dir = out_dir("feet-auto");
    let mut written = Vec::new();
    for take in ["131_01.bvh", "131_03.bvh"] {
        let source = a.join("bvh").join(take);
        for (character, map) in [
            ("RobotExpressive.glb", "robot_expressive.toml"),
            ("CesiumMan.glb", "cesium_man.toml"),
        ] {
            let onto = a.join("gltf").join(character);
            let out = dir.join(format!("{take}_on_{character}"));
            let map_path = a.join("retarget").join(map);
            let (code, stdout, stderr) = run(&[
                "retarget",
                s(&source),
                "--onto",
                s(&onto),
                "--map",
                s(&map_path),
                "--feet",
                "auto",
                "--out",
                s(&out),
                "--json",
            ]);
            assert_eq!(code, 0, "{take} on {character}: {stderr}");
            let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
            // The written clip is the held one, sample for sample.
            let original = marionette_gltf::load(&onto).unwrap();
            let back = marionette_gltf::load(&out).unwrap();
            let src = marionette_bvh::load_model(&source).unwrap();
            let map = marionette_retarget::JointMap::from_toml(
                &std::fs::read_to_string(&map_path).unwrap(),
                &src.skeleton,
                &original.model.skeleton,
            )
            .unwrap();
            let settings = marionette_retarget::RetargetSettings {
                feet: marionette_retarget::FeetMode::Hold,
                ..Default::default()
            };
            let r = marionette_retarget::retarget(
                &src.skeleton,
                &src.clips[0],
                &original.model.skeleton,
                &map,
                &settings,
            )
            .unwrap();
            let n = original.model.clips.len();
            let mut expected = original.model.clone();
            expected.clips.push(r.clip.clone());
            let e = motion_diff(&back.model, n, &expected, n, &r.times_secs);
            assert!(
                e <= 1e-6,
                "{take} on {character}: the written clip differs by {e:e}"
            );
            for f in report["feet"].as_array().unwrap() {
                let mean = f["sliding_mean_mm_per_frame"].as_f64().unwrap();
                let max = f["sliding_max_mm_per_frame"].as_f64().unwrap();
                let lowest = f["lowest_height_m"].as_f64().unwrap();
                println!(
                    "--feet auto, {take} on {character}: {} → {}: {} contact samples, sliding {mean:.3} mm/frame mean, {max:.3} max (source {:.2}), lowest {:.1} cm",
                    f["source_joint"], f["target_joint"], f["contact_samples"],
                    f["source_sliding_mean_mm_per_frame"].as_f64().unwrap(), 100.0 * lowest
                );
                assert!(mean <= 2.0, "{take} on {character}: {f}");
                if f["source_joint"].as_str().unwrap().ends_with("Ankle") {
                    // The held joints themselves.
                    assert!(mean <= 0.2 && max <= 2.0, "{take} on {character}: {f}");
                }
                assert!(
                    lowest >= -0.01,
                    "{take} on {character}: below the floor: {f}"
                );
            }
            written.push(out);
        }
    }
    let files: Vec<&Path> = written.iter().map(PathBuf::as_path).collect();
    validator::assert_valid(&files);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sources_may_be_mcc_and_gltf_clips() {
    let a = assets();
    let dir = out_dir("sources");
    // A compressed clip of the CMU walk, decoded and retargeted.
    let mcc = dir.join("walk.mcc");
    let (code, _, stderr) = run(&[
        "compress",
        s(&a.join("bvh/131_01.bvh")),
        "--units-per-cm",
        "0.177165",
        "--out",
        s(&mcc),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let out = dir.join("mcc_on_cesium.glb");
    let (code, stdout, stderr) = run(&[
        "retarget",
        s(&mcc),
        "--onto",
        s(&a.join("gltf/CesiumMan.glb")),
        "--map",
        s(&a.join("retarget/cesium_man.toml")),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("mapped 19 of 22 target joints"), "{stdout}");
    // A glTF clip onto its own character: same names, every joint.
    let robot = a.join("gltf/RobotExpressive.glb");
    let out2 = dir.join("robot_walking_again.glb");
    let (code, stdout, stderr) = run(&[
        "retarget",
        s(&robot),
        "--clip",
        "Walking",
        "--onto",
        s(&robot),
        "--name",
        "Walking again",
        "--out",
        s(&out2),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("joint map: same joint names") && stdout.contains("mapped 74 of 74"),
        "{stdout}"
    );
    let back = marionette_gltf::load(&out2).unwrap().model;
    let original = marionette_gltf::load(&robot).unwrap().model;
    let walking = original.find_clip("Walking").unwrap();
    let again = back.find_clip("Walking again").unwrap();
    assert_eq!(again, original.clips.len());
    let times: Vec<f32> = (0..=46)
        .map(|i| original.clips[walking].duration * i as f32 / 46.0)
        .collect();
    let e = motion_diff(&back, again, &original, walking, &times);
    println!("RobotExpressive Walking retargeted onto itself and read back: {e:e}");
    assert!(e <= 1e-6, "{e:e}");
    validator::assert_valid(&[&out, &out2]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn without_a_map_the_command_says_which_conventions_matched() {
    let a = assets();
    let dir = out_dir("conventions");
    // A 3dsMax-named target: convert 131_01 to glb, then put 01_01 (MotionBuilder) on it.
    let target = dir.join("skeleton131.glb");
    let (code, _, stderr) = run(&["convert", s(&a.join("bvh/131_01.bvh")), "--out", s(&target)]);
    assert_eq!(code, 0, "{stderr}");
    let out = dir.join("jumps_on_131.glb");
    let (code, stdout, stderr) = run(&[
        "retarget",
        s(&a.join("bvh/01_01.bvh")),
        "--onto",
        s(&target),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("joint map: built-in conventions: source CMU MotionBuilder-friendly, target CMU 3dsMax-friendly"),
        "{stdout}"
    );
    assert!(stdout.contains("mapped 31 of 38 target joints"), "{stdout}");
    validator::assert_valid(&[&out]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_inputs_are_one_line_errors_naming_the_joints() {
    let a = assets();
    let dir = out_dir("errors");
    let out = dir.join("x.glb");
    let robot = a.join("gltf/RobotExpressive.glb");
    let walk = a.join("bvh/131_01.bvh");
    let one_line = |args: &[&str], needles: &[&str]| {
        let (code, stdout, stderr) = run(args);
        assert_eq!(code, 1, "{args:?}: {stdout}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        for n in needles {
            assert!(stderr.contains(n), "{args:?}: {stderr} lacks {n}");
        }
        assert!(!out.exists(), "nothing is written on error");
    };
    // Unknown clip: the clips are listed.
    one_line(
        &[
            "retarget",
            s(&robot),
            "--clip",
            "Moonwalk",
            "--onto",
            s(&robot),
            "--out",
            s(&out),
        ],
        &["no clip 'Moonwalk'", "Walking"],
    );
    // A map naming joints the skeletons do not have.
    let map = dir.join("bad.toml");
    std::fs::write(
        &map,
        "[joints]\nHips = \"Hips\"\nTail = \"Hips\"\nWing = \"Hips\"\nHead = \"Skull\"\n",
    )
    .unwrap();
    one_line(
        &[
            "retarget",
            s(&walk),
            "--onto",
            s(&robot),
            "--map",
            s(&map),
            "--out",
            s(&out),
        ],
        &["target joints not found: Tail, Wing"],
    );
    std::fs::write(&map, "[joints]\nHips = \"Hips\"\nHead = \"Skull\"\n").unwrap();
    one_line(
        &[
            "retarget",
            s(&walk),
            "--onto",
            s(&robot),
            "--map",
            s(&map),
            "--out",
            s(&out),
        ],
        &["source joints not found: Skull"],
    );
    // Nothing matched: no convention names the robot's joints.
    one_line(
        &["retarget", s(&walk), "--onto", s(&robot), "--out", s(&out)],
        &[
            "target skeleton: no built-in naming convention matched",
            "RootNode",
            "give a map file",
        ],
    );
    // A BVH is not a character to put clips on.
    one_line(
        &["retarget", s(&walk), "--onto", s(&walk), "--out", s(&out)],
        &["--onto", ".glb or .gltf"],
    );
    std::fs::remove_dir_all(&dir).ok();
}
