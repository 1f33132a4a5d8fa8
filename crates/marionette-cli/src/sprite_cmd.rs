//! `marionette info` / `sample` on sprite sheets (Aseprite `.json`), and the dispatch that
//! sends `.json`, `.mdd` and `.pc2` files to the sprite and point-cache commands.

use crate::playback_args::PlaybackArgs;
use clap::Args;
use marionette_core::sprite::SpriteSheet;
use marionette_core::{LoopMode, Playback};
use serde::Serialize;
use std::path::Path;

/// Non-skeletal file kinds, by extension.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Aseprite sprite-sheet JSON.
    Sprite,
    /// MDD or PC2 point cache.
    PointCache,
}

/// `Some` for `.json` (sprite sheet), `.mdd` and `.pc2` (point caches).
pub fn kind(path: &Path) -> Option<Kind> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)?;
    match ext.as_str() {
        "json" => Some(Kind::Sprite),
        "mdd" | "pc2" => Some(Kind::PointCache),
        _ => None,
    }
}

/// `marionette sample` arguments: the skeletal ones plus the sprite / point-cache ones.
#[derive(Args)]
pub struct SampleAll {
    #[command(flatten)]
    pub base: crate::sample::SampleArgs,
    /// Sprite sheets: the frame tag to play (default: every frame in file order).
    #[arg(long)]
    pub tag: Option<String>,
    /// PC2 point caches: scene frames per second (PC2 stores frame numbers, not seconds).
    #[arg(long, default_value_t = 24.0)]
    pub fps: f32,
}

/// `marionette sample`, for any file kind.
pub fn run_sample(args: &SampleAll) -> Result<(), String> {
    crate::load::check_input(&args.base.file, crate::load::SHEETS_AND_CACHES)?;
    match kind(&args.base.file) {
        Some(Kind::Sprite) => sample(args),
        Some(Kind::PointCache) => crate::pointcache_cmd::sample(args),
        None => crate::sample::run(&args.base),
    }
}

/// `marionette info`, for any file kind.
pub fn run_info(path: &Path, json: bool) -> Result<(), String> {
    crate::load::check_input(path, crate::load::SHEETS_AND_CACHES)?;
    match kind(path) {
        Some(Kind::Sprite) => info(path, json),
        Some(Kind::PointCache) => crate::pointcache_cmd::info(path, json),
        None => crate::info::run(path, json),
    }
}

/// The playback `--rate`, `--start` and `--loop` describe, for a clip of `duration_secs`;
/// the skeletal-only options are refused.
pub fn playback(args: &PlaybackArgs, duration_secs: f64, what: &str) -> Result<Playback, String> {
    if !args.blend.is_empty()
        || args.sync.is_some()
        || args.additive.is_some()
        || args.mask.is_some()
        || args.graph.graph.is_some()
    {
        return Err(format!(
            "--blend, --sync, --additive, --mask and --graph apply to skeletal clips, not to {what}"
        ));
    }
    let mode: LoopMode = args.loop_mode.parse().map_err(|e| format!("--loop: {e}"))?;
    Playback::new(duration_secs, args.start, args.rate, mode, None).map_err(|e| e.to_string())
}

fn load_sheet(path: &Path) -> Result<marionette_aseprite::AsepriteSheet, String> {
    marionette_aseprite::load_with_root(path, crate::load::asset_root()).map_err(|e| e.to_string())
}

#[derive(Serialize)]
struct FrameOut {
    index: usize,
    name: String,
    rect: [u32; 4],
    uv: [f32; 4],
}

#[derive(Serialize)]
struct SpriteSampleOut {
    time: f64,
    frame: FrameOut,
}

#[derive(Serialize)]
struct SpriteOutput {
    tag: Option<String>,
    duration: f64,
    samples: Vec<SpriteSampleOut>,
}

fn sample(args: &SampleAll) -> Result<(), String> {
    let base = &args.base;
    let a = load_sheet(&base.file)?;
    let tag = args.tag.as_deref().or(base.clip.as_deref());
    let clip = a
        .sheet
        .clip(tag)
        .map_err(|e| format!("{}: {e}", base.file.display()))?;
    let pb = playback(&base.playback, clip.duration_secs(), "sprite sheets")?;
    let mut samples = Vec::with_capacity(base.times.len());
    for &time in &base.times {
        if !time.is_finite() {
            return Err(format!("--time {time} is not a finite number of seconds"));
        }
        let s = clip.sample(&pb, time).map_err(|e| e.to_string())?;
        samples.push(SpriteSampleOut {
            time,
            frame: FrameOut {
                index: s.frame,
                name: a.sheet.frames()[s.frame].name.clone(),
                rect: s.rect.to_array(),
                uv: s.uv,
            },
        });
    }
    let out = SpriteOutput {
        tag: tag.map(str::to_string),
        duration: clip.duration_secs(),
        samples,
    };
    if base.json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "{} tag {} ({:.4} s)",
            base.file.display(),
            out.tag.as_deref().unwrap_or("(all frames)"),
            out.duration
        );
        for s in &out.samples {
            println!(
                "  t = {} s: frame {} '{}' rect {:?}",
                s.time, s.frame.index, s.frame.name, s.frame.rect
            );
        }
    }
    for w in &a.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}

#[derive(Serialize)]
struct TagInfo {
    name: String,
    from: usize,
    to: usize,
    direction: &'static str,
    /// One loop, seconds.
    duration: f64,
    /// Frame indices in play order.
    sequence: Vec<u32>,
}

#[derive(Serialize)]
struct FrameInfo {
    index: usize,
    name: String,
    rect: [u32; 4],
    duration: f64,
    trimmed: bool,
}

#[derive(Serialize)]
struct SheetInfo {
    format: String,
    image: Option<String>,
    image_size: [u32; 2],
    frames: Vec<FrameInfo>,
    tags: Vec<TagInfo>,
    /// All frames in file order, seconds.
    duration: f64,
    warnings: Vec<String>,
}

fn sheet_info(a: &marionette_aseprite::AsepriteSheet) -> Result<SheetInfo, String> {
    let s: &SpriteSheet = &a.sheet;
    let mut tags = Vec::new();
    for t in s.tags() {
        let c = s.clip(Some(&t.name)).map_err(|e| e.to_string())?;
        tags.push(TagInfo {
            name: t.name.clone(),
            from: t.from,
            to: t.to,
            direction: t.direction.as_str(),
            duration: c.duration_secs(),
            sequence: c.sequence().to_vec(),
        });
    }
    Ok(SheetInfo {
        format: format!(
            "Aseprite JSON ({})",
            match a.layout {
                marionette_aseprite::Layout::Hash => "hash",
                marionette_aseprite::Layout::Array => "array",
            }
        ),
        image: a.image_path.as_ref().map(|p| p.display().to_string()),
        image_size: [s.image_size().0, s.image_size().1],
        frames: s
            .frames()
            .iter()
            .enumerate()
            .map(|(index, f)| FrameInfo {
                index,
                name: f.name.clone(),
                rect: f.rect.to_array(),
                duration: f.duration_secs,
                trimmed: f.is_trimmed(),
            })
            .collect(),
        tags,
        duration: s.clip(None).map_err(|e| e.to_string())?.duration_secs(),
        warnings: a.warnings.clone(),
    })
}

fn info(path: &Path, json: bool) -> Result<(), String> {
    let a = load_sheet(path)?;
    let i = sheet_info(&a)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&i).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!("{} ({})", path.display(), i.format);
    println!(
        "  image: {} ({}x{} px)",
        i.image.as_deref().unwrap_or("(none)"),
        i.image_size[0],
        i.image_size[1]
    );
    println!("  frames: {}, {:.4} s in all", i.frames.len(), i.duration);
    for f in &i.frames {
        println!(
            "  frame {:>3} {:<28} rect {:?} {:.3} s{}",
            f.index,
            f.name,
            f.rect,
            f.duration,
            if f.trimmed { " (trimmed)" } else { "" }
        );
    }
    for t in &i.tags {
        println!(
            "  tag {}: frames {}..={} {}, {:.4} s, plays {:?}",
            t.name, t.from, t.to, t.direction, t.duration, t.sequence
        );
    }
    for w in &i.warnings {
        println!("  warning: {w}");
    }
    Ok(())
}
