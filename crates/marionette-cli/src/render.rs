//! `marionette render`: a clip to an animated GIF, a PNG per frame, or a contact sheet,
//! skinned and morphed on the GPU (headless; lavapipe works where there is no GPU).
//!
//! Poses come from the code `marionette sample` uses: `--clip` with the playback options
//! (`--rate`, `--start`, `--loop`, `--blend`, `--sync phase`, `--additive`, `--mask`) is a
//! [`Plan`], `--timeline FILE.toml` a [`Timeline`]; each frame is the pose at its global
//! time `frame / fps` seconds. Unlike `sample`, `--loop` defaults to `repeat` (a rendered
//! clip wraps past its end, as it always has). Models without meshes (BVH, `.mcc`) are
//! drawn as their skeleton.

use crate::load::{load, Asset};
use crate::playback_args::{Plan, PlaybackArgs};
use crate::timeline::{playback_flags_given, Timeline};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use marionette_core::animator::SequencePlayer;
use marionette_core::PoseBuffers;
use marionette_render::{
    contact_sheet, gif_delays, pose_bounds, render_poses_each, write_png, Aabb, FrameOptions,
    GifWriter, Gpu, RenderError,
};
use std::fs::OpenOptions;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// `render`'s default for `--loop` (`sample`'s is `once`).
const LOOP_DEFAULT: &str = "repeat";

/// Poses evaluated for the camera's bounds, spread over the rendered span.
const BOUND_SAMPLES: usize = 64;

#[derive(Args)]
#[command(mut_arg("loop_mode", |a| a.default_value(LOOP_DEFAULT)))]
pub struct RenderArgs {
    pub file: PathBuf,
    /// Clip name or index (NAME:WEIGHT with --blend); default: the first clip (the file's
    /// rest pose where it has none).
    #[arg(long)]
    pub clip: Option<String>,
    /// Draw the rest pose instead of a clip.
    #[arg(long, conflicts_with_all = ["clip", "timeline"])]
    pub rest: bool,
    /// OUT.gif (looping animation), OUT.png (first frame, or a sheet with --sheet) or
    /// DIR/ (one PNG per frame).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames per second of the animation (GIF delays are whole hundredths of a second,
    /// distributed so the GIF lasts the clip's length).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub fps: f32,
    /// Frame size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = parse_pair, allow_hyphen_values = true)]
    pub size: (u32, u32),
    /// Length in seconds of global time (default: one cycle of the clip, its duration over
    /// |rate|, twice that for pingpong; or the end of the timeline; with --graph, one
    /// second past the last input).
    #[arg(long, allow_negative_numbers = true)]
    pub seconds: Option<f32>,
    /// Draw bones and joints on top.
    #[arg(long)]
    pub skeleton: bool,
    /// Leave out the ground grid.
    #[arg(long)]
    pub no_grid: bool,
    /// Contact sheet COLSxROWS of frames spread over the clip (needs OUT.png).
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    pub sheet: Option<(u32, u32)>,
    /// Camera yaw about +Y, degrees.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub yaw: f32,
    /// Camera pitch above the horizon, degrees.
    #[arg(long, default_value_t = 15.0, allow_negative_numbers = true)]
    pub pitch: f32,
    /// Camera distance from the framed centre, in the asset's units (metres for glTF,
    /// the file's unit for BVH; default: framed on the animated bounds).
    #[arg(long, allow_negative_numbers = true)]
    pub distance: Option<f32>,
    #[command(flatten)]
    pub playback: PlaybackArgs,
    /// A declarative timeline (TOML, see docs/TIMELINE.md) instead of --clip and the
    /// playback options.
    #[arg(long, value_name = "FILE.toml")]
    pub timeline: Option<PathBuf>,
}

/// Where the poses come from: the core animator, driven by a plan or a timeline.
enum Poses {
    Rest,
    Plan(Plan, Box<SequencePlayer>),
    Timeline(Timeline, Box<SequencePlayer>),
    Graph(Box<marionette_script::GraphRun>),
}

impl Poses {
    fn new(args: &RenderArgs, asset: &Asset) -> Result<Poses, String> {
        let given = playback_flags_given(args.clip.is_some(), &args.playback, LOOP_DEFAULT);
        if let Some(graph) = &args.playback.graph.graph {
            let mut given = given;
            if args.timeline.is_some() {
                given.push("--timeline");
            }
            if args.rest {
                given.push("--rest");
            }
            crate::graph_args::refuse_with(&given)?;
            let inputs = args.playback.graph.inputs.as_deref();
            let run = crate::graph_args::load_run(graph, inputs, asset)?;
            return Ok(Poses::Graph(Box::new(run)));
        }
        if let Some(path) = &args.timeline {
            let shown = path.display().to_string();
            if !given.is_empty() {
                return Err(format!(
                    "--timeline {shown} cannot be combined with {} (the timeline file sets the clips and their playback)",
                    given.join(", ")
                ));
            }
            let text = std::fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
            let timeline = Timeline::parse(&shown, &text, asset, None)?;
            let player = Box::new(timeline.player()?);
            return Ok(Poses::Timeline(timeline, player));
        }
        if args.rest {
            if !given.is_empty() {
                return Err(format!(
                    "--rest cannot be combined with {} (the rest pose does not play)",
                    given.join(", ")
                ));
            }
            return Ok(Poses::Rest);
        }
        match &args.clip {
            Some(spec) => Poses::plan(Plan::new(asset, spec, &args.playback)?, asset),
            // Playback flags name the clip they apply to.
            None if !given.is_empty() => Err(format!(
                "{} given without --clip (or --timeline)",
                given.join(", ")
            )),
            None if asset.model.clips.is_empty() => {
                eprintln!("{}: no clips; drawing the rest pose", args.file.display());
                Ok(Poses::Rest)
            }
            None => {
                let plan = Plan::new(asset, &default_clip_spec(asset), &args.playback)?;
                eprintln!("{}; --rest for the rest pose", playing_first_clip(asset));
                Poses::plan(plan, asset)
            }
        }
    }

    fn plan(plan: Plan, asset: &Asset) -> Result<Poses, String> {
        let player = Box::new(plan.script(asset, None)?.player()?);
        Ok(Poses::Plan(plan, player))
    }

    /// Default length (global seconds) and whether the animation loops.
    fn span(&self, asset: &Asset) -> Result<(f64, bool), String> {
        match self {
            Poses::Rest => Ok((0.0, true)),
            Poses::Plan(p, _) => Ok((p.cycle_secs(asset)?, p.loops())),
            Poses::Timeline(t, _) => Ok((t.end_secs(asset)?, t.loops())),
            Poses::Graph(run) => Ok((crate::graph_args::default_span_secs(run), false)),
        }
    }

    /// The pose at global time `t`, model matrices and palettes included.
    fn evaluate(&mut self, asset: &Asset, t: f64, out: &mut PoseBuffers) -> Result<(), String> {
        match self {
            Poses::Rest => {
                let model = &asset.model;
                model
                    .reset_to_rest(out)
                    .and_then(|_| model.finish_pose(out))
                    .map_err(|e| e.to_string())
            }
            Poses::Graph(run) => {
                run.seek(t)?;
                run.animator()
                    .write_pose_buffers(out)
                    .map_err(|e| e.to_string())
            }
            Poses::Plan(_, player) | Poses::Timeline(_, player) => {
                player.seek(t, |_| {}).map_err(|e| e.to_string())?;
                player
                    .animator()
                    .write_pose_buffers(out)
                    .map_err(|e| e.to_string())
            }
        }
    }
}

/// How `--clip` names the first clip: by index, unless a clip is literally named "0".
pub fn default_clip_spec(asset: &Asset) -> String {
    match asset.model.find_clip("0") {
        Some(0) | None => "0".into(),
        Some(_) => asset.model.clips[0].name.clone(),
    }
}

/// What the commands print when they default to the first clip:
/// `playing clip 0 'Survey' (3.417 s)`.
pub fn playing_first_clip(asset: &Asset) -> String {
    let clip = &asset.model.clips[0];
    let name = asset
        .clip_names
        .first()
        .cloned()
        .flatten()
        .unwrap_or_else(|| clip.name.clone());
    format!("playing clip 0 '{name}' ({:.3} s)", clip.duration)
}

/// Fails at once (before any frame is rendered) when `out` cannot be written; a folder
/// output is created. Leaves no file behind.
fn check_writable(out: &Path, folder: bool) -> Result<(), String> {
    let shown = out.display();
    let fail = |e: std::io::Error| format!("--out {shown}: cannot write there ({e})");
    let probe = |path: &Path| {
        OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .and_then(|_| std::fs::remove_file(path))
    };
    if folder {
        std::fs::create_dir_all(out).map_err(fail)?;
        probe(&out.join(format!(".marionette-render-{}", std::process::id()))).map_err(fail)
    } else if out.is_dir() {
        Err(format!(
            "--out {shown} is a folder (end it with '/' for one PNG per frame)"
        ))
    } else if out.exists() {
        OpenOptions::new()
            .write(true)
            .open(out)
            .map(drop)
            .map_err(fail)
    } else {
        probe(out).map_err(fail)
    }
}

fn parse_pair(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}' is not of the form AxB"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("'{v}' in '{s}' is not a positive whole number"))
    };
    Ok((parse(a)?, parse(b)?))
}

fn target_ext(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

enum Target {
    Gif,
    Png,
    Sheet(u32, u32),
    Folder,
}

pub fn run(args: &RenderArgs) -> Result<(), String> {
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 1000.0) {
        return Err(format!("--fps {} must be in (0, 1000]", args.fps));
    }
    if let Some(s) = args.seconds {
        if !(s.is_finite() && s >= 0.0) {
            return Err(format!(
                "--seconds {s} must be a finite, non-negative number"
            ));
        }
    }
    if let Some(d) = args.distance {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!(
                "--distance {d} must be a positive number (in the asset's units)"
            ));
        }
    }
    let out = &args.out;
    let shown = out.display();
    let ext = target_ext(out);
    let is_dir = out.as_os_str().to_string_lossy().ends_with('/') || out.is_dir();
    let target = match (is_dir, ext.as_deref(), args.sheet) {
        (true, _, None) => Target::Folder,
        (false, Some("gif"), None) => Target::Gif,
        (false, Some("png"), None) => Target::Png,
        (false, Some("png"), Some((c, r))) => Target::Sheet(c, r),
        (_, _, Some(_)) => {
            return Err(format!(
                "--sheet needs an output ending in .png, not '{shown}'"
            ))
        }
        _ => {
            return Err(format!(
                "--out '{shown}': use OUT.gif, OUT.png or a folder ending in '/'"
            ))
        }
    };
    let asset = load(&args.file)?;
    let model = &asset.model;
    let mut poses = Poses::new(args, &asset)?;
    let (cycle, looping) = poses.span(&asset)?;
    let seconds = args.seconds.map_or(cycle, f64::from);
    if !(seconds.is_finite() && seconds <= 1e6) {
        return Err(format!("{seconds} s of animation cannot be rendered"));
    }
    let fps = f64::from(args.fps);
    let times: Vec<f64> = match target {
        Target::Png => vec![0.0],
        Target::Sheet(c, r) => {
            let n = (c * r) as usize;
            (0..n).map(|i| seconds * i as f64 / n as f64).collect()
        }
        _ => {
            let n = ((seconds * fps).round() as usize).max(1);
            (0..n).map(|i| i as f64 / fps).collect()
        }
    };
    if times.len() > 100_000 {
        return Err(format!(
            "{} frames is too many (--seconds × --fps ≤ 100000)",
            times.len()
        ));
    }
    // The camera frames the animated bounds over the whole span (joints where there are
    // no meshes).
    let mut bounds = Aabb::EMPTY;
    let mut pose = model.pose_buffers();
    let samples = if seconds > 0.0 { BOUND_SAMPLES } else { 1 };
    for s in 0..samples {
        let t = seconds * s as f64 / (samples - 1).max(1) as f64;
        poses.evaluate(&asset, t, &mut pose)?;
        pose_bounds(model, &pose, &mut bounds);
    }
    let gltf = matches!(target_ext(&args.file).as_deref(), Some("gltf" | "glb"));
    let materials = if gltf {
        match marionette_gltf::load_materials_with_root(&args.file, crate::load::asset_root()) {
            Ok(m) => Some(m),
            Err(e) => {
                eprintln!("warning: materials not read ({e}); drawing in grey");
                None
            }
        }
    } else {
        None
    };
    if let Some(m) = &materials {
        for w in &m.warnings {
            eprintln!("warning: {w}");
        }
    }
    check_writable(out, matches!(target, Target::Folder))?;
    crate::load::check_not_an_input("--out", out, &[&args.file])?;
    let gpu = Gpu::new().map_err(|e| e.to_string())?;
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::new(times.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} frames ({eta})")
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
    );
    bar.set_message(format!("rendering on {}", gpu.adapter_info().name));
    let options = FrameOptions {
        width: args.size.0,
        height: args.size.1,
        yaw_deg: args.yaw,
        pitch_deg: args.pitch,
        distance: args.distance,
        // A model without meshes (BVH, .mcc) is its skeleton.
        skeleton: args.skeleton || model.instances.is_empty(),
        grid: !args.no_grid,
    };
    let err = |e: RenderError| e.to_string();
    let pose_at = |poses: &mut Poses, i: usize, pose: &mut PoseBuffers| {
        poses
            .evaluate(&asset, times[i], pose)
            .map_err(|reason| RenderError::Input {
                what: format!("pose at {} s", times[i]),
                reason,
            })
    };
    let count = times.len();
    // Frames go to their output as they are rendered: a GIF or PNG folder never holds more
    // than one frame in memory (a contact sheet keeps its cells, a still its one frame).
    let mut kept = Vec::new();
    let mut gif = match target {
        Target::Gif => {
            Some(GifWriter::create(out, args.size.0, args.size.1, looping).map_err(err)?)
        }
        _ => None,
    };
    // Frame i is shown from times[i] to times[i + 1], the last one until `seconds`.
    let delays = gif_delays((0..count).map(|i| {
        let last_end = if seconds > times[i] {
            seconds
        } else {
            times[i] + 1.0 / fps
        };
        times.get(i + 1).copied().unwrap_or(last_end) - times[i]
    }));
    let warnings = render_poses_each(
        &gpu,
        model,
        materials.as_ref(),
        count,
        &bounds,
        &options,
        |i, pose| pose_at(&mut poses, i, pose),
        |i, frame| {
            bar.inc(1);
            match (&target, gif.as_mut()) {
                (_, Some(g)) => g.push(frame, delays[i]),
                (Target::Folder, _) => write_png(&out.join(format!("frame_{i:05}.png")), &frame),
                _ => {
                    kept.push(frame);
                    Ok(())
                }
            }
        },
    )
    .map_err(err)?;
    bar.finish_and_clear();
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    match target {
        Target::Gif => {
            if let Some(g) = gif {
                g.finish().map_err(err)?;
            }
        }
        Target::Png => write_png(out, &kept[0]).map_err(err)?,
        Target::Sheet(c, r) => {
            write_png(out, &contact_sheet(&kept, c, r).map_err(err)?).map_err(err)?
        }
        Target::Folder => {}
    }
    eprintln!(
        "wrote {} ({} frame{}, {}x{}) using {}",
        shown,
        count,
        if count == 1 { "" } else { "s" },
        args.size.0,
        args.size.1,
        gpu.describe()
    );
    Ok(())
}
