//! `marionette sample`: the animated state at clip-local times.

use crate::load::{load, Asset};
use clap::Args;
use glam::Vec3;
use marionette_core::model::DeformScratch;
use marionette_core::{PoseBuffers, SamplingContext};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args)]
pub struct SampleArgs {
    pub file: PathBuf,
    /// Clip name or index; without it the rest pose is sampled.
    #[arg(long)]
    pub clip: Option<String>,
    /// Clip-local time in seconds (repeatable); clamped to the clip.
    #[arg(long = "time", required = true, allow_negative_numbers = true)]
    pub times: Vec<f64>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub playback: crate::playback_args::PlaybackArgs,
    /// A declarative timeline (TOML, see docs/TIMELINE.md) instead of `--clip` and the
    /// playback options; `--time` is then global time since spawn.
    #[arg(long, value_name = "FILE.toml")]
    pub timeline: Option<PathBuf>,
}

#[derive(Serialize)]
pub struct ClipRef {
    pub index: usize,
    pub name: Option<String>,
    pub duration: f32,
}

#[derive(Serialize)]
pub struct NodeOut {
    pub index: usize,
    pub name: Option<String>,
    pub world: [f32; 16],
    pub translation: [f32; 3],
    pub rotation: [f32; 4],
    pub scale: [f32; 3],
}

#[derive(Serialize)]
pub struct MeshOut {
    pub node: usize,
    pub primitive: usize,
    pub positions: Vec<[f32; 3]>,
}

#[derive(Serialize)]
pub struct WeightsOut {
    pub node: usize,
    pub weights: Vec<f32>,
}

#[derive(Serialize)]
pub struct SampleOut {
    pub time: f64,
    pub nodes: Vec<NodeOut>,
    pub meshes: Vec<MeshOut>,
    pub weights: Vec<WeightsOut>,
}

#[derive(Serialize)]
pub struct Output {
    pub clip: Option<ClipRef>,
    pub samples: Vec<SampleOut>,
}

/// Resolves `--clip` to an index, with an error that lists the clips.
pub fn resolve_clip(asset: &Asset, name: &str) -> Result<usize, String> {
    if asset.model.clips.is_empty() {
        return Err("the file has no animations".into());
    }
    asset.model.find_clip(name).ok_or_else(|| {
        let names: Vec<String> = asset
            .model
            .clips
            .iter()
            .enumerate()
            .map(|(i, c)| format!("{i}: {}", c.name))
            .collect();
        format!("no clip '{name}' (clips: {})", names.join(", "))
    })
}

/// Captures the current pose in `buffers` as one JSON sample.
pub fn capture(asset: &Asset, time: f64, buffers: &PoseBuffers) -> Result<SampleOut, String> {
    let model = &asset.model;
    let nodes = asset
        .nodes
        .iter()
        .map(|n| {
            let j = n.joint as usize;
            let t = buffers.local[j];
            NodeOut {
                index: n.index,
                name: n.name.clone(),
                world: buffers.model[j].to_cols_array(),
                translation: t.translation.to_array(),
                rotation: t.rotation.to_array(),
                scale: t.scale.to_array(),
            }
        })
        .collect();
    let mut meshes = Vec::new();
    let mut weights = Vec::new();
    let mut scratch = DeformScratch::default();
    let mut positions: Vec<Vec3> = Vec::new();
    for (i, inst) in model.instances.iter().enumerate() {
        let node = asset.instance_nodes[i];
        for p in 0..model.meshes[inst.mesh].primitives.len() {
            model
                .deform_primitive(i, p, buffers, &mut scratch, &mut positions, None)
                .map_err(|e| format!("node {node} primitive {p}: {e}"))?;
            meshes.push(MeshOut {
                node,
                primitive: p,
                positions: positions.iter().map(|v| v.to_array()).collect(),
            });
        }
        if let Some(slot) = inst.morph_slot {
            let s = &model.morph_slots[slot];
            weights.push(WeightsOut {
                node,
                weights: buffers.weights[s.offset as usize..(s.offset + s.count) as usize].to_vec(),
            });
        }
    }
    Ok(SampleOut {
        time,
        nodes,
        meshes,
        weights,
    })
}

pub fn run(args: &SampleArgs) -> Result<(), String> {
    if let Some(timeline) = &args.timeline {
        return crate::timeline::run(args, timeline);
    }
    let asset = load(&args.file)?;
    if let Some(t) = args.times.iter().find(|t| !t.is_finite()) {
        return Err(format!("--time {t} is not a finite number of seconds"));
    }
    let model = &asset.model;
    let plan = match &args.clip {
        Some(spec) => Some(crate::playback_args::Plan::new(
            &asset,
            spec,
            &args.playback,
        )?),
        None => None,
    };
    let clip = plan.as_ref().map(|p| p.base_clip());
    let mut buffers = model.pose_buffers();
    let mut context = clip
        .map(|c| SamplingContext::new(&model.clips[c]))
        .unwrap_or_default();
    let mut samples = Vec::with_capacity(args.times.len());
    for &time in &args.times {
        match (&plan, clip) {
            // `--time` is global time since spawn; without playback options this is the
            // clip-local time clamped to the clip.
            (Some(plan), _) => plan.evaluate(&asset, time, &mut buffers)?,
            (None, Some(c)) => {
                let duration = model.clips[c].duration;
                let local = (time as f32).clamp(0.0, duration);
                model
                    .evaluate_clip(c, &mut context, local, &mut buffers)
                    .map_err(|e| e.to_string())?;
            }
            (None, None) => {
                model
                    .reset_to_rest(&mut buffers)
                    .map_err(|e| e.to_string())?;
                model.finish_pose(&mut buffers).map_err(|e| e.to_string())?;
            }
        }
        samples.push(capture(&asset, time, &buffers)?);
    }
    let out = Output {
        clip: clip.map(|c| ClipRef {
            index: c,
            name: asset.clip_names[c].clone(),
            duration: model.clips[c].duration,
        }),
        samples,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
    } else {
        print_text(&out);
    }
    Ok(())
}

fn print_text(out: &Output) {
    if let Some(c) = &out.clip {
        println!(
            "clip {}: {} ({:.4} s)",
            c.index,
            c.name.as_deref().unwrap_or("(unnamed)"),
            c.duration
        );
    } else {
        println!("rest pose");
    }
    print_samples(&out.samples);
}

/// The text form of the samples (shared with `--timeline`).
pub fn print_samples(samples: &[SampleOut]) {
    for s in samples {
        println!("t = {} s", s.time);
        for n in &s.nodes {
            let w = &n.world;
            println!(
                "  node {:>3} {:<24} world pos ({:>9.4}, {:>9.4}, {:>9.4})  rot ({:.4}, {:.4}, {:.4}, {:.4})",
                n.index,
                n.name.as_deref().unwrap_or(""),
                w[12],
                w[13],
                w[14],
                n.rotation[0],
                n.rotation[1],
                n.rotation[2],
                n.rotation[3]
            );
        }
        for m in &s.meshes {
            println!(
                "  mesh node {} primitive {}: {} vertices",
                m.node,
                m.primitive,
                m.positions.len()
            );
        }
        for w in &s.weights {
            println!("  weights node {}: {:?}", w.node, w.weights);
        }
    }
}
