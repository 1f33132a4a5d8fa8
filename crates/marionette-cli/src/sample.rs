//! `marionette sample`: the animated state at given times, through the core animator.

use crate::load::{load, Asset};
use clap::Args;
use glam::{DQuat, DVec3, Vec3};
use marionette_core::animator::{RootMotionAccum, SequencePlayer};
use marionette_core::model::DeformScratch;
use marionette_core::{PoseBuffers, RootMotionSettings};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args)]
pub struct SampleArgs {
    pub file: PathBuf,
    /// Clip name or index; without it the rest pose is sampled.
    #[arg(long)]
    pub clip: Option<String>,
    /// Time in seconds (repeatable): global time since the character spawned, with the
    /// clip starting at `--start` (default 0), so without playback options it is the
    /// clip-local time, clamped to the clip.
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
    /// Extract root motion (horizontal translation + yaw) of this joint: each sample adds
    /// `root_motion` (since the previous sample and since the first, in the character's
    /// space) and the nodes show the pose with that motion removed. Times must not
    /// decrease.
    #[arg(long, value_name = "JOINT")]
    pub root_motion: Option<String>,
    /// IK applied to each sample after the clip (repeatable, in order; see docs/IK.md):
    /// `two-bone:START,MID,END@X,Y,Z[,pole=X,Y,Z]`, `aim:JOINT@X,Y,Z[,forward=..][,up=..]`,
    /// `fabrik:J1,..,JN@X,Y,Z`, `ccd:...`; targets in model space, joints by name or #index.
    #[arg(long = "ik", value_name = "SPEC", allow_hyphen_values = true)]
    pub ik: Vec<String>,
}

/// Root motion of one sample, in the character's space.
#[derive(Serialize)]
pub struct RootMotionOut {
    pub delta_translation: [f64; 3],
    pub delta_rotation: [f64; 4],
    pub accumulated_translation: [f64; 3],
    pub accumulated_rotation: [f64; 4],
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub root_motion: Option<RootMotionOut>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ik: Vec<crate::ik_spec::IkOut>,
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
    // JSON has no number for inf or NaN: refuse rather than print `null`.
    if let Some(j) = buffers.model.iter().position(|m| !m.is_finite()) {
        return Err(format!(
            "at {time} s the pose of joint {j} is not finite (the clip's values overflow)"
        ));
    }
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
            if let Some(v) = positions.iter().position(|v| !v.is_finite()) {
                return Err(format!(
                    "at {time} s node {node} primitive {p} vertex {v} is not finite"
                ));
            }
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
        root_motion: None,
        ik: Vec::new(),
    })
}

/// `--root-motion JOINT` as settings.
pub fn root_motion_settings(
    asset: &Asset,
    args: &SampleArgs,
) -> Result<Option<RootMotionSettings>, String> {
    let Some(name) = &args.root_motion else {
        return Ok(None);
    };
    let joint = asset
        .model
        .skeleton
        .find_by_name(name)
        .or_else(|| {
            name.strip_prefix('#')
                .and_then(|i| i.parse::<u32>().ok())
                .filter(|&i| (i as usize) < asset.model.skeleton.joint_count())
        })
        .ok_or_else(|| format!("--root-motion: no joint '{name}' in the skeleton"))?;
    if args.times.windows(2).any(|w| w[1] < w[0]) {
        return Err("--root-motion: --time values must not decrease".into());
    }
    Ok(Some(RootMotionSettings::new(joint)))
}

/// Moves `player` to each `--time` and captures the pose (and root motion).
pub fn sample_player(
    asset: &Asset,
    mut player: SequencePlayer,
    args: &SampleArgs,
) -> Result<Vec<SampleOut>, String> {
    if let Some(t) = args.times.iter().find(|t| !t.is_finite()) {
        return Err(format!("--time {t} is not a finite number of seconds"));
    }
    let mut buffers = asset.model.pose_buffers();
    let mut ik = crate::ik_spec::IkSpecs::parse(&asset.model, &args.ik)?;
    let mut samples = Vec::with_capacity(args.times.len());
    let mut previous: Option<RootMotionAccum> = None;
    for &time in &args.times {
        player.seek(time, |_| {}).map_err(|e| e.to_string())?;
        if previous.is_none() {
            player.animator_mut().reset_root_motion();
        }
        let animator = player.animator();
        animator
            .write_pose_buffers(&mut buffers)
            .map_err(|e| e.to_string())?;
        let ik_out = match ik.as_mut() {
            Some(ik) => ik.apply(&asset.model, &mut buffers)?,
            None => Vec::new(),
        };
        let mut sample = capture(asset, time, &buffers)?;
        sample.ik = ik_out;
        if args.root_motion.is_some() {
            let total = animator.root_motion_total();
            let prev = previous.unwrap_or(total);
            let inv = prev.rotation.conjugate();
            let delta_rotation: DQuat = (inv * total.rotation).normalize();
            let delta_translation: DVec3 = inv * (total.translation - prev.translation);
            sample.root_motion = Some(RootMotionOut {
                delta_translation: delta_translation.to_array(),
                delta_rotation: delta_rotation.to_array(),
                accumulated_translation: total.translation.to_array(),
                accumulated_rotation: total.rotation.to_array(),
            });
            previous = Some(total);
        } else {
            previous = Some(RootMotionAccum::default());
        }
        samples.push(sample);
    }
    Ok(samples)
}

pub fn run(args: &SampleArgs) -> Result<(), String> {
    if let Some(timeline) = &args.timeline {
        return crate::timeline::run(args, timeline);
    }
    let asset = load(&args.file)?;
    let root = root_motion_settings(&asset, args)?;
    let plan = match &args.clip {
        Some(spec) => Some(crate::playback_args::Plan::new(
            &asset,
            spec,
            &args.playback,
        )?),
        None => None,
    };
    let clip = plan.as_ref().map(|p| p.base_clip());
    let script = match &plan {
        Some(plan) => plan.script(&asset, root)?,
        // The rest pose: an animator that plays nothing.
        None => crate::playback_args::Script::base_layer(
            crate::playback_args::Script::rig(&asset, root)?,
            Vec::new(),
        ),
    };
    let samples = sample_player(&asset, script.player()?, args)?;
    let model = &asset.model;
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
        for ik in &s.ik {
            println!(
                "  ik {}: {}, error {:.3e}",
                ik.spec,
                if ik.reached { "reached" } else { "not reached" },
                ik.error
            );
        }
    }
}
