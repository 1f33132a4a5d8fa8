//! `marionette info`.

use crate::load::{load, Asset};
use marionette_core::Interpolation;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
struct Info {
    format: &'static str,
    scenes: usize,
    nodes: usize,
    joints: usize,
    skins: Vec<SkinInfo>,
    meshes: Vec<MeshInfo>,
    clips: Vec<ClipInfo>,
    warnings: Vec<String>,
    /// `.mcc` files: how the clip was compressed.
    #[serde(skip_serializing_if = "Option::is_none")]
    compressed: Option<CompressedInfo>,
}

#[derive(Serialize)]
struct CompressedInfo {
    source_format: String,
    file_bytes: usize,
    container_version: u16,
    shell_cm: f32,
    error_bound_cm: f32,
    units_per_cm: f32,
    clips: Vec<CompressedClipInfo>,
}

#[derive(Serialize)]
struct CompressedClipInfo {
    index: usize,
    name: String,
    compressed_bytes: usize,
    raw_bytes: u64,
    /// Raw (ACL's count) over compressed bytes.
    ratio: f64,
    /// The source's own key bytes, where the file records them.
    source_key_bytes: Option<u64>,
    /// Source key bytes over compressed bytes.
    ratio_vs_source: Option<f64>,
    samples: u32,
    sample_rate_hz: f32,
    tracks: usize,
    weight_tracks: usize,
    max_error_cm: f32,
    p99_error_cm: f32,
}

fn compressed_info(path: &Path) -> Result<Option<CompressedInfo>, String> {
    let is_mcc = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mcc"));
    if !is_mcc {
        return Ok(None);
    }
    let (mcc, container_version) = crate::load::read_mcc_with_version(path)?;
    let i = &mcc.info;
    let clips = mcc
        .clips
        .iter()
        .enumerate()
        .map(|(index, e)| {
            let c = &e.clip;
            let bytes = c.size_bytes().max(1) as f64;
            CompressedClipInfo {
                index,
                name: e.name.clone(),
                compressed_bytes: c.size_bytes(),
                raw_bytes: e.raw_bytes,
                ratio: e.raw_bytes as f64 / bytes,
                source_key_bytes: e.source_key_bytes,
                ratio_vs_source: e.source_key_bytes.map(|k| k as f64 / bytes),
                samples: c.sample_count(),
                sample_rate_hz: c.sample_rate_hz(),
                tracks: c.tracks().len(),
                weight_tracks: c.weight_tracks().len(),
                max_error_cm: e.max_error_cm,
                p99_error_cm: e.p99_error_cm,
            }
        })
        .collect();
    Ok(Some(CompressedInfo {
        source_format: i.source_format.clone(),
        file_bytes: mcc.file_bytes(),
        container_version,
        shell_cm: i.shell_distance_cm,
        error_bound_cm: i.error_threshold_cm,
        units_per_cm: i.units_per_cm,
        clips,
    }))
}

#[derive(Serialize)]
struct SkinInfo {
    index: usize,
    name: String,
    joints: usize,
}

#[derive(Serialize)]
struct MeshInfo {
    index: usize,
    name: Option<String>,
    primitives: usize,
    vertices: usize,
    morph_targets: usize,
    influences_per_vertex: usize,
}

#[derive(Serialize)]
struct ClipInfo {
    index: usize,
    name: Option<String>,
    duration: f32,
    channels: usize,
    interpolations: Vec<&'static str>,
    frame_rate_hz: Option<f32>,
    /// Frame intervals, where the keys sit on a frame grid.
    frames: Option<u32>,
    /// Stored samples: frames + 1, or frames for a looping clip.
    samples: Option<u32>,
    /// First and last poses agree.
    looping: bool,
}

fn collect(asset: &Asset) -> Info {
    let m = &asset.model;
    Info {
        format: asset.format,
        scenes: asset.scene_count,
        nodes: asset.node_count,
        joints: m.skeleton.joint_count(),
        skins: m
            .skins
            .iter()
            .enumerate()
            .map(|(index, s)| SkinInfo {
                index,
                name: s.name.clone(),
                joints: s.joints.len(),
            })
            .collect(),
        meshes: m
            .meshes
            .iter()
            .enumerate()
            .map(|(index, mesh)| MeshInfo {
                index,
                name: asset.mesh_names.get(index).cloned().flatten(),
                primitives: mesh.primitives.len(),
                vertices: mesh.primitives.iter().map(|p| p.positions.len()).sum(),
                morph_targets: mesh.morph_target_count(),
                influences_per_vertex: mesh
                    .primitives
                    .iter()
                    .filter_map(|p| p.influences.as_ref().map(|i| i.per_vertex))
                    .max()
                    .unwrap_or(0),
            })
            .collect(),
        clips: m
            .clips
            .iter()
            .enumerate()
            .map(|(index, c)| {
                let mut interpolations = Vec::new();
                for i in [
                    Interpolation::Step,
                    Interpolation::Linear,
                    Interpolation::CubicSpline,
                ] {
                    if c.all_interpolations().any(|x| x == i) {
                        interpolations.push(i.as_str());
                    }
                }
                ClipInfo {
                    index,
                    name: asset.clip_names.get(index).cloned().flatten(),
                    duration: c.duration,
                    channels: asset
                        .clip_channels
                        .get(index)
                        .copied()
                        .unwrap_or(c.track_count()),
                    interpolations,
                    frame_rate_hz: c.frame_rate_hz,
                    frames: c.frame_timing().map(|f| f.frame_count()),
                    samples: c.frame_timing().map(|f| f.sample_count()),
                    looping: c.looks_looping(),
                }
            })
            .collect(),
        warnings: asset.warnings.clone(),
        compressed: None,
    }
}

pub fn run(path: &Path, json: bool) -> Result<(), String> {
    let asset = load(path)?;
    let mut info = collect(&asset);
    info.compressed = compressed_info(path)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&info).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!("{} ({})", path.display(), info.format);
    println!(
        "  scenes: {}   nodes: {}   joints: {}",
        info.scenes, info.nodes, info.joints
    );
    for s in &info.skins {
        println!("  skin {}: '{}', {} joints", s.index, s.name, s.joints);
    }
    for m in &info.meshes {
        println!(
            "  mesh {}: {}, {} primitive(s), {} vertices, {} morph targets, {} influences/vertex",
            m.index,
            m.name.as_deref().unwrap_or("(unnamed)"),
            m.primitives,
            m.vertices,
            m.morph_targets,
            m.influences_per_vertex
        );
    }
    for c in &info.clips {
        let rate = match (c.frame_rate_hz, c.frames, c.samples) {
            (Some(r), Some(f), Some(s)) => format!(", {r} Hz keys: {f} frames, {s} samples"),
            _ => String::new(),
        };
        let rate = if c.looping {
            format!("{rate}, loops")
        } else {
            rate
        };
        println!(
            "  clip {}: {}, {:.4} s, {} channels, {}{rate}",
            c.index,
            c.name.as_deref().unwrap_or("(unnamed)"),
            c.duration,
            c.channels,
            c.interpolations.join("/")
        );
    }
    if let Some(c) = &info.compressed {
        println!(
            "  compressed from {}: {} clips in {} B (container version {}); error bound {} cm (shell {} cm, {} units/cm)",
            c.source_format,
            c.clips.len(),
            c.file_bytes,
            c.container_version,
            c.error_bound_cm,
            c.shell_cm,
            c.units_per_cm
        );
        for k in &c.clips {
            let source = match (k.source_key_bytes, k.ratio_vs_source) {
                (Some(b), Some(r)) => format!(", source keys {b} B ({r:.2} : 1)"),
                _ => String::new(),
            };
            println!(
                "  compressed clip {}: {} B, raw {} B (ratio {:.2} : 1){source}, {} samples at {} Hz, {} tracks, measured max {:.5} cm, p99 {:.5} cm",
                k.index,
                k.compressed_bytes,
                k.raw_bytes,
                k.ratio,
                k.samples,
                k.sample_rate_hz,
                k.tracks + k.weight_tracks,
                k.max_error_cm,
                k.p99_error_cm
            );
        }
    }
    for w in &info.warnings {
        println!("  warning: {w}");
    }
    Ok(())
}
