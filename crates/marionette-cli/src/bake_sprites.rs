//! `marionette bake-sprites`: impostors. A skeletal clip rendered (on the GPU) from D view
//! directions at N evenly spaced clip times into one sprite sheet PNG, plus an
//! Aseprite-compatible JSON beside it that the sprite importer reads back.
//!
//! ## Layout
//! The sheet is a grid of **N columns (clip times) × D rows (directions)**, each cell
//! `--size` pixels. Frame `d·N + k` (row-major, the JSON's frame order) is direction `d` at
//! clip time `k · duration / N`; it is named `"<stem> dir<d> <k>"` and shown for
//! `duration / N` (Aseprite stores whole milliseconds, so this is rounded). Tag `dir<d>`
//! (forward) covers frames `d·N ..= d·N + N − 1`: one loop of the clip seen from direction
//! `d`.
//!
//! ## Directions
//! Direction `d` is the camera at yaw `yaw0 + 360° · d / D` about +Y around the model (yaw
//! 0 looks at the model's +Z side; positive yaw is counter-clockwise seen from above), at
//! `--pitch` degrees above the horizon. That is the convention of
//! `marionette_core::sprite::view_direction` for a sprite whose facing is the model's +Z:
//! at run time, show tag `dir<view_direction(...)>`. Every cell has the same framing (the
//! cylinder the animated bounds over the clip sweep about the vertical axis), so directions
//! line up and the model fills the cell from every direction.
//!
//! ## Extra metadata
//! `meta.impostor` (ignored by Aseprite and by readers that do not know it) gives what a
//! billboard needs to stand the sprite on the ground: `units_per_px` (model units per pixel
//! at the model's depth), `pivot_px` (the cell pixel of the ground point below the model's
//! centre), `directions`, `frames`, `yaw0_deg`, `pitch_deg`, `clip`.

use crate::load::load;
use crate::sample::resolve_clip;
use clap::Args;
use marionette_core::sprite::{Direction, FrameTag, Rect, SpriteFrame, SpriteSheet};
use marionette_render::impostor::{impostor_framing, render_views, ViewsOptions};
use marionette_render::{clip_bounds, contact_sheet, write_png, Gpu, RenderError};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct BakeSpritesArgs {
    /// A skinned model with clips (.glb/.gltf; .bvh/.mcc are drawn as their skeleton).
    pub file: PathBuf,
    /// Clip name or index (default: the first clip).
    #[arg(long)]
    pub clip: Option<String>,
    /// View directions around the model (rows of the sheet), 1..=64.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub directions: u32,
    /// Frames per direction, evenly spaced over one loop of the clip (columns), 1..=256.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub frames: u32,
    /// The sheet image, SHEET.png; the JSON is written beside it as SHEET.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Cell size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "128x128", value_parser = parse_size, allow_hyphen_values = true)]
    pub size: (u32, u32),
    /// Camera pitch above the horizon, degrees (the same for every direction).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub pitch: f32,
    /// Yaw of direction 0, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub yaw0: f32,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}' is not of the form WIDTHxHEIGHT"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| (1..=4096).contains(&n))
            .ok_or_else(|| format!("'{v}' in '{s}' is not a whole number in 1..=4096"))
    };
    Ok((parse(a)?, parse(b)?))
}

/// The JSON path for a sheet image: same folder and stem, `.json`.
#[must_use]
pub fn json_path(png: &Path) -> PathBuf {
    png.with_extension("json")
}

pub fn run(args: &BakeSpritesArgs) -> Result<(), String> {
    let (d_count, n_count) = (args.directions, args.frames);
    if !(1..=64).contains(&d_count) {
        return Err(format!("--directions {d_count} must be in 1..=64"));
    }
    if !(1..=256).contains(&n_count) {
        return Err(format!("--frames {n_count} must be in 1..=256"));
    }
    let (w, h) = args.size;
    let (sheet_w, sheet_h) = (
        u64::from(w) * u64::from(n_count),
        u64::from(h) * u64::from(d_count),
    );
    if sheet_w > 16_384 || sheet_h > 16_384 {
        return Err(format!(
            "the sheet would be {sheet_w}x{sheet_h} px (at most 16384 a side): use a smaller --size or fewer --frames/--directions"
        ));
    }
    if !(args.pitch.is_finite() && args.pitch.abs() <= 89.0) {
        return Err(format!("--pitch {} must be within ±89 degrees", args.pitch));
    }
    if !args.yaw0.is_finite() {
        return Err(format!("--yaw0 {} is not finite", args.yaw0));
    }
    let out = &args.out;
    match out.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => {}
        _ => return Err(format!("--out '{}' must end in .png", out.display())),
    }
    let json_out = json_path(out);
    crate::load::check_out_file("--out", out)?;
    crate::load::check_not_an_input("--out", out, &[&args.file])?;
    crate::load::check_not_an_input("--out", &json_out, &[&args.file])?;
    if json_out.is_dir() {
        return Err(format!(
            "{} (the sheet's JSON) is a directory",
            json_out.display()
        ));
    }
    let asset = load(&args.file)?;
    let model = &asset.model;
    let c = match args.clip.as_deref() {
        Some(name) => {
            resolve_clip(&asset, name).map_err(|e| format!("{}: {e}", args.file.display()))?
        }
        None => crate::bake_cache::first_clip_or(&asset, None)
            .map_err(|e| format!("{}: {e}", args.file.display()))?,
    };
    let clip = &model.clips[c];
    let duration = f64::from(clip.duration);
    if !(duration.is_finite() && duration > 0.0) {
        return Err(format!(
            "{}: clip '{}' has duration {duration} s; a sprite sheet needs a clip that moves",
            args.file.display(),
            clip.name
        ));
    }
    let times: Vec<f64> = (0..n_count)
        .map(|k| duration * f64::from(k) / f64::from(n_count))
        .collect();
    let yaws: Vec<f32> = (0..d_count)
        .map(|d| args.yaw0 + 360.0 * d as f32 / d_count as f32)
        .collect();
    let gltf = matches!(
        args.file
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("gltf" | "glb")
    );
    let materials = if gltf {
        match marionette_gltf::load_materials_with_root(&args.file, crate::load::asset_root()) {
            Ok(m) => {
                for w in &m.warnings {
                    eprintln!("warning: {w}");
                }
                Some(m)
            }
            Err(e) => {
                eprintln!("warning: materials not read ({e}); drawing in grey");
                None
            }
        }
    } else {
        None
    };
    let bounds = clip_bounds(model, Some(c), 32);
    let options = ViewsOptions {
        width: w,
        height: h,
        pitch_deg: args.pitch,
        distance: None,
        skeleton: model.instances.is_empty(),
    };
    let gpu = Gpu::new().map_err(|e| e.to_string())?;
    let mut player = crate::playback_args::Script::clip(&asset, c)?.player()?;
    let (views, warnings) = render_views(
        &gpu,
        model,
        materials.as_ref(),
        &bounds,
        &options,
        &yaws,
        times.len(),
        |i, pose| {
            crate::playback_args::Script::pose_at(&mut player, times[i], pose).map_err(|e| {
                RenderError::Input {
                    what: format!("pose at {} s", times[i]),
                    reason: e,
                }
            })
        },
    )
    .map_err(|e| e.to_string())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let cells: Vec<_> = views.into_iter().flatten().collect();
    let image = contact_sheet(&cells, n_count, d_count).map_err(|e| e.to_string())?;
    let stem = args
        .file
        .file_stem()
        .map_or_else(|| "sprite".into(), |s| s.to_string_lossy().into_owned());
    let frame_secs = duration / f64::from(n_count);
    let mut frames = Vec::with_capacity(cells.len());
    for d in 0..d_count {
        for k in 0..n_count {
            frames.push(SpriteFrame::untrimmed(
                format!("{stem} dir{d} {k}"),
                Rect::new(k * w, d * h, w, h),
                frame_secs,
            ));
        }
    }
    let n = n_count as usize;
    let tags = (0..d_count as usize)
        .map(|d| FrameTag {
            name: format!("dir{d}"),
            from: d * n,
            to: d * n + n - 1,
            direction: Direction::Forward,
        })
        .collect();
    let sheet = SpriteSheet::new((image.width, image.height), frames, tags)
        .map_err(|e| format!("building the sheet: {e}"))?;
    let image_name = out
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut json: Value = serde_json::from_str(&marionette_aseprite::to_json(&sheet, &image_name))
        .map_err(|e| format!("sheet JSON: {e}"))?;
    let framing = impostor_framing(&bounds, &options);
    json["meta"]["impostor"] = json!({
        "clip": clip.name,
        "directions": d_count,
        "frames": n_count,
        "yaw0_deg": args.yaw0,
        "pitch_deg": args.pitch,
        "units_per_px": framing.units_per_px,
        "pivot_px": framing.pivot_px,
        "camera_distance": framing.camera_distance,
        "fov_y_deg": framing.fov_y_deg,
    });
    let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())? + "\n";
    // Both files are written atomically; if the JSON fails, the new PNG is taken back.
    write_png(out, &image).map_err(|e| e.to_string())?;
    if let Err(e) = crate::load::write_output(&json_out, text.as_bytes()) {
        let _ = std::fs::remove_file(out);
        return Err(e);
    }
    eprintln!(
        "wrote {} ({}x{} px: {n_count} frames x {d_count} directions of {w}x{h}, {:.0} ms each) and {} using {}",
        out.display(),
        image.width,
        image.height,
        frame_secs * 1000.0,
        json_out.display(),
        gpu.describe()
    );
    Ok(())
}
