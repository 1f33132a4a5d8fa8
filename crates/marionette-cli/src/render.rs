//! `marionette render`: a clip to an animated GIF, a PNG per frame, or a contact sheet,
//! skinned and morphed on the GPU (headless; lavapipe works where there is no GPU).
//!
//! Note: playback options (rate, loop mode, blending) do not exist in `sample` yet; when
//! they land, `render` should reuse them. Until then the clip plays once at rate 1 and
//! wraps when `--seconds` exceeds its duration.

use crate::load::load;
use crate::sample::resolve_clip;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use marionette_render::{contact_sheet, render_clip, write_gif, write_png, FrameOptions, Gpu};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct RenderArgs {
    pub file: PathBuf,
    /// Clip name or index; without it the rest pose is drawn.
    #[arg(long)]
    pub clip: Option<String>,
    /// OUT.gif (looping animation), OUT.png (first frame, or a sheet with --sheet) or
    /// DIR/ (one PNG per frame).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames per second.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f32,
    /// Frame size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = parse_pair)]
    pub size: (u32, u32),
    /// Length in seconds (default: the clip's duration; the clip wraps past its end).
    #[arg(long)]
    pub seconds: Option<f32>,
    /// Draw bones and joints on top.
    #[arg(long)]
    pub skeleton: bool,
    /// Leave out the ground grid.
    #[arg(long)]
    pub no_grid: bool,
    /// Contact sheet COLSxROWS of frames spread over the clip (needs OUT.png).
    #[arg(long, value_parser = parse_pair)]
    pub sheet: Option<(u32, u32)>,
    /// Camera yaw about +Y, degrees.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub yaw: f32,
    /// Camera pitch above the horizon, degrees.
    #[arg(long, default_value_t = 15.0, allow_negative_numbers = true)]
    pub pitch: f32,
    /// Camera distance in metres (default: framed on the animated bounds).
    #[arg(long)]
    pub distance: Option<f32>,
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
    let out = &args.out;
    let shown = out.display();
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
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
    let clip = args
        .clip
        .as_deref()
        .map(|name| resolve_clip(&asset, name))
        .transpose()?;
    let duration = clip.map_or(0.0, |c| model.clips[c].duration);
    let seconds = args.seconds.unwrap_or(duration);
    let times: Vec<f32> = match target {
        Target::Png => vec![0.0],
        Target::Sheet(c, r) => {
            let n = (c * r) as usize;
            (0..n).map(|i| seconds * i as f32 / n as f32).collect()
        }
        _ => {
            let n = ((seconds * args.fps).round() as usize).max(1);
            (0..n).map(|i| i as f32 / args.fps).collect()
        }
    };
    if times.len() > 100_000 {
        return Err(format!(
            "{} frames is too many (--seconds × --fps ≤ 100000)",
            times.len()
        ));
    }
    // The clip wraps past its end (loop); a clip of duration 0 holds its only pose.
    let times: Vec<f32> = times
        .into_iter()
        .map(|t| if duration > 0.0 { t % duration } else { 0.0 })
        .collect();
    let materials = match marionette_gltf::load_materials(&args.file) {
        Ok(m) => Some(m),
        Err(e) => {
            eprintln!("warning: materials not read ({e}); drawing in grey");
            None
        }
    };
    if let Some(m) = &materials {
        for w in &m.warnings {
            eprintln!("warning: {w}");
        }
    }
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
        skeleton: args.skeleton,
        grid: !args.no_grid,
    };
    let (frames, warnings) = render_clip(
        &gpu,
        model,
        materials.as_ref(),
        clip,
        &times,
        &options,
        |_, _, _| {},
        |_| bar.inc(1),
    )
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let err = |e: marionette_render::RenderError| e.to_string();
    match target {
        Target::Gif => write_gif(out, &frames, args.fps).map_err(err)?,
        Target::Png => write_png(out, &frames[0]).map_err(err)?,
        Target::Sheet(c, r) => {
            write_png(out, &contact_sheet(&frames, c, r).map_err(err)?).map_err(err)?
        }
        Target::Folder => {
            std::fs::create_dir_all(out).map_err(|e| format!("{shown}: {e}"))?;
            for (i, f) in frames.iter().enumerate() {
                write_png(&Path::new(out).join(format!("frame_{i:05}.png")), f).map_err(err)?;
            }
        }
    }
    eprintln!(
        "wrote {} ({} frame{}, {}x{}) using {}",
        shown,
        frames.len(),
        if frames.len() == 1 { "" } else { "s" },
        args.size.0,
        args.size.1,
        gpu.describe()
    );
    Ok(())
}
