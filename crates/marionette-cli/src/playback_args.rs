//! Playback options of `marionette sample` / `render`: `--rate`, `--start`, `--loop`,
//! `--blend`, `--sync phase`, `--additive`, `--mask`, parsed into a [`Plan`] and wired onto
//! the core's animator ([`Script`]: a rig, layers and a sequence of cues). `--time` is
//! global time; the clips start at `--start` (before it they hold their start pose), so
//! without options it is the clip-local time clamped to the clip.

use std::sync::Arc;

use crate::load::Asset;
use crate::sample::resolve_clip;
use clap::Args;
use marionette_core::animator::{Cue, LayerSpec, Sequence, SequencePlayer};
use marionette_core::{JointMask, LoopMode, MotionId, Play, Rig, RootMotionSettings};

#[derive(Args, Default)]
pub struct PlaybackArgs {
    /// Playback rate (1 = normal, 2 = twice as fast, negative = reverse).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rate: f64,
    /// Global time at which the clips start, seconds.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub start: f64,
    /// Loop mode: once, repeat or pingpong.
    #[arg(long = "loop", default_value = "once")]
    pub loop_mode: String,
    /// Further clip blended with `--clip`, as CLIP:WEIGHT (repeatable).
    #[arg(long = "blend")]
    pub blend: Vec<String>,
    /// `phase`: run `--clip` and the `--blend` clips as one sync group.
    #[arg(long)]
    pub sync: Option<String>,
    /// Additive clip (relative to its first frame) as CLIP:WEIGHT.
    #[arg(long)]
    pub additive: Option<String>,
    /// Restrict the `--blend` and `--additive` clips to this joint's subtree.
    #[arg(long)]
    pub mask: Option<String>,
    #[command(flatten)]
    pub graph: crate::graph_args::GraphArgs,
}

/// Splits `NAME:WEIGHT`; `what` names the option in errors. Without `:WEIGHT`, `None`.
pub fn split_weight(spec: &str, what: &str) -> Result<(String, Option<f32>), String> {
    match spec.rsplit_once(':') {
        Some((name, w)) => {
            let weight: f32 = w
                .parse()
                .map_err(|_| format!("{what} '{spec}': weight '{w}' is not a number"))?;
            if !weight.is_finite() || weight < 0.0 {
                return Err(format!(
                    "{what} '{spec}': weight {weight} must be finite and >= 0"
                ));
            }
            Ok((name.to_string(), Some(weight)))
        }
        None => Ok((spec.to_string(), None)),
    }
}

/// Resolved playback of one `sample` invocation.
pub struct Plan {
    /// (clip index, weight); the first is `--clip`.
    layers: Vec<(usize, f32)>,
    start: f64,
    rate: f64,
    mode: LoopMode,
    sync: bool,
    /// Additive clip and weight.
    additive: Option<(usize, f32)>,
    mask: Option<JointMask>,
}

/// A character's setup for the animator: the rig, its layers, the cues that start its
/// motions.
pub struct Script {
    pub rig: Arc<Rig>,
    pub layers: Vec<LayerSpec>,
    pub cues: Vec<Cue>,
}

impl Script {
    /// A rig of the asset's model, with root motion extracted at `root` when given.
    pub fn rig(asset: &Asset, root: Option<RootMotionSettings>) -> Result<Rig, String> {
        let mut rig = Rig::new(asset.model.clone()).map_err(|e| e.to_string())?;
        if let Some(settings) = root {
            rig.set_root_motion(settings).map_err(|e| e.to_string())?;
        }
        Ok(rig)
    }

    /// One full-body layer driven by `cues`.
    pub fn base_layer(rig: Rig, cues: Vec<Cue>) -> Script {
        Script {
            rig: Arc::new(rig),
            layers: vec![LayerSpec::base("base")],
            cues,
        }
    }

    /// A cut to `motion` on the base layer at global `at_secs`.
    pub fn cut(at_secs: f64, motion: MotionId, play: Play) -> Cue {
        Cue {
            at_secs,
            layer: 0,
            motion,
            play,
            transition: None,
        }
    }

    /// Clip `clip` played once from time 0 (so a time is the clip-local time, clamped).
    pub fn clip(asset: &Asset, clip: usize) -> Result<Script, String> {
        let rig = Self::rig(asset, None)?;
        let motion = rig.clip(clip).map_err(|e| e.to_string())?;
        Ok(Self::base_layer(
            rig,
            vec![Self::cut(0.0, motion, Play::once())],
        ))
    }

    /// Moves `player` to `secs` and writes its pose into `out`.
    pub fn pose_at(
        player: &mut SequencePlayer,
        secs: f64,
        out: &mut marionette_core::PoseBuffers,
    ) -> Result<(), String> {
        player.seek(secs, |_| {}).map_err(|e| e.to_string())?;
        player
            .animator()
            .write_pose_buffers(out)
            .map_err(|e| e.to_string())
    }

    /// An animator driven through the cues, movable to any time.
    pub fn player(self) -> Result<SequencePlayer, String> {
        let sequence =
            Sequence::new(&self.rig, self.layers.len(), self.cues).map_err(|e| e.to_string())?;
        SequencePlayer::new(self.rig, self.layers, sequence).map_err(|e| e.to_string())
    }
}

impl Plan {
    /// The base clip (`--clip NAME[:WEIGHT]`) and the options.
    pub fn new(asset: &Asset, clip: &str, args: &PlaybackArgs) -> Result<Plan, String> {
        if !args.rate.is_finite() {
            return Err(format!("--rate {} is not a finite number", args.rate));
        }
        if !args.start.is_finite() {
            return Err(format!(
                "--start {} is not a finite number of seconds",
                args.start
            ));
        }
        let mode: LoopMode = args.loop_mode.parse().map_err(|e| format!("--loop: {e}"))?;
        let (base_name, base_weight) = split_weight(clip, "--clip")?;
        // A clip literally named with a colon still resolves.
        let base = resolve_clip(asset, &base_name)
            .or_else(|e| resolve_clip(asset, clip).map_err(|_| e))?;
        let mut layers = vec![(base, 0.0)];
        let mut others = 0.0f32;
        for spec in &args.blend {
            let (name, w) = split_weight(spec, "--blend")?;
            let w = w.ok_or_else(|| format!("--blend '{spec}': expected CLIP:WEIGHT"))?;
            let c = resolve_clip(asset, &name).map_err(|e| format!("--blend: {e}"))?;
            layers.push((c, w));
            others += w;
        }
        layers[0].1 = match base_weight {
            Some(w) => w,
            None if others <= 1.0 => 1.0 - others,
            None => {
                return Err(format!(
                    "--blend weights sum to {others} > 1; give --clip NAME:WEIGHT explicitly"
                ))
            }
        };
        if layers.iter().all(|l| l.1 == 0.0) {
            return Err("all blend weights are 0".into());
        }
        let sync = match args.sync.as_deref() {
            None => false,
            Some("phase") => true,
            Some(other) => return Err(format!("--sync '{other}': expected 'phase'")),
        };
        if sync {
            let clips = &asset.model.clips;
            if let Some(&(c, _)) = layers.iter().find(|&&(c, _)| clips[c].duration <= 0.0) {
                return Err(format!("--sync phase: clip {c} has zero duration"));
            }
        }
        let model = &asset.model;
        let mask = args
            .mask
            .as_deref()
            .map(|j| {
                JointMask::subtree_by_name(&model.skeleton, j)
                    .map_err(|_| format!("--mask: no joint '{j}' in the skeleton"))
            })
            .transpose()?;
        let additive = match args.additive.as_deref() {
            None => None,
            Some(spec) => {
                let (name, w) = split_weight(spec, "--additive")?;
                let c = resolve_clip(asset, &name).map_err(|e| format!("--additive: {e}"))?;
                Some((c, w.unwrap_or(1.0)))
            }
        };
        Ok(Plan {
            layers,
            start: args.start,
            rate: args.rate,
            mode,
            sync,
            additive,
            mask,
        })
    }

    /// The base clip's index.
    pub fn base_clip(&self) -> usize {
        self.layers[0].0
    }

    /// Whether the clips loop (`--loop repeat` or `pingpong`).
    pub fn loops(&self) -> bool {
        self.mode != LoopMode::Once
    }

    /// How the motion plays.
    pub fn play(&self) -> Play {
        Play {
            rate: self.rate,
            loop_mode: self.mode,
            ..Play::once()
        }
    }

    /// Adds the plan's motion (the clip, or the blend of the clips with the mask on the
    /// `--blend` ones) to `rig` as `name`.
    pub fn add_motion(&self, rig: &mut Rig, name: &str) -> Result<MotionId, String> {
        if self.layers.len() == 1 {
            return rig.clip(self.base_clip()).map_err(|e| e.to_string());
        }
        let members: Vec<(usize, f32, Option<JointMask>)> = self
            .layers
            .iter()
            .enumerate()
            .map(|(i, &(c, w))| (c, w, if i == 0 { None } else { self.mask.clone() }))
            .collect();
        rig.add_masked_blend(name, &members, self.sync)
            .map_err(|e| e.to_string())
    }

    /// The setup of a plain `sample`/`render`: a base layer playing the motion from
    /// `--start`, and an additive layer (masked like the blend) for `--additive`.
    pub fn script(
        &self,
        asset: &Asset,
        root: Option<RootMotionSettings>,
    ) -> Result<Script, String> {
        let mut rig = Script::rig(asset, root)?;
        let motion = self.add_motion(&mut rig, "plan")?;
        let mut layers = vec![LayerSpec::base("base")];
        let mut cues = vec![Script::cut(self.start, motion, self.play())];
        if let Some((clip, weight)) = self.additive {
            layers.push(LayerSpec::additive("additive", weight, self.mask.clone()));
            cues.push(Cue {
                at_secs: self.start,
                layer: 1,
                motion: rig.clip(clip).map_err(|e| e.to_string())?,
                play: self.play(),
                transition: None,
            });
        }
        Ok(Script {
            rig: Arc::new(rig),
            layers,
            cues,
        })
    }

    /// Global seconds of one cycle: the base clip's duration (with `--sync phase`, the
    /// group's cycle) over |rate| (a rate of 0 counts as 1), doubled for `pingpong`.
    pub fn cycle_secs(&self, asset: &Asset) -> Result<f64, String> {
        let clips = &asset.model.clips;
        let d = if self.sync {
            let weights: Vec<f32> = self.layers.iter().map(|l| l.1).collect();
            let durations: Vec<f64> = self
                .layers
                .iter()
                .map(|&(c, _)| f64::from(clips[c].duration))
                .collect();
            marionette_core::cycle_secs(&weights, &durations).map_err(|e| e.to_string())?
        } else {
            f64::from(clips[self.base_clip()].duration)
        };
        let rate = match self.rate.abs() {
            r if r > 0.0 => r,
            _ => 1.0,
        };
        let legs = if self.mode == LoopMode::PingPong {
            2.0
        } else {
            1.0
        };
        Ok(d / rate * legs)
    }
}
