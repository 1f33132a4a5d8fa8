//! `marionette bake-cache FILE --clip NAME --fps F --out OUT.pc2`: a skinned or morphed
//! clip baked into a point cache, with the interpolation error of playing it back.
//!
//! Every primitive of every mesh instance is deformed (morph targets, then skinning) and
//! the vertices are concatenated in instance order, then primitive order, into one cache.
//! Frame `k` is the clip at `k / F` seconds, `k = 0 ..= ⌈duration · F⌉` (a last frame past
//! the end holds the end pose, as the clip does). The PC2 file stores start frame 0 and
//! sample rate 1: play it back at `--fps F`.

use crate::load::{load, Asset};
use crate::playback_args::Script;
use clap::Args;
use marionette_core::animator::SequencePlayer;
use marionette_core::glam::Vec3;
use marionette_core::model::DeformScratch;
use marionette_core::vertex_cache::VertexCache;
use marionette_core::PoseBuffers;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args)]
pub struct BakeCacheArgs {
    pub file: PathBuf,
    /// Clip name or index (default: the first clip).
    #[arg(long)]
    pub clip: Option<String>,
    /// Frames per second of the cache (> 0).
    #[arg(long, allow_negative_numbers = true)]
    pub fps: f32,
    /// Output PC2 file (written when the bake succeeds).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Resolves a clip name or index (the same rules and message as `sample --clip`).
pub use crate::sample::resolve_clip as clip_index;

/// `--clip` resolved, or the first clip (saying so on stderr) when it is not given.
pub fn first_clip_or(asset: &Asset, clip: Option<&str>) -> Result<usize, String> {
    match clip {
        Some(name) => clip_index(asset, name),
        None if asset.model.clips.is_empty() => clip_index(asset, "0"),
        None => {
            eprintln!("{}", crate::render::playing_first_clip(asset));
            Ok(0)
        }
    }
}

/// Evaluates a clip and deforms every primitive of every instance.
pub struct Deformer<'a> {
    asset: &'a Asset,
    clip: usize,
    player: SequencePlayer,
    buffers: PoseBuffers,
    scratch: DeformScratch,
    one: Vec<Vec3>,
}

impl<'a> Deformer<'a> {
    pub fn new(asset: &'a Asset, clip: usize) -> Result<Self, String> {
        Ok(Deformer {
            asset,
            clip,
            player: Script::clip(asset, clip)?.player()?,
            buffers: asset.model.pose_buffers(),
            scratch: DeformScratch::default(),
            one: Vec::new(),
        })
    }

    /// Total vertices over all instances and primitives.
    pub fn vertex_count(&self) -> usize {
        let m = &self.asset.model;
        m.instances
            .iter()
            .map(|i| {
                m.meshes[i.mesh]
                    .primitives
                    .iter()
                    .map(|p| p.positions.len())
                    .sum::<usize>()
            })
            .sum()
    }

    /// The exact deformed positions at clip-local `t` seconds (clamped to the clip),
    /// replacing `out`.
    pub fn positions_at(&mut self, t: f32, out: &mut Vec<Vec3>) -> Result<(), String> {
        let m = &self.asset.model;
        let t = t.clamp(0.0, m.clips[self.clip].duration);
        Script::pose_at(&mut self.player, f64::from(t), &mut self.buffers)?;
        out.clear();
        for (i, inst) in m.instances.iter().enumerate() {
            for p in 0..m.meshes[inst.mesh].primitives.len() {
                m.deform_primitive(i, p, &self.buffers, &mut self.scratch, &mut self.one, None)
                    .map_err(|e| format!("instance {i} primitive {p}: {e}"))?;
                out.extend_from_slice(&self.one);
            }
        }
        Ok(())
    }
}

/// A clip baked at `fps`, and how far playing it back strays from the exact positions.
pub struct Baked {
    pub cache: VertexCache,
    /// Largest distance at the baked frame times (0 when playback is exact).
    pub max_error_at_frames: f32,
    /// Largest and mean distance at ¼, ½ and ¾ of every frame interval, asset units.
    pub max_error_between: f32,
    pub mean_error_between: f32,
    /// Diagonal of the bounding box of all baked positions.
    pub bbox_diagonal: f32,
}

pub fn bake(asset: &Asset, clip: usize, fps: f32) -> Result<Baked, String> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(format!("--fps {fps} must be a finite number > 0"));
    }
    let mut d = Deformer::new(asset, clip)?;
    let v = d.vertex_count();
    if v == 0 {
        return Err("the file has no mesh vertices to bake".into());
    }
    let duration = asset.model.clips[clip].duration;
    let last = ((duration * fps) - 1e-4).ceil().max(0.0) as usize;
    if last > 100_000 {
        return Err(format!("{} frames is too many to bake", last + 1));
    }
    let mut frame = Vec::new();
    let mut all = Vec::with_capacity((last + 1) * v);
    for k in 0..=last {
        d.positions_at(k as f32 / fps, &mut frame)?;
        all.extend_from_slice(&frame);
    }
    let (lo, hi) = all.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let cache = VertexCache::uniform(v, 0.0, fps, all).map_err(|e| e.to_string())?;
    // Playback error: at every baked frame (expected 0) and inside every interval.
    let mut played = vec![Vec3::ZERO; v];
    let mut worst_frames = 0.0f32;
    for k in 0..=last {
        let t = cache.frame_times_secs()[k];
        d.positions_at(t, &mut frame)?;
        cache
            .sample_local(f64::from(t), &mut played)
            .map_err(|e| e.to_string())?;
        worst_frames = worst_frames.max(max_distance(&frame, &played));
    }
    let (mut worst, mut sum, mut n) = (0.0f32, 0.0f64, 0usize);
    for k in 0..last {
        for q in [0.25f32, 0.5, 0.75] {
            let t = (k as f32 + q) / fps;
            d.positions_at(t, &mut frame)?;
            cache
                .sample_local(f64::from(t), &mut played)
                .map_err(|e| e.to_string())?;
            for (a, b) in frame.iter().zip(&played) {
                let e = (*a - *b).length();
                worst = worst.max(e);
                sum += f64::from(e);
                n += 1;
            }
        }
    }
    Ok(Baked {
        cache,
        max_error_at_frames: worst_frames,
        max_error_between: worst,
        mean_error_between: if n > 0 { (sum / n as f64) as f32 } else { 0.0 },
        bbox_diagonal: (hi - lo).length(),
    })
}

fn max_distance(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f32::max)
}

#[derive(Serialize)]
struct Report {
    file: String,
    clip: String,
    out: String,
    fps: f32,
    frames: usize,
    vertices: usize,
    bytes: usize,
    max_error_at_frames: f32,
    max_error_between_frames: f32,
    mean_error_between_frames: f32,
    bbox_diagonal: f32,
}

pub fn run(args: &BakeCacheArgs) -> Result<(), String> {
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(format!("--fps {} must be a finite number > 0", args.fps));
    }
    crate::load::check_out_file("--out", &args.out)?;
    crate::load::check_not_an_input("--out", &args.out, &[&args.file])?;
    let asset = load(&args.file)?;
    let clip = first_clip_or(&asset, args.clip.as_deref())?;
    let b = bake(&asset, clip, args.fps)?;
    let pc2 = marionette_pointcache::Pc2 {
        vertex_count: b.cache.vertex_count(),
        start_frame: 0.0,
        sample_rate: 1.0,
        positions: b.cache.positions().to_vec(),
    };
    let bytes = marionette_pointcache::write_pc2(&pc2).map_err(|e| e.to_string())?;
    crate::load::write_output(&args.out, &bytes)?;
    let r = Report {
        file: args.file.display().to_string(),
        clip: asset.model.clips[clip].name.clone(),
        out: args.out.display().to_string(),
        fps: args.fps,
        frames: b.cache.frame_count(),
        vertices: b.cache.vertex_count(),
        bytes: marionette_pointcache::PC2_HEADER_BYTES + b.cache.position_bytes(),
        max_error_at_frames: b.max_error_at_frames,
        max_error_between_frames: b.max_error_between,
        mean_error_between_frames: b.mean_error_between,
        bbox_diagonal: b.bbox_diagonal,
    };
    if args.json {
        println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{}: clip '{}' baked at {} fps: {} frames x {} vertices, {} bytes",
            r.out, r.clip, r.fps, r.frames, r.vertices, r.bytes
        );
        println!(
            "  playback error: {:.3e} at the baked frames, max {:.3e} / mean {:.3e} between frames (bbox diagonal {:.4})",
            r.max_error_at_frames, r.max_error_between_frames, r.mean_error_between_frames, r.bbox_diagonal
        );
    }
    Ok(())
}
