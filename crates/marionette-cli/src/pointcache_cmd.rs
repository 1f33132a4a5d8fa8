//! `marionette info` / `sample` on point caches (`.mdd`, `.pc2`).

use crate::sprite_cmd::SampleAll;
use marionette_core::glam::Vec3;
use marionette_core::vertex_cache::VertexCache;
use serde::Serialize;
use std::path::Path;

fn load(path: &Path, fps: f32) -> Result<(VertexCache, Vec<String>), String> {
    marionette_pointcache::load_any(path, fps).map_err(|e| format!("{}: {e}", path.display()))
}

#[derive(Serialize)]
struct ClipRef {
    index: usize,
    name: Option<String>,
    duration: f32,
}

#[derive(Serialize)]
struct MeshOut {
    node: usize,
    primitive: usize,
    positions: Vec<[f32; 3]>,
}

/// Same shape as the glTF samples (`nodes` and `weights` empty).
#[derive(Serialize)]
struct SampleOut {
    time: f64,
    nodes: Vec<()>,
    meshes: Vec<MeshOut>,
    weights: Vec<()>,
}

#[derive(Serialize)]
struct Output {
    clip: Option<ClipRef>,
    samples: Vec<SampleOut>,
}

pub fn sample(args: &SampleAll) -> Result<(), String> {
    let base = &args.base;
    let (cache, warnings) = load(&base.file, args.fps)?;
    let pb = crate::sprite_cmd::playback(
        &base.playback,
        f64::from(cache.duration_secs()),
        "point caches",
    )?;
    let mut positions = vec![Vec3::ZERO; cache.vertex_count()];
    let mut samples = Vec::with_capacity(base.times.len());
    for &time in &base.times {
        if !time.is_finite() {
            return Err(format!("--time {time} is not a finite number of seconds"));
        }
        cache
            .sample(&pb, time, &mut positions)
            .map_err(|e| e.to_string())?;
        samples.push(SampleOut {
            time,
            nodes: Vec::new(),
            meshes: vec![MeshOut {
                node: 0,
                primitive: 0,
                positions: positions.iter().map(|p| p.to_array()).collect(),
            }],
            weights: Vec::new(),
        });
    }
    let out = Output {
        clip: Some(ClipRef {
            index: 0,
            name: base
                .file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned()),
            duration: cache.duration_secs(),
        }),
        samples,
    };
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if base.json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "point cache {} ({:.4} s, {} vertices)",
            base.file.display(),
            cache.duration_secs(),
            cache.vertex_count()
        );
        for s in &out.samples {
            let p = &s.meshes[0].positions;
            let (lo, hi) = p.iter().fold(
                ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
                |(lo, hi), v| {
                    (
                        [lo[0].min(v[0]), lo[1].min(v[1]), lo[2].min(v[2])],
                        [hi[0].max(v[0]), hi[1].max(v[1]), hi[2].max(v[2])],
                    )
                },
            );
            println!(
                "  t = {} s: {} positions, bounds {:?} .. {:?}",
                s.time,
                p.len(),
                lo,
                hi
            );
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct Info {
    format: &'static str,
    vertices: usize,
    frames: usize,
    duration: f32,
    first_time: f32,
    /// Frames per second when evenly spaced.
    frame_rate_hz: Option<f32>,
    bytes_per_second: Option<f64>,
    warnings: Vec<String>,
}

pub fn info(path: &Path, json: bool) -> Result<(), String> {
    let fps = 24.0;
    let (cache, mut warnings) = load(path, fps)?;
    let pc2 = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("pc2"));
    if pc2 {
        warnings.push(format!(
            "PC2 stores frame numbers; seconds assume {fps} frames per second (sample --fps to change)"
        ));
    }
    let d = cache.duration_secs();
    let i = Info {
        format: if pc2 {
            "PC2 point cache"
        } else {
            "MDD point cache"
        },
        vertices: cache.vertex_count(),
        frames: cache.frame_count(),
        duration: d,
        first_time: cache.first_time_secs(),
        frame_rate_hz: cache.uniform_step_secs().map(|s| 1.0 / s),
        bytes_per_second: (d > 0.0).then(|| cache.position_bytes() as f64 / f64::from(d)),
        warnings,
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&i).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!("{} ({})", path.display(), i.format);
    println!(
        "  vertices: {}   frames: {}   duration: {:.4} s (first frame at {} s){}",
        i.vertices,
        i.frames,
        i.duration,
        i.first_time,
        i.frame_rate_hz
            .map(|r| format!("   {r:.3} Hz"))
            .unwrap_or_default()
    );
    if let Some(b) = i.bytes_per_second {
        println!("  {:.0} bytes per second of animation", b);
    }
    for w in &i.warnings {
        println!("  warning: {w}");
    }
    Ok(())
}
