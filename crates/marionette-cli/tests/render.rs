//! `marionette render` end to end: GIF, contact sheet and folder outputs, a rendered
//! cross-fade, a BVH skeleton, and an unwritable output path.
//!
//! The rendering tests need a GPU adapter (CI: lavapipe with `WGPU_BACKEND=vulkan`). As in
//! `marionette-render`'s tests they are skipped with a message when no adapter exists and
//! `WGPU_BACKEND` is unset; with it set, a missing adapter fails.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const W: usize = 64;
const H: usize = 48;

fn asset(rel: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(rel)
        .display()
        .to_string()
}

/// Whether an adapter exists (see the module comment).
fn gpu() -> bool {
    static GPU: OnceLock<Result<String, String>> = OnceLock::new();
    match GPU.get_or_init(|| {
        marionette_render::Gpu::new()
            .map(|g| g.describe())
            .map_err(|e| e.to_string())
    }) {
        Ok(name) => {
            eprintln!("adapter: {name}");
            true
        }
        Err(e) if std::env::var_os("WGPU_BACKEND").is_none() => {
            eprintln!("skipped: {e}");
            false
        }
        Err(e) => panic!("WGPU_BACKEND is set but: {e}"),
    }
}

/// A fresh empty folder for one test's outputs.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("render-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn render(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_marionette"))
        .arg("render")
        .args(args)
        .output()
        .expect("run marionette");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn render_ok(args: &[&str]) {
    let (code, err) = render(args);
    assert_eq!(code, 0, "marionette render {args:?}: {err}");
}

/// Decodes a GIF: frames as RGBA, the frame size, and whether it loops forever.
fn read_gif(path: &Path) -> (Vec<Vec<u8>>, (usize, usize), gif::Repeat) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(File::open(path).unwrap()).unwrap();
    let size = (decoder.width() as usize, decoder.height() as usize);
    let mut frames = Vec::new();
    while let Some(f) = decoder.read_next_frame().unwrap() {
        assert_eq!((f.width as usize, f.height as usize), size, "frame size");
        frames.push(f.buffer.to_vec());
    }
    (frames, size, decoder.repeat())
}

/// Decodes a PNG to RGBA and its size.
fn read_png(path: &Path) -> (Vec<u8>, (usize, usize)) {
    let decoder = png::Decoder::new(std::io::BufReader::new(File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba, "{}", path.display());
    buf.truncate(info.buffer_size());
    (buf, (info.width as usize, info.height as usize))
}

/// Pixels (of a `w`-wide RGBA picture, cut to `x0..x0 + W`) unlike the top-left one.
fn foreground(rgba: &[u8], w: usize, x0: usize) -> usize {
    let bg = &rgba[..4];
    rgba.chunks_exact(4)
        .enumerate()
        .filter(|(i, _)| (x0..x0 + W).contains(&(i % w)))
        .filter(|(_, p)| (0..3).any(|c| p[c].abs_diff(bg[c]) > 6))
        .count()
}

/// Pixels that differ by more than 6 in some channel.
fn differing(a: &[u8], b: &[u8]) -> usize {
    a.chunks_exact(4)
        .zip(b.chunks_exact(4))
        .filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > 6))
        .count()
}

#[test]
fn gif_of_a_short_fox_clip_has_the_frames_asked_for() {
    if !gpu() {
        return;
    }
    let dir = scratch("gif");
    let fox = asset("gltf/Fox.glb");
    let size = format!("{W}x{H}");
    // Walk is 0.7083 s: at 4 fps one cycle is round(2.83) = 3 frames; twice as fast, 1;
    // ping-pong (there and back), round(5.67) = 6; --seconds 1.25, 5.
    for (name, extra, frames, repeat) in [
        ("walk", &[][..], 3, gif::Repeat::Infinite),
        ("fast", &["--rate", "2"][..], 1, gif::Repeat::Infinite),
        (
            "pingpong",
            &["--loop", "pingpong"][..],
            6,
            gif::Repeat::Infinite,
        ),
        (
            "once",
            &["--loop", "once", "--seconds", "1.25"][..],
            5,
            gif::Repeat::Finite(0),
        ),
    ] {
        let out = dir.join(format!("{name}.gif"));
        let out_s = out.display().to_string();
        let mut args = vec![
            fox.as_str(),
            "--clip",
            "Walk",
            "--fps",
            "4",
            "--size",
            &size,
        ];
        args.extend_from_slice(&["--out", &out_s]);
        args.extend_from_slice(extra);
        render_ok(&args);
        let (decoded, dims, looping) = read_gif(&out);
        assert_eq!(decoded.len(), frames, "{name}: frame count");
        assert_eq!(dims, (W, H), "{name}: size");
        assert_eq!(looping, repeat, "{name}: loops where the clip loops");
        for (i, f) in decoded.iter().enumerate() {
            let covered = foreground(f, W, 0);
            assert!(
                (51..W * H * 95 / 100).contains(&covered),
                "{name} frame {i}: {covered}"
            );
        }
        if frames > 1 {
            assert!(differing(&decoded[0], &decoded[1]) > 0, "{name}: no motion");
        }
    }
}

#[test]
fn sheet_and_folder_outputs_have_the_expected_sizes_and_counts() {
    if !gpu() {
        return;
    }
    let dir = scratch("sheet");
    let fox = asset("gltf/Fox.glb");
    let size = format!("{W}x{H}");
    let sheet = dir.join("sheet.png");
    let sheet_s = sheet.display().to_string();
    render_ok(&[
        &fox, "--clip", "Run", "--size", &size, "--sheet", "3x2", "--out", &sheet_s,
    ]);
    let (rgba, dims) = read_png(&sheet);
    assert_eq!(dims, (3 * W, 2 * H));
    for cell in 0..3 {
        assert!(
            foreground(&rgba[..3 * W * H * 4], 3 * W, cell * W) > 50,
            "cell {cell}"
        );
    }

    let frames = dir.join("frames");
    let frames_s = format!("{}/", frames.display());
    render_ok(&[
        &fox,
        "--clip",
        "Run",
        "--size",
        &size,
        "--fps",
        "4",
        "--seconds",
        "1",
        "--out",
        &frames_s,
    ]);
    let mut names: Vec<String> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let expected: Vec<String> = (0..4).map(|i| format!("frame_{i:05}.png")).collect();
    assert_eq!(names, expected, "one PNG per frame and nothing else");
    for n in &names {
        assert_eq!(read_png(&frames.join(n)).1, (W, H), "{n}");
    }
}

/// A timeline whose cells of a 3x1 sheet over 4.5 s show, at the same clip phase (0.25 of
/// each cycle; both clips sped up to 0.5 s cycles): pure Walk (t = 0), the 50 % cross-fade
/// (t = 1.5) and pure Run (t = 3). One render, so one camera.
const FADE: &str = r#"
[[entry]]
clip = "Walk"
start = -0.125
rate = 1.4166666
loop = "repeat"

[[entry]]
clip = "Run"
start = 0.875
rate = 2.3166666
loop = "repeat"
fade = { duration = 1.25 }
"#;

#[test]
fn a_rendered_cross_fade_differs_from_both_clips() {
    if !gpu() {
        return;
    }
    let dir = scratch("fade");
    let timeline = dir.join("fade.toml");
    std::fs::write(&timeline, FADE).unwrap();
    let sheet = dir.join("fade.png");
    render_ok(&[
        &asset("gltf/Fox.glb"),
        "--timeline",
        &timeline.display().to_string(),
        "--size",
        &format!("{W}x{H}"),
        "--sheet",
        "3x1",
        "--seconds",
        "4.5",
        "--out",
        &sheet.display().to_string(),
    ]);
    let (rgba, dims) = read_png(&sheet);
    assert_eq!(dims, (3 * W, H));
    let cell = |c: usize| -> Vec<u8> {
        (0..H)
            .flat_map(|y| rgba[(y * 3 * W + c * W) * 4..(y * 3 * W + (c + 1) * W) * 4].to_vec())
            .collect()
    };
    let (walk, fade, run) = (cell(0), cell(1), cell(2));
    for (name, c) in [("walk", &walk), ("fade", &fade), ("run", &run)] {
        assert!(foreground(c, W, 0) > 50, "{name} is empty");
    }
    let (fw, fr, wr) = (
        differing(&fade, &walk),
        differing(&fade, &run),
        differing(&walk, &run),
    );
    eprintln!("pixels differing: fade/walk {fw}, fade/run {fr}, walk/run {wr}");
    assert!(fw >= 10 && fr >= 10, "fade/walk {fw}, fade/run {fr}");
}

#[test]
fn bvh_renders_its_skeleton() {
    if !gpu() {
        return;
    }
    let dir = scratch("bvh");
    let out = dir.join("pirouette.gif");
    render_ok(&[
        &asset("bvh/pirouette.bvh"),
        "--clip",
        "0",
        "--no-grid",
        "--size",
        &format!("{W}x{H}"),
        "--fps",
        "4",
        "--seconds",
        "1.5",
        "--out",
        &out.display().to_string(),
    ]);
    let (frames, dims, _) = read_gif(&out);
    assert_eq!((frames.len(), dims), (6, (W, H)));
    for (i, f) in frames.iter().enumerate() {
        // Without the grid everything drawn is bones (yellow) and joints (red).
        let drawn = foreground(f, W, 0);
        assert!(
            (30..W * H / 2).contains(&drawn),
            "frame {i}: {drawn} pixels"
        );
    }
    assert!(
        differing(&frames[0], &frames[5]) > 0,
        "the dancer does not move"
    );
}

#[test]
fn unwritable_output_fails_at_once_with_one_line() {
    let dir = scratch("unwritable");
    let fox = asset("gltf/Fox.glb");
    let a_file = dir.join("a_file");
    std::fs::write(&a_file, b"x").unwrap();
    for out_s in [
        dir.join("missing/fox.gif").display().to_string(),
        a_file.join("fox.png").display().to_string(),
        format!("{}/", a_file.join("frames").display()),
    ] {
        let started = std::time::Instant::now();
        let (code, err) = render(&[&fox, "--clip", "Walk", "--seconds", "100", "--out", &out_s]);
        assert_eq!(code, 1, "{out_s}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{out_s}: {err}");
        assert!(
            lines[0].starts_with("error: --out ") && lines[0].contains(&out_s),
            "{err}"
        );
        // 3000 frames were asked for; none was rendered.
        assert!(started.elapsed().as_secs() < 20, "{out_s}: not at once");
    }
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        1,
        "nothing left behind"
    );
}

#[test]
fn playback_flags_need_a_clip_and_do_not_mix_with_a_timeline() {
    let fox = asset("gltf/Fox.glb");
    let timeline = asset("timelines/fox_walk_run.toml");
    for (args, needle) in [
        (vec!["--rate", "2"], "--rate given without --clip"),
        (
            vec!["--timeline", &timeline, "--clip", "Run"],
            "cannot be combined with --clip",
        ),
    ] {
        let mut all = vec![fox.as_str(), "--out", "unused.gif"];
        all.extend(args);
        let (code, err) = render(&all);
        assert_eq!(code, 1, "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{err}");
    }
}
