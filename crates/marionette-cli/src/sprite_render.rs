//! `marionette render SHEET.json [--tag NAME] --out OUT.gif`: a sprite clip played into a
//! GIF on the CPU (no GPU): each step of the tag's play sequence (its direction, ping-pong
//! included) is one GIF frame cut from the atlas, shown for that frame's duration.
//!
//! - Trimmed frames are placed at their `spriteSourceSize` offset inside the untrimmed
//!   frame; the GIF is as large as the largest untrimmed frame of the clip, transparent
//!   where no pixels are.
//! - GIF delays are whole hundredths of a second: the step boundaries (cumulative times)
//!   are rounded, so delays of 100 ms frames are exact and rounding never accumulates.
//! - `--rate R` divides the durations by |R| (negative: the sequence backwards); `--loop`
//!   `repeat` (render's default) loops the GIF forever, `once` plays it once and stays on
//!   the last frame, `pingpong` plays the sequence forward then backward (the turning
//!   frames shown once for twice their duration, as the continuous playback does).
//! - Options that only mean something for skeletal clips or the GPU renderer
//!   (`--timeline`, `--sheet`, `--skeleton`, `--blend`, …) are refused; `--size`, `--fps`,
//!   `--yaw`/`--pitch`/`--distance` and `--no-grid` do not apply and are ignored.

use crate::render::RenderArgs;
use crate::sprite_cmd::{kind, Kind};
use clap::Args;
use marionette_core::sprite::SpriteSheet;
use marionette_core::LoopMode;
use marionette_render::impostor::{read_png, write_gif_delays};
use marionette_render::Frame;

/// `marionette render` arguments: the GPU renderer's plus the sprite sheet's `--tag`.
#[derive(Args)]
pub struct RenderAll {
    #[command(flatten)]
    pub base: RenderArgs,
    /// Sprite sheets: the frame tag to play (default: every frame in file order).
    #[arg(long)]
    pub tag: Option<String>,
}

/// `marionette render`, for any file kind: sprite sheets here, the rest on the GPU.
pub fn run_any(args: &RenderAll) -> Result<(), String> {
    crate::load::check_input(&args.base.file, crate::load::SHEETS)?;
    match kind(&args.base.file) {
        Some(Kind::Sprite) => run(args),
        _ if args.tag.is_some() => Err(format!(
            "--tag applies to sprite sheets (.json), not to {} (use --clip)",
            args.base.file.display()
        )),
        _ => crate::render::run(&args.base),
    }
}

/// One GIF frame: the sheet frame shown and for how long (seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub frame: usize,
    pub secs: f64,
}

/// The steps the GIF shows for one loop of `tag` at `rate` in loop `mode`.
pub fn steps(
    sheet: &SpriteSheet,
    tag: Option<&str>,
    rate: f64,
    mode: LoopMode,
) -> Result<Vec<Step>, String> {
    if !(rate.is_finite() && rate != 0.0) {
        return Err(format!("--rate {rate} must be finite and non-zero"));
    }
    let clip = sheet.clip(tag).map_err(|e| e.to_string())?;
    let starts = clip.step_starts_secs();
    let seq = clip.sequence();
    let mut out: Vec<Step> = seq
        .iter()
        .enumerate()
        .map(|(i, &f)| {
            let end = starts.get(i + 1).copied().unwrap_or(clip.duration_secs());
            Step {
                frame: f as usize,
                secs: (end - starts[i]) / rate.abs(),
            }
        })
        .collect();
    if rate < 0.0 {
        out.reverse();
    }
    if mode == LoopMode::PingPong {
        let back: Vec<Step> = out.iter().rev().copied().collect();
        for s in back {
            match out.last_mut() {
                Some(last) if last.frame == s.frame => last.secs += s.secs,
                _ => out.push(s),
            }
        }
        // The loop turns again at the start: the last step is the first frame; merge it
        // into the first step so the wrap shows that frame once.
        if out.len() > 1 && out.last().map(|s| s.frame) == out.first().map(|s| s.frame) {
            let tail = out.pop().map_or(0.0, |s| s.secs);
            out[0].secs += tail;
        }
    }
    Ok(out)
}

/// GIF delays (hundredths of a second) for step durations: rounded step boundaries, at
/// least 1.
#[must_use]
pub fn delays_cs(steps: &[Step]) -> Vec<u16> {
    let mut t = 0.0f64;
    let mut prev = 0i64;
    steps
        .iter()
        .map(|s| {
            t += s.secs;
            let end = (t * 100.0).round() as i64;
            let d = (end - prev).clamp(1, i64::from(u16::MAX));
            prev += d;
            d as u16
        })
        .collect()
}

/// Cuts frame `index` of `sheet` out of `atlas` into a `size` canvas (its untrimmed frame,
/// pixels placed at their source offset, top-left aligned).
#[must_use]
pub fn cut_frame(sheet: &SpriteSheet, atlas: &Frame, index: usize, size: (u32, u32)) -> Frame {
    let (w, h) = size;
    let mut rgba = vec![0u8; (w * h * 4) as usize];
    if let Some(f) = sheet.frames().get(index) {
        let (r, s) = (f.rect, f.source_rect);
        for y in 0..r.h {
            for x in 0..r.w {
                let (ax, ay) = (r.x + x, r.y + y);
                let (cx, cy) = (s.x + x, s.y + y);
                if ax < atlas.width && ay < atlas.height && cx < w && cy < h {
                    let src = ((ay * atlas.width + ax) * 4) as usize;
                    let dst = ((cy * w + cx) * 4) as usize;
                    rgba[dst..dst + 4].copy_from_slice(&atlas.rgba[src..src + 4]);
                }
            }
        }
    }
    Frame {
        width: w,
        height: h,
        rgba,
    }
}

fn run(args: &RenderAll) -> Result<(), String> {
    let base = &args.base;
    let shown = base.out.display();
    match base.out.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("gif") => {}
        _ => {
            return Err(format!(
                "--out '{shown}': a sprite sheet renders to OUT.gif"
            ))
        }
    }
    let refused: Vec<&str> = [
        (base.timeline.is_some(), "--timeline"),
        (base.sheet.is_some(), "--sheet"),
        (base.skeleton, "--skeleton"),
        (base.seconds.is_some(), "--seconds"),
        (base.rest, "--rest"),
    ]
    .iter()
    .filter(|(given, _)| *given)
    .map(|(_, name)| *name)
    .collect();
    if !refused.is_empty() {
        return Err(format!(
            "{} do not apply to sprite sheets",
            refused.join(", ")
        ));
    }
    let a = marionette_aseprite::load_with_root(&base.file, crate::load::asset_root())
        .map_err(|e| e.to_string())?;
    for w in &a.warnings {
        eprintln!("warning: {w}");
    }
    let tag = args.tag.as_deref().or(base.clip.as_deref());
    // Validates the playback options the same way `sample` does (skeletal ones refused).
    let clip = a
        .sheet
        .clip(tag)
        .map_err(|e| format!("{}: {e}", base.file.display()))?;
    crate::sprite_cmd::playback(&base.playback, clip.duration_secs(), "sprite sheets")?;
    let mode: LoopMode = base
        .playback
        .loop_mode
        .parse()
        .map_err(|e| format!("--loop: {e}"))?;
    let steps = steps(&a.sheet, tag, base.playback.rate, mode)
        .map_err(|e| format!("{}: {e}", base.file.display()))?;
    let image = a.image_path.as_deref().ok_or_else(|| {
        format!(
            "{}: no meta.image: nothing to cut the frames from",
            base.file.display()
        )
    })?;
    let atlas = read_png(image).map_err(|e| e.to_string())?;
    let size = steps.iter().fold((1, 1), |(w, h), s| {
        let f = &a.sheet.frames()[s.frame];
        (w.max(f.source_size.0), h.max(f.source_size.1))
    });
    let frames: Vec<Frame> = steps
        .iter()
        .map(|s| cut_frame(&a.sheet, &atlas, s.frame, size))
        .collect();
    let delays = delays_cs(&steps);
    write_gif_delays(&base.out, &frames, &delays, mode != LoopMode::Once)
        .map_err(|e| e.to_string())?;
    eprintln!(
        "wrote {shown} ({} frames, {}x{} px, {:.2} s per loop) from {} tag {}",
        frames.len(),
        size.0,
        size.1,
        f64::from(delays.iter().map(|&d| u32::from(d)).sum::<u32>()) / 100.0,
        base.file.display(),
        tag.unwrap_or("(all frames)")
    );
    Ok(())
}
