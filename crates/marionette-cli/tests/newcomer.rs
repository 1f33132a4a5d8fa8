//! A newcomer's report, end to end: default clips and `--rest`, GIF timing, what
//! `--skeleton` draws, atomic outputs checked before the work, one-line messages, and no
//! Mesa noise on stderr.
//!
//! The rendering tests need a GPU adapter (CI: lavapipe with `WGPU_BACKEND=vulkan`); as in
//! `tests/render.rs` they are skipped with a message when no adapter exists and
//! `WGPU_BACKEND` is unset.

mod common;

use common::{assets, run};
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

fn asset(rel: &str) -> String {
    assets().join(rel).display().to_string()
}

fn gpu() -> bool {
    static GPU: OnceLock<Result<String, String>> = OnceLock::new();
    match GPU.get_or_init(|| {
        marionette_render::Gpu::new()
            .map(|g| g.describe())
            .map_err(|e| e.to_string())
    }) {
        Ok(_) => true,
        Err(e) if std::env::var_os("WGPU_BACKEND").is_none() => {
            eprintln!("skipped: {e}");
            false
        }
        Err(e) => panic!("WGPU_BACKEND is set but: {e}"),
    }
}

/// A fresh empty folder for one test's outputs.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("newcomer-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or("")
}

/// The folder's entries, sorted (to see that no temporary file is left).
fn entries(dir: &PathBuf) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// (delays in 1/100 s, distinct frame buffers) of a GIF.
fn gif_delays(path: &PathBuf) -> (Vec<u16>, usize) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap();
    let mut delays = Vec::new();
    let mut distinct = std::collections::HashSet::new();
    while let Some(f) = decoder.read_next_frame().unwrap() {
        delays.push(f.delay);
        distinct.insert(f.buffer.to_vec());
    }
    (delays, distinct.len())
}

#[test]
fn render_plays_the_first_clip_by_default_and_rest_draws_the_rest_pose() {
    if !gpu() {
        return;
    }
    let dir = scratch("default-clip");
    let gif = dir.join("fox.gif");
    let (code, _, err) = run(&[
        "render",
        &asset("gltf/Fox.glb"),
        "--out",
        &gif.display().to_string(),
        "--size",
        "32x24",
        "--fps",
        "4",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        first_line(&err),
        "playing clip 0 'Survey' (3.417 s); --rest for the rest pose"
    );
    // 3.417 s at 4 fps.
    assert_eq!(gif_delays(&gif).0.len(), 14);
    assert_eq!(entries(&dir), ["fox.gif"], "no temporary file is left");

    let still = dir.join("rest.gif");
    let (code, _, err) = run(&[
        "render",
        &asset("gltf/Fox.glb"),
        "--rest",
        "--out",
        &still.display().to_string(),
        "--size",
        "32x24",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("playing clip"), "{err}");
    assert!(err.lines().any(|l| l.starts_with("wrote ")), "{err}");
    assert_eq!(gif_delays(&still).0.len(), 1);

    let (code, _, err) = run(&[
        "render",
        &asset("gltf/Fox.glb"),
        "--rest",
        "--clip",
        "Run",
        "--out",
        &still.display().to_string(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(first_line(&err).contains("--rest"), "{err}");
}

#[test]
fn a_bvh_renders_animated_without_clip() {
    if !gpu() {
        return;
    }
    let dir = scratch("bvh");
    let gif = dir.join("pirouette.gif");
    let (code, _, err) = run(&[
        "render",
        &asset("bvh/pirouette.bvh"),
        "--out",
        &gif.display().to_string(),
        "--size",
        "32x24",
        "--fps",
        "4",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        first_line(&err),
        "playing clip 0 'pirouette' (4.925 s); --rest for the rest pose"
    );
    let (delays, distinct) = gif_delays(&gif);
    assert!(delays.len() > 10, "{delays:?}");
    assert!(
        distinct > 5,
        "the skeleton moves: {distinct} distinct frames"
    );
}

#[test]
fn gif_delays_add_up_to_the_clip() {
    if !gpu() {
        return;
    }
    let dir = scratch("delays");
    let gif = dir.join("run.gif");
    let (code, _, err) = run(&[
        "render",
        &asset("gltf/Fox.glb"),
        "--clip",
        "Run",
        "--out",
        &gif.display().to_string(),
        "--size",
        "32x24",
        "--fps",
        "30",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(first_line(&err).starts_with("warning: ") || first_line(&err).starts_with("wrote "));
    let (delays, _) = gif_delays(&gif);
    let total_ms = delays.iter().map(|&d| u32::from(d) * 10).sum::<u32>() as f64;
    let asset = marionette_gltf::load(assets().join("gltf/Fox.glb")).unwrap();
    let run_clip = asset.model.find_clip("Run").unwrap();
    let duration_ms = f64::from(asset.model.clips[run_clip].duration) * 1000.0;
    assert!(
        (total_ms - duration_ms).abs() <= 10.0,
        "delays sum to {total_ms} ms, the clip lasts {duration_ms} ms: {delays:?}"
    );
    assert!(delays.iter().all(|&d| (2..=4).contains(&d)), "{delays:?}");
}

#[test]
fn render_stderr_has_no_mesa_runtime_dir_noise() {
    if !gpu() {
        return;
    }
    let dir = scratch("xdg");
    let out = Command::new(env!("CARGO_BIN_EXE_marionette"))
        .env_remove("XDG_RUNTIME_DIR")
        .args([
            "render",
            &asset("gltf/Fox.glb"),
            "--rest",
            "--out",
            &dir.join("x.png").display().to_string(),
            "--size",
            "16x16",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(first_line(&err).starts_with("warning: "), "{err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

#[test]
fn skeleton_draws_only_skin_joints_and_mesh_nodes() {
    let g = marionette_gltf::load(assets().join("gltf/RobotExpressive.glb")).unwrap();
    let model = &g.model;
    let mut allowed = vec![false; model.skeleton.joint_count()];
    for s in &model.skins {
        for &j in &s.joints {
            allowed[j as usize] = true;
        }
    }
    for i in &model.instances {
        if i.skin.is_none() {
            allowed[i.joint as usize] = true;
        }
    }
    assert!(
        allowed.iter().any(|a| !a),
        "RobotExpressive has nodes outside its skin"
    );
    let picked = marionette_render::skeleton_bones(model);
    assert!(picked.bones.len() > 10, "{:?}", picked.bones);
    for &j in &picked.joints {
        assert!(
            allowed[j],
            "joint {j} is neither a skin joint nor a mesh node"
        );
    }
    for &(a, b) in &picked.bones {
        assert!(
            allowed[a] && allowed[b],
            "bone {a}-{b} ends at a helper node"
        );
    }
}

#[test]
fn bake_cache_defaults_to_the_first_clip_and_writes_atomically() {
    let dir = scratch("bake-cache");
    let out = dir.join("cm.pc2");
    let (code, stdout, err) = run(&[
        "bake-cache",
        &asset("gltf/CesiumMan.glb"),
        "--fps",
        "5",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(first_line(&err).starts_with("playing clip 0 "), "{err}");
    assert!(stdout.contains("baked at 5 fps"), "{stdout}");
    assert_eq!(entries(&dir), ["cm.pc2"]);

    let missing = dir.join("no/such/dir/cm.pc2");
    let (code, stdout, err) = run(&[
        "bake-cache",
        &asset("gltf/CesiumMan.glb"),
        "--fps",
        "5",
        "--out",
        &missing.display().to_string(),
    ]);
    assert_eq!(code, 1);
    assert!(stdout.is_empty(), "{stdout}");
    assert!(
        first_line(&err).starts_with("error: --out ") && err.contains("does not exist"),
        "{err}"
    );

    let (code, _, err) = run(&[
        "bake-cache",
        &asset("gltf/CesiumMan.glb"),
        "--fps",
        "-5",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, 1);
    assert_eq!(
        first_line(&err),
        "error: --fps -5 must be a finite number > 0"
    );
}

#[cfg(target_os = "linux")]
#[test]
fn bake_cache_reports_write_failures_as_such() {
    // /proc accepts no new files: the bake succeeds, writing fails.
    let (code, _, err) = run(&[
        "bake-cache",
        &asset("gltf/CesiumMan.glb"),
        "--clip",
        "0",
        "--fps",
        "2",
        "--out",
        "/proc/marionette-test.pc2",
    ]);
    assert_eq!(code, 1);
    let line = first_line(&err);
    assert!(
        line.starts_with("error: cannot write /proc/marionette-test.pc2"),
        "{err}"
    );
    assert!(!err.contains("cannot read"), "{err}");
}

#[test]
fn input_errors_are_one_line_and_name_the_path_once() {
    let dir = scratch("messages");
    let nope = dir.join("nope.glb").display().to_string();
    let (code, _, err) = run(&["info", &nope]);
    assert_eq!(code, 1);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert_eq!(err.matches("nope.glb").count(), 1, "{err}");
    assert_eq!(
        first_line(&err),
        format!("error: {nope}: cannot read (No such file or directory)")
    );

    let folder = dir.display().to_string();
    let (code, _, err) = run(&["info", &folder]);
    assert_eq!(code, 1);
    assert_eq!(
        first_line(&err),
        format!("error: {folder} is a directory, not a file")
    );

    let txt = dir.join("notes.txt");
    std::fs::write(&txt, "hi").unwrap();
    let txt = txt.display().to_string();
    let cases: [(&[&str], &str); 3] = [
        (
            &["info"],
            ".gltf, .glb, .bvh, .mcc, .json Aseprite sheets, .mdd, .pc2)",
        ),
        (
            &["render", "--out", "x.gif"],
            ".gltf, .glb, .bvh, .mcc, .json Aseprite sheets)",
        ),
        (&["stats"], ".gltf, .glb, .bvh, .mcc)"),
    ];
    for (args, supported) in cases {
        let mut a = vec![args[0], txt.as_str()];
        a.extend_from_slice(&args[1..]);
        let (code, _, err) = run(&a);
        assert_eq!(code, 1, "{a:?}");
        let line = first_line(&err);
        assert!(
            line.starts_with(&format!("error: {txt}: unsupported file type '.txt'"))
                && line.ends_with(supported),
            "{a:?}: {err}"
        );
    }
}

#[test]
fn negative_numbers_get_a_message_about_the_value() {
    let fox = asset("gltf/Fox.glb");
    let (code, _, err) = run(&["render", &fox, "--out", "x.gif", "--seconds", "-1"]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(
        first_line(&err),
        "error: --seconds -1 must be a finite, non-negative number"
    );
    let (code, _, err) = run(&["render", &fox, "--out", "x.gif", "--size", "-1x5"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        first_line(&err).contains("'-1' in '-1x5' is not a positive whole number"),
        "{err}"
    );
    let (code, _, err) = run(&["render", &fox, "--out", "x.gif", "--distance", "-2"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        first_line(&err).starts_with("error: --distance -2 must be a positive"),
        "{err}"
    );
    let (code, _, err) = run(&["bake-sprites", &fox, "--out", "x.png", "--size", "-4x4"]);
    assert_eq!(code, 2, "{err}");
    assert!(first_line(&err).contains("'-4' in '-4x4'"), "{err}");
    let (code, _, err) = run(&["compress", &fox, "--error", "-1"]);
    assert_eq!(code, 1, "{err}");
    assert!(!err.contains("unexpected argument"), "{err}");
    assert!(first_line(&err).starts_with("error: "), "{err}");
}

#[test]
fn out_is_checked_before_the_work() {
    let dir = scratch("out-checks");
    let fox = asset("gltf/Fox.glb");
    // bake-sprites: a folder where the sheet should go, and a missing folder.
    let sheet_dir = dir.join("sheet.png");
    std::fs::create_dir_all(&sheet_dir).unwrap();
    let (code, stdout, err) = run(&[
        "bake-sprites",
        &fox,
        "--out",
        &sheet_dir.display().to_string(),
    ]);
    assert_eq!(code, 1);
    assert!(stdout.is_empty());
    assert_eq!(
        first_line(&err),
        format!(
            "error: --out {} is a directory; give a file name",
            sheet_dir.display()
        )
    );
    let missing = dir.join("missing/sheet.png");
    let (code, stdout, err) = run(&[
        "bake-sprites",
        &fox,
        "--out",
        &missing.display().to_string(),
    ]);
    assert_eq!(code, 1);
    assert!(stdout.is_empty());
    assert!(first_line(&err).ends_with("does not exist"), "{err}");
    // compress: nothing on stdout, nothing written.
    let out = dir.join("missing/x.mcc");
    let (code, stdout, err) = run(&[
        "compress",
        &asset("bvh/pirouette.bvh"),
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, 1);
    assert!(stdout.is_empty(), "{stdout}");
    assert!(first_line(&err).starts_with("error: --out "), "{err}");
    assert_eq!(entries(&dir), ["sheet.png"]);
}

#[test]
fn compress_shows_paths_and_writes_atomically() {
    let dir = scratch("compress");
    for sub in ["a", "b"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        std::fs::copy(
            assets().join("bvh/pirouette.bvh"),
            dir.join(sub).join("take.bvh"),
        )
        .unwrap();
    }
    let out = dir.join("out");
    let (code, stdout, err) = run(&[
        "compress",
        &dir.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    for sub in ["a", "b"] {
        let shown = dir.join(sub).join("take.bvh").display().to_string();
        assert!(stdout.contains(&shown), "{stdout} lacks {shown}");
        assert_eq!(entries(&out.join(sub)), ["take.mcc"]);
    }
    assert!(err.is_empty(), "{err}");
}

#[test]
fn help_states_units() {
    let (code, stdout, _) = run(&["render", "--help"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("in the asset's units"), "{stdout}");
    assert!(stdout.contains("--rest"), "{stdout}");
}

/// `--out` never replaces the input it is made from (also through a symbolic link); the
/// input is left byte for byte.
#[test]
fn out_never_replaces_an_input() {
    let dir = scratch("out-input");
    let bvh = dir.join("walk.bvh");
    std::fs::copy(assets().join("bvh/131_03.bvh"), &bvh).unwrap();
    let before = std::fs::read(&bvh).unwrap();
    let link = dir.join("link.bvh");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&bvh, &link).unwrap();
    for (args, out) in [
        (vec!["compress", bvh.to_str().unwrap()], &bvh),
        (
            vec!["bake-cache", bvh.to_str().unwrap(), "--fps", "30"],
            &bvh,
        ),
        (vec!["compress", bvh.to_str().unwrap()], &link),
    ] {
        if !out.exists() {
            continue;
        }
        let mut a = args.clone();
        let shown = out.display().to_string();
        a.extend(["--out", &shown]);
        let (code, stdout, err) = run(&a);
        assert_eq!(code, 1, "{a:?}: {err}");
        assert!(stdout.is_empty());
        assert!(
            first_line(&err).contains("is the input file") && err.lines().count() == 1,
            "{a:?}: {err}"
        );
        assert_eq!(
            std::fs::read(&bvh).unwrap(),
            before,
            "{a:?} changed the input"
        );
    }
}
