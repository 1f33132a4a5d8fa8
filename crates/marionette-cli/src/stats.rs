//! `marionette stats FILE [--clip NAME] [--json]`: one clip as per-vertex data, as morph
//! weights and as skeletal keys — bytes per second of animation, counts, and the error of
//! the approximating representation (a point cache at the clip's key rate) against the
//! exact per-vertex positions.
//!
//! Byte counts are of the animated data as stored at runtime (f32 times and values;
//! rotations 16 bytes, translations and scales 12, weights 4; CUBICSPLINE tangents
//! included). `static_bytes` is what the representation needs once, whatever the length:
//! the rest mesh for all three, plus morph-target deltas, or skin influences and inverse
//! bind matrices. Skeletal keys and morph weights *are* the source here, so their error is
//! 0 by definition; the point cache's error is measured at ¼, ½, ¾ of every frame interval.

use crate::bake_cache::{bake, clip_index};
use crate::load::{load, Asset};
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args)]
pub struct StatsArgs {
    pub file: PathBuf,
    /// Clip name or index (default: every clip).
    #[arg(long)]
    pub clip: Option<String>,
    /// Point-cache rate, frames per second (default: the clip's key rate, else 30).
    #[arg(long, allow_negative_numbers = true)]
    pub fps: Option<f32>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Representation {
    name: &'static str,
    bytes_per_second: f64,
    static_bytes: usize,
    /// Largest distance from the exact positions, asset units (`0` for the source).
    max_error: f32,
    mean_error: f32,
    note: String,
}

#[derive(Serialize)]
struct ClipStats {
    clip: String,
    duration: f32,
    vertices: usize,
    joints: usize,
    skinned_joints: usize,
    morph_targets: usize,
    translation_keys: usize,
    rotation_keys: usize,
    scale_keys: usize,
    weight_keys: usize,
    bbox_diagonal: f32,
    representations: Vec<Representation>,
}

fn clip_stats(asset: &Asset, c: usize, fps: Option<f32>) -> Result<ClipStats, String> {
    let m = &asset.model;
    let clip = &m.clips[c];
    let d = f64::from(clip.duration).max(1e-9);
    let rate = fps.or(clip.frame_rate_hz).unwrap_or(30.0);
    let baked = bake(asset, c, rate)?;
    let v = baked.cache.vertex_count();
    let keys = |t: &[f32]| t.len();
    let tk: usize = clip.translations.iter().map(|t| keys(&t.times)).sum();
    let rk: usize = clip.rotations.iter().map(|t| keys(&t.times)).sum();
    let sk: usize = clip.scales.iter().map(|t| keys(&t.times)).sum();
    let wk: usize = clip.weights.iter().map(|t| keys(&t.times)).sum();
    let bytes_of = |times: usize, values: usize, size: usize| times * 4 + values * size;
    let skel_bytes: usize = clip
        .translations
        .iter()
        .chain(&clip.scales)
        .map(|t| bytes_of(t.times.len(), t.values.len(), 12))
        .chain(
            clip.rotations
                .iter()
                .map(|t| bytes_of(t.times.len(), t.values.len(), 16)),
        )
        .sum();
    let weight_bytes: usize = clip
        .weights
        .iter()
        .map(|t| bytes_of(t.times.len(), t.values.len(), 4))
        .sum();
    let rest_bytes = v * 12;
    let mut targets = 0;
    let mut delta_bytes = 0;
    let mut influence_bytes = 0;
    for inst in &m.instances {
        let mesh = &m.meshes[inst.mesh];
        targets += mesh.morph_target_count();
        for p in &mesh.primitives {
            for t in &p.morph_targets {
                delta_bytes += t.position_deltas.as_ref().map_or(0, |x| x.len() * 12);
            }
            if let Some(i) = &p.influences {
                influence_bytes += i.joints.len() * 2 + i.weights.len() * 4;
            }
        }
    }
    let skinned_joints: usize = m.skins.iter().map(|s| s.joints.len()).sum();
    let mut reps = vec![Representation {
        name: "per-vertex (point cache)",
        bytes_per_second: v as f64 * 12.0 * f64::from(rate),
        static_bytes: 0,
        max_error: baked.max_error_between,
        mean_error: baked.mean_error_between,
        note: format!(
            "{} frames at {rate} Hz, linear between frames; {:.1e} at the frames",
            baked.cache.frame_count(),
            baked.max_error_at_frames
        ),
    }];
    if targets > 0 {
        reps.push(Representation {
            name: "morph weights",
            bytes_per_second: weight_bytes as f64 / d,
            static_bytes: rest_bytes + delta_bytes,
            max_error: 0.0,
            mean_error: 0.0,
            note: format!("{targets} targets; the source of the morphing"),
        });
    }
    if skel_bytes > 0 {
        reps.push(Representation {
            name: "skeletal keys",
            bytes_per_second: skel_bytes as f64 / d,
            static_bytes: rest_bytes + influence_bytes + skinned_joints * 64,
            max_error: 0.0,
            mean_error: 0.0,
            note: format!(
                "{} joints animated by {} tracks; the source of the motion",
                m.skeleton.joint_count(),
                clip.translations.len() + clip.rotations.len() + clip.scales.len()
            ),
        });
    }
    Ok(ClipStats {
        clip: asset
            .clip_names
            .get(c)
            .cloned()
            .flatten()
            .unwrap_or_else(|| clip.name.clone()),
        duration: clip.duration,
        vertices: v,
        joints: m.skeleton.joint_count(),
        skinned_joints,
        morph_targets: targets,
        translation_keys: tk,
        rotation_keys: rk,
        scale_keys: sk,
        weight_keys: wk,
        bbox_diagonal: baked.bbox_diagonal,
        representations: reps,
    })
}

pub fn run(args: &StatsArgs) -> Result<(), String> {
    let asset = load(&args.file)?;
    let clips: Vec<usize> = match &args.clip {
        Some(name) => vec![clip_index(&asset, name)?],
        None if asset.model.clips.is_empty() => return Err("the file has no animations".into()),
        None => (0..asset.model.clips.len()).collect(),
    };
    let stats = clips
        .iter()
        .map(|&c| clip_stats(&asset, c, args.fps))
        .collect::<Result<Vec<_>, _>>()?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&stats).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    for s in &stats {
        println!(
            "clip '{}': {:.4} s, {} vertices, {} joints ({} in skins), {} morph targets",
            s.clip, s.duration, s.vertices, s.joints, s.skinned_joints, s.morph_targets
        );
        println!(
            "  keys: {} translation, {} rotation, {} scale, {} weight",
            s.translation_keys, s.rotation_keys, s.scale_keys, s.weight_keys
        );
        for r in &s.representations {
            println!(
                "  {:<26} {:>12.0} B/s  static {:>9} B  error max {:.3e} mean {:.3e}  ({})",
                r.name, r.bytes_per_second, r.static_bytes, r.max_error, r.mean_error, r.note
            );
        }
    }
    Ok(())
}
