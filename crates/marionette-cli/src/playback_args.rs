//! Playback options of `marionette sample`: `--rate`, `--start`, `--loop`, `--blend`,
//! `--sync phase`, `--additive`, `--mask`. With them `--time` is global time since the
//! character spawned; with none of them it is clip-local time clamped to the clip, as before.

use crate::load::Asset;
use crate::sample::resolve_clip;
use clap::Args;
use marionette_core::{
    difference_clip, AdditiveLayer, BlendJob, BlendLayer, Clip, JointAccum, JointMask, LoopMode,
    Playback, PoseBuffers, SamplingContext, SamplingJob, Transform, DEFAULT_BLEND_THRESHOLD,
};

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
    /// (clip index, weight).
    layers: Vec<(usize, f32)>,
    playback: PlaybackSpec,
    sync: bool,
    additive: Option<(Clip, f32)>,
    mask: Option<JointMask>,
}

struct PlaybackSpec {
    start: f64,
    rate: f64,
    mode: LoopMode,
}

impl PlaybackSpec {
    fn playback(&self, duration: f64) -> Result<Playback, String> {
        Playback::new(duration, self.start, self.rate, self.mode, None).map_err(|e| e.to_string())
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
                let reference = sample(model, &model.clips[c], 0.0, None)?;
                let diff = difference_clip(&model.clips[c], &reference)
                    .map_err(|e| format!("--additive: {e}"))?;
                Some((diff, w.unwrap_or(1.0)))
            }
        };
        Ok(Plan {
            layers,
            playback: PlaybackSpec {
                start: args.start,
                rate: args.rate,
                mode,
            },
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
        self.playback.mode != LoopMode::Once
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
        let rate = match self.playback.rate.abs() {
            r if r > 0.0 => r,
            _ => 1.0,
        };
        let legs = if self.playback.mode == LoopMode::PingPong {
            2.0
        } else {
            1.0
        };
        Ok(d / rate * legs)
    }

    /// Evaluates the pose at global time `time` into `buffers` (model matrices included).
    pub fn evaluate(
        &self,
        asset: &Asset,
        time: f64,
        buffers: &mut PoseBuffers,
    ) -> Result<(), String> {
        if !time.is_finite() {
            return Err(format!("--time {time} is not a finite number of seconds"));
        }
        let model = &asset.model;
        let durations: Vec<f64> = self
            .layers
            .iter()
            .map(|&(c, _)| f64::from(model.clips[c].duration))
            .collect();
        let weights: Vec<f32> = self.layers.iter().map(|l| l.1).collect();
        let local_times: Vec<f64> = if self.sync {
            let cycle =
                marionette_core::cycle_secs(&weights, &durations).map_err(|e| e.to_string())?;
            let u = self
                .playback
                .playback(cycle)?
                .ratio(time)
                .map_err(|e| e.to_string())?;
            durations.iter().map(|d| u * d).collect()
        } else {
            durations
                .iter()
                .map(|&d| {
                    self.playback
                        .playback(d)?
                        .local_secs(time)
                        .map_err(|e| e.to_string())
                })
                .collect::<Result<_, _>>()?
        };
        model.reset_to_rest(buffers).map_err(|e| e.to_string())?;
        // The base clip also drives the morph weights.
        let (base, _) = self.layers[0];
        let mut context = SamplingContext::new(&model.clips[base]);
        SamplingJob {
            clip: &model.clips[base],
            context: &mut context,
            time: local_times[0] as f32,
            local: &mut buffers.local,
            weights: &mut buffers.weights,
            weight_offsets: model.weight_offsets(),
        }
        .run()
        .map_err(|e| e.to_string())?;
        let mut poses = Vec::with_capacity(self.layers.len());
        for (i, &(c, _)) in self.layers.iter().enumerate().skip(1) {
            poses.push(sample(model, &model.clips[c], local_times[i], None)?);
        }
        let base_pose = buffers.local.clone();
        let mut layers = vec![BlendLayer {
            local: &base_pose,
            weight: self.layers[0].1,
            mask: None,
        }];
        for (pose, &(_, w)) in poses.iter().zip(&self.layers[1..]) {
            layers.push(BlendLayer {
                local: pose,
                weight: w,
                mask: self.mask.as_ref(),
            });
        }
        let delta = match &self.additive {
            Some((clip, _)) => {
                let d = f64::from(clip.duration);
                let t = self
                    .playback
                    .playback(d)?
                    .local_secs(time)
                    .map_err(|e| e.to_string())?;
                let identity = vec![Transform::IDENTITY; model.skeleton.joint_count()];
                Some(sample(model, clip, t, Some(&identity))?)
            }
            None => None,
        };
        let additive: Vec<AdditiveLayer<'_>> = match (&self.additive, &delta) {
            (Some((_, w)), Some(d)) => vec![AdditiveLayer {
                delta: d,
                weight: *w,
                mask: self.mask.as_ref(),
            }],
            _ => vec![],
        };
        let n = model.skeleton.joint_count();
        let mut scratch = vec![JointAccum::default(); n];
        BlendJob {
            layers: &layers,
            additive: &additive,
            rest: model.rest_local(),
            threshold: DEFAULT_BLEND_THRESHOLD,
            scratch: &mut scratch,
            output: &mut buffers.local,
        }
        .run()
        .map_err(|e| e.to_string())?;
        model.finish_pose(buffers).map_err(|e| e.to_string())
    }
}

/// Samples `clip` at local `time` over `base` (the rest pose when `None`).
fn sample(
    model: &marionette_core::Model,
    clip: &Clip,
    time: f64,
    base: Option<&[Transform]>,
) -> Result<Vec<Transform>, String> {
    let mut local = base.unwrap_or(model.rest_local()).to_vec();
    let mut weights = model.rest_weights().to_vec();
    SamplingJob {
        clip,
        context: &mut SamplingContext::new(clip),
        time: time as f32,
        local: &mut local,
        weights: &mut weights,
        weight_offsets: model.weight_offsets(),
    }
    .run()
    .map_err(|e| e.to_string())?;
    Ok(local)
}
