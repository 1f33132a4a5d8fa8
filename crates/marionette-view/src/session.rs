//! One connection's animator: the page configures what plays (a clip, its rate and loop
//! mode, a second clip blended in or cross-faded to, root motion) and asks for the pose at
//! global times; every pose is marionette's animator moved there
//! ([`SequencePlayer::seek`]), exactly as `marionette sample` and `render` drive it.
//!
//! Messages from the page are JSON text ([`Request`]); replies are JSON text
//! ([`Reply`]) or, for a pose, one binary frame ([`encode_pose`]). A malformed message gets
//! an error reply and changes nothing.

use crate::asset::ViewAsset;
use crate::graph::{GraphPlay, ParamChange, StateInfo};
use marionette_core::animator::{Cue, LayerSpec, Sequence, SequencePlayer, SyncMode, Transition};
use marionette_core::compress::ErrorEvaluator;
use marionette_core::{LoopMode, Play, Rig, RootMotionSettings};
use marionette_render::{pose_bounds, Aabb, Camera};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Magic number that starts every pose frame (`MVP1`, little-endian).
pub const POSE_MAGIC: u32 = u32::from_le_bytes(*b"MVP1");
/// Bytes before the arrays of a pose frame.
pub const POSE_HEADER_BYTES: usize = 72;
/// Longest text message accepted, bytes.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;
/// Largest |time| a pose may be asked for, seconds.
pub const MAX_TIME_SECS: f64 = 1e6;

/// A second clip blended with the first (`sample --blend CLIP:WEIGHT [--sync phase]`).
#[derive(Deserialize, Clone, Debug, PartialEq)]
pub struct BlendRequest {
    /// Clip index.
    pub clip: usize,
    /// Its weight in `[0, 1]`; the first clip gets `1 − weight`.
    pub weight: f32,
    /// Run both clips as one phase-synced group.
    #[serde(default)]
    pub sync: bool,
}

/// A cross-fade to a second clip at a global time.
#[derive(Deserialize, Clone, Debug, PartialEq)]
pub struct FadeRequest {
    /// Clip index.
    pub clip: usize,
    /// Global time the fade starts, seconds.
    pub at_secs: f64,
    /// Fade length, seconds.
    pub secs: f64,
    /// Start the target at the source's phase.
    #[serde(default)]
    pub sync: bool,
}

/// What plays.
#[derive(Deserialize, Clone, Debug, PartialEq)]
pub struct Config {
    /// Clip index.
    pub clip: usize,
    /// Playback rate (negative: reverse).
    #[serde(default = "one")]
    pub rate: f64,
    /// `once`, `repeat` or `pingpong`.
    #[serde(default = "repeat", rename = "loop")]
    pub loop_mode: String,
    /// A second clip blended in.
    #[serde(default)]
    pub blend: Option<BlendRequest>,
    /// A cross-fade to a second clip.
    #[serde(default)]
    pub fade: Option<FadeRequest>,
    /// Extract root motion of this joint (index).
    #[serde(default)]
    pub root_motion: Option<u32>,
}

fn one() -> f64 {
    1.0
}
fn repeat() -> String {
    "repeat".into()
}

/// A message from the page.
#[derive(Deserialize, Debug)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum Request {
    /// Sets what plays (rebuilds the animator).
    Configure(Config),
    /// The pose at global time `t` (seconds).
    Pose {
        /// Global seconds.
        t: f64,
    },
    /// With `--graph`: sets parameter `name` at global time `t` (a float's number, a
    /// bool's `true`/`false`, `true` to fire a trigger); inputs after `t` are dropped.
    Param {
        /// The parameter.
        name: String,
        /// Its value.
        value: serde_json::Value,
        /// Global seconds the change is made at.
        t: f64,
    },
    /// A camera framing the current pose from `yaw_deg`/`pitch_deg`, as `render` frames.
    Frame {
        /// Degrees about +Y.
        yaw_deg: f32,
        /// Degrees above the horizon.
        pitch_deg: f32,
    },
}

/// An event fired between two poses the page asked for.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct FiredEvent {
    /// Event name.
    pub name: String,
    /// Clip-local time, seconds.
    pub local_time: f64,
    /// Global time, seconds.
    pub global_time: f64,
    /// The clip's pass it fired on.
    pub pass: u64,
}

/// A text reply.
#[derive(Serialize, Debug)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Reply {
    /// The configuration took effect.
    Configured {
        /// Global seconds of one cycle (the base clip, or the synced group, over |rate|;
        /// twice that for ping-pong).
        cycle_secs: f64,
    },
    /// Events crossed on the way to the pose that follows.
    Events {
        /// In firing order.
        events: Vec<FiredEvent>,
    },
    /// What a sprite sheet shows at the time asked for (instead of a pose frame).
    Sprite {
        /// Global seconds.
        t: f64,
        /// Clip-local seconds.
        local_secs: f64,
        /// Sheet frame index (file order).
        frame: usize,
        /// Step in the tag's play sequence.
        step: usize,
        /// Atlas rectangle `[x, y, w, h]`, pixels.
        rect: [u32; 4],
    },
    /// A camera for the current pose.
    Framing {
        /// The point looked at.
        target: [f32; 3],
        /// Eye to target.
        distance: f32,
        /// Smallest corner of the pose's bounds (the grid lies at its height).
        min: [f32; 3],
        /// Largest corner of the pose's bounds.
        max: [f32; 3],
    },
    /// With `--graph`, before each pose frame: each layer's state and the parameters.
    Graph {
        /// One per layer, bottom first.
        states: Vec<StateInfo>,
        /// Every parameter's value, in the graph's order.
        values: Vec<f32>,
    },
    /// A parameter change was recorded.
    Recorded {
        /// The inputs played so far as an inputs file (`sample --graph … --inputs` it).
        inputs_toml: String,
    },
    /// The request was refused (nothing changed).
    Error {
        /// One line.
        message: String,
    },
}

/// The animator of one connection.
pub struct Session {
    asset: Arc<ViewAsset>,
    player: Option<SequencePlayer>,
    /// A sprite sheet's clip and playback.
    sprite: Option<(
        marionette_core::sprite::SpriteClip,
        marionette_core::Playback,
    )>,
    /// A point cache's playback and the positions last sampled.
    point_cache: Option<(marionette_core::Playback, Vec<glam::Vec3>)>,
    /// The compressed clip's animator, while the compared clip plays alone.
    compare_player: Option<SequencePlayer>,
    compare_errors_cm: Vec<f32>,
    /// The graph's run, with `--graph`.
    graph: Option<GraphPlay>,
    clip_duration: f64,
    pose: marionette_core::PoseBuffers,
    out: Vec<u8>,
}

impl Session {
    /// A session on `asset`, showing the rest pose until configured.
    #[must_use]
    pub fn new(asset: Arc<ViewAsset>) -> Session {
        let pose = asset.model.pose_buffers();
        Session {
            asset,
            player: None,
            sprite: None,
            point_cache: None,
            compare_player: None,
            compare_errors_cm: Vec::new(),
            graph: None,
            clip_duration: 0.0,
            pose,
            out: Vec::new(),
        }
    }

    /// Handles one text message: replies (in order) and, for a pose, the binary frame.
    pub fn handle(&mut self, text: &str) -> (Vec<Reply>, Option<&[u8]>) {
        if text.len() > MAX_MESSAGE_BYTES {
            return (
                vec![error(format!(
                    "message of {} bytes (at most {MAX_MESSAGE_BYTES})",
                    text.len()
                ))],
                None,
            );
        }
        let request: Request = match serde_json::from_str(text) {
            Ok(r) => r,
            Err(e) => return (vec![error(format!("malformed request: {e}"))], None),
        };
        match request {
            Request::Configure(config) => match self.configure(&config) {
                Ok(cycle_secs) => (vec![Reply::Configured { cycle_secs }], None),
                Err(message) => (vec![Reply::Error { message }], None),
            },
            Request::Pose { t } => {
                if !(t.is_finite() && t.abs() <= MAX_TIME_SECS) {
                    return (
                        vec![error(format!(
                            "time {t} must be finite and within ±{MAX_TIME_SECS} s"
                        ))],
                        None,
                    );
                }
                if let (Some((playback, positions)), Some(cache)) =
                    (&mut self.point_cache, &self.asset.point_cache)
                {
                    let local = match playback.local_secs(t) {
                        Ok(l) => l,
                        Err(e) => return (vec![error(e.to_string())], None),
                    };
                    if let Err(e) = cache.sample_local(local, positions) {
                        return (vec![error(e.to_string())], None);
                    }
                    encode_points(&mut self.out, t, local, positions);
                    return (Vec::new(), Some(&self.out));
                }
                if let Some((clip, playback)) = &self.sprite {
                    return match clip.sample(playback, t) {
                        Ok(s) => (
                            vec![Reply::Sprite {
                                t,
                                local_secs: s.local_secs,
                                frame: s.frame,
                                step: s.step,
                                rect: s.rect.to_array(),
                            }],
                            None,
                        ),
                        Err(e) => (vec![error(e.to_string())], None),
                    };
                }
                if self.graph.is_some() {
                    return match self.graph_pose_at(t) {
                        Ok(reply) => (vec![reply], Some(&self.out)),
                        Err(message) => (vec![Reply::Error { message }], None),
                    };
                }
                match self.pose_at(t) {
                    Ok(events) => {
                        let replies = if events.is_empty() {
                            Vec::new()
                        } else {
                            vec![Reply::Events { events }]
                        };
                        (replies, Some(&self.out))
                    }
                    Err(message) => (vec![Reply::Error { message }], None),
                }
            }
            Request::Param { name, value, t } => match self.set_param(&name, &value, t) {
                Ok(inputs_toml) => (vec![Reply::Recorded { inputs_toml }], None),
                Err(message) => (vec![Reply::Error { message }], None),
            },
            Request::Frame { yaw_deg, pitch_deg } => {
                if !(yaw_deg.is_finite() && pitch_deg.is_finite()) {
                    return (vec![error("camera angles must be finite".into())], None);
                }
                let mut bounds = Aabb::EMPTY;
                match &self.point_cache {
                    Some((_, positions)) => positions.iter().for_each(|&p| bounds.add(p)),
                    None => pose_bounds(&self.asset.model, &self.pose, &mut bounds),
                }
                let camera = Camera::framing(&bounds, yaw_deg, pitch_deg, None);
                (
                    vec![Reply::Framing {
                        target: camera.target.to_array(),
                        distance: camera.distance,
                        min: finite_or_zero(bounds.min),
                        max: finite_or_zero(bounds.max),
                    }],
                    None,
                )
            }
        }
    }

    /// Rebuilds the animator for `config`; returns the cycle length. With `--graph` the
    /// graph sets what plays (clip, rate and loop mode are ignored, blends and fades
    /// refused) and the length is one second past the last input.
    pub fn configure(&mut self, config: &Config) -> Result<f64, String> {
        let model = &self.asset.model;
        let clips = &model.clips;
        let clip_name = |c: usize| -> Result<(), String> {
            if c < clips.len() {
                Ok(())
            } else {
                Err(format!("no clip {c} (the file has {})", clips.len()))
            }
        };
        if !config.rate.is_finite() || config.rate.abs() > 1e3 {
            return Err(format!(
                "rate {} must be finite and within ±1000",
                config.rate
            ));
        }
        let mode: LoopMode = config.loop_mode.parse().map_err(|e| format!("loop: {e}"))?;
        if let Some(graph) = &self.asset.graph {
            if config.blend.is_some() || config.fade.is_some() {
                return Err(
                    "the graph sets what plays: no blend or cross-fade with --graph".into(),
                );
            }
            // A page reconfiguring (e.g. to show root motion) keeps the inputs it made.
            if self.graph.is_none() {
                self.graph = Some(GraphPlay::new(graph.clone())?);
            }
            self.player = None;
            self.compare_player = None;
            return Ok(self.graph.as_ref().map_or(0.0, |g| g.inputs().end_secs()) + 1.0);
        }
        if self.asset.sprite.is_some() {
            return self.configure_sprite(config, mode);
        }
        if let Some(cache) = &self.asset.point_cache {
            if config.clip != 0
                || config.blend.is_some()
                || config.fade.is_some()
                || config.root_motion.is_some()
            {
                return Err(
                    "a point cache has one clip and no blends, fades or root motion".into(),
                );
            }
            let duration = f64::from(cache.duration_secs());
            let playback = cache
                .playback(0.0, config.rate, mode, None)
                .map_err(|e| e.to_string())?;
            let legs = if mode == LoopMode::PingPong { 2.0 } else { 1.0 };
            let rate = if config.rate.abs() > 0.0 {
                config.rate.abs()
            } else {
                1.0
            };
            self.point_cache = Some((playback, vec![glam::Vec3::ZERO; cache.vertex_count()]));
            return Ok(duration / rate * legs);
        }
        clip_name(config.clip)?;
        let mut rig = Rig::new(model.clone()).map_err(|e| e.to_string())?;
        let events = self.asset.clip_events();
        if !events.is_empty() {
            for c in 0..clips.len() {
                rig.set_events(c, events.clone())
                    .map_err(|e| format!("events: {e}"))?;
            }
        }
        for (clip, markers) in self.asset.clip_markers() {
            rig.set_markers(clip, &markers)
                .map_err(|e| format!("markers: {e}"))?;
        }
        if let Some(j) = config.root_motion {
            if j as usize >= model.skeleton.joint_count() {
                return Err(format!("root motion: no joint {j}"));
            }
            rig.set_root_motion(RootMotionSettings::new(j))
                .map_err(|e| format!("root motion: {e}"))?;
        }
        let mut cycle = f64::from(clips[config.clip].duration);
        let motion = match &config.blend {
            None => rig.clip(config.clip).map_err(|e| e.to_string())?,
            Some(b) => {
                clip_name(b.clip)?;
                if !(b.weight.is_finite() && (0.0..=1.0).contains(&b.weight)) {
                    return Err(format!("blend weight {} must be in [0, 1]", b.weight));
                }
                let weights = [1.0 - b.weight, b.weight];
                if b.sync {
                    let durations = [cycle, f64::from(clips[b.clip].duration)];
                    if durations.iter().any(|&d| d <= 0.0) {
                        return Err("phase sync needs clips of non-zero duration".into());
                    }
                    cycle = marionette_core::cycle_secs(&weights, &durations)
                        .map_err(|e| e.to_string())?;
                }
                rig.add_masked_blend(
                    "blend",
                    &[(config.clip, weights[0], None), (b.clip, weights[1], None)],
                    b.sync,
                )
                .map_err(|e| format!("blend: {e}"))?
            }
        };
        let play = Play {
            rate: config.rate,
            loop_mode: mode,
            ..Play::once()
        };
        let mut cues = vec![Cue {
            at_secs: 0.0,
            layer: 0,
            motion,
            play,
            transition: None,
        }];
        if let Some(f) = &config.fade {
            clip_name(f.clip)?;
            if !(f.at_secs.is_finite() && f.at_secs >= 0.0 && f.at_secs <= MAX_TIME_SECS) {
                return Err(format!(
                    "fade start {} must be in [0, {MAX_TIME_SECS}] s",
                    f.at_secs
                ));
            }
            let sync = if f.sync {
                SyncMode::Phase
            } else {
                SyncMode::None
            };
            cues.push(Cue {
                at_secs: f.at_secs,
                layer: 0,
                motion: rig.clip(f.clip).map_err(|e| e.to_string())?,
                play,
                transition: Some(Transition::cross_fade(f.secs).synced(sync)),
            });
        }
        let rig = Arc::new(rig);
        let layers = vec![LayerSpec::base("base")];
        let sequence = Sequence::new(&rig, 1, cues).map_err(|e| format!("fade: {e}"))?;
        let player = SequencePlayer::new(rig, layers, sequence).map_err(|e| e.to_string())?;
        let rate = if config.rate.abs() > 0.0 {
            config.rate.abs()
        } else {
            1.0
        };
        let legs = if mode == LoopMode::PingPong { 2.0 } else { 1.0 };
        self.clip_duration = f64::from(clips[config.clip].duration);
        self.player = Some(player);
        self.compare_player = None;
        if let Some(cmp) = &self.asset.comparison {
            let alone =
                config.blend.is_none() && config.fade.is_none() && config.root_motion.is_none();
            if alone && cmp.source_clip == config.clip {
                let rig = Arc::new(
                    Rig::new(cmp.model.clone()).map_err(|e| format!("compared clip: {e}"))?,
                );
                let cue = Cue {
                    at_secs: 0.0,
                    layer: 0,
                    motion: rig.clip(0).map_err(|e| e.to_string())?,
                    play,
                    transition: None,
                };
                let sequence = Sequence::new(&rig, 1, vec![cue]).map_err(|e| e.to_string())?;
                self.compare_player = Some(
                    SequencePlayer::new(rig, vec![LayerSpec::base("base")], sequence)
                        .map_err(|e| e.to_string())?,
                );
            }
        }
        Ok(cycle / rate * legs)
    }

    /// A sprite sheet's tag played at `config`'s rate and loop mode from time 0.
    fn configure_sprite(&mut self, config: &Config, mode: LoopMode) -> Result<f64, String> {
        let sprite = self.asset.sprite.as_ref().ok_or("not a sprite sheet")?;
        let tag = sprite.tags.get(config.clip).ok_or_else(|| {
            format!(
                "no clip {} (the sheet has {} tags)",
                config.clip,
                sprite.tags.len()
            )
        })?;
        if config.blend.is_some() || config.fade.is_some() || config.root_motion.is_some() {
            return Err(
                "blends, fades and root motion apply to skeletal clips, not to sprite sheets"
                    .into(),
            );
        }
        if config.rate == 0.0 {
            return Err("a sprite sheet needs a non-zero rate".into());
        }
        let clip = sprite
            .sheet
            .clip(tag.as_deref())
            .map_err(|e| e.to_string())?;
        let playback = clip
            .playback(0.0, config.rate, mode, None)
            .map_err(|e| e.to_string())?;
        let legs = if mode == LoopMode::PingPong { 2.0 } else { 1.0 };
        let cycle = clip.duration_secs() / config.rate.abs() * legs;
        self.sprite = Some((clip, playback));
        Ok(cycle)
    }

    /// With `--graph`: records a parameter change at global `t`; the inputs so far.
    fn set_param(
        &mut self,
        name: &str,
        value: &serde_json::Value,
        t: f64,
    ) -> Result<String, String> {
        let graph = self
            .graph
            .as_mut()
            .ok_or("no graph: start the viewer with --graph G.toml to set parameters")?;
        let change = match value {
            serde_json::Value::Bool(true) if graph.is_trigger(name) => ParamChange::Fire,
            serde_json::Value::Bool(b) => ParamChange::Bool(*b),
            serde_json::Value::Number(n) => {
                ParamChange::Float(n.as_f64().unwrap_or(f64::NAN) as f32)
            }
            other => {
                return Err(format!(
                    "parameter '{name}': value {other} is not a number or a bool"
                ))
            }
        };
        graph.set(name, change, t)?;
        Ok(graph.inputs_toml())
    }

    /// With `--graph`: moves the graph's run to global `t` and fills the pose frame (the
    /// local time field holds the bottom layer's normalized time, the progress field its
    /// transition's); the states and parameter values.
    fn graph_pose_at(&mut self, t: f64) -> Result<Reply, String> {
        let graph = self.graph.as_mut().ok_or("no graph")?;
        graph.seek(t)?;
        let animator = graph.run().animator();
        animator
            .write_pose_buffers(&mut self.pose)
            .map_err(|e| e.to_string())?;
        let state = animator.layer_state(0).map_err(|e| e.to_string())?;
        let states = graph.states();
        let progress = states
            .first()
            .and_then(|s| s.progress)
            .map_or(-1.0, f64::from);
        encode_pose(
            &mut self.out,
            t,
            state.ratio,
            progress,
            &animator.root_motion_total(),
            &self.pose,
            None,
        );
        Ok(Reply::Graph {
            states,
            values: graph.values(),
        })
    }

    /// Moves to global `t`, fills the pose frame; returns the events crossed when moving
    /// forward from the previous pose (none after a jump back).
    fn pose_at(&mut self, t: f64) -> Result<Vec<FiredEvent>, String> {
        let mut fired = Vec::new();
        let model = &self.asset.model;
        let (local_secs, progress, root) = match self.player.as_mut() {
            None => {
                model
                    .reset_to_rest(&mut self.pose)
                    .and_then(|_| model.finish_pose(&mut self.pose))
                    .map_err(|e| e.to_string())?;
                (
                    0.0,
                    -1.0,
                    marionette_core::animator::RootMotionAccum::default(),
                )
            }
            Some(player) => {
                let forward = t >= player.animator().global_secs();
                player
                    .seek(t, |a| {
                        if !forward {
                            return;
                        }
                        let spawn = a.global_secs() - a.time_secs();
                        for e in a.events() {
                            fired.push(FiredEvent {
                                name: a.event_name(e).to_string(),
                                local_time: e.local_secs,
                                global_time: spawn + e.time_secs,
                                pass: e.pass,
                            });
                        }
                    })
                    .map_err(|e| e.to_string())?;
                let animator = player.animator();
                animator
                    .write_pose_buffers(&mut self.pose)
                    .map_err(|e| e.to_string())?;
                let state = animator.layer_state(0).map_err(|e| e.to_string())?;
                let progress = state.transition.map_or(-1.0, |(_, p)| f64::from(p));
                (
                    state.ratio * self.clip_duration,
                    progress,
                    animator.root_motion_total(),
                )
            }
        };
        let compared = match (&mut self.compare_player, &self.asset.comparison) {
            (Some(player), Some(cmp)) => {
                player.seek(t, |_| {}).map_err(|e| e.to_string())?;
                let source = &self.asset.model;
                let mut evaluator = ErrorEvaluator::new(
                    &source.clips[cmp.source_clip],
                    &source.skeleton,
                    &cmp.container.clips[0].clip,
                    &cmp.settings,
                )
                .map_err(|e| e.to_string())?;
                self.compare_errors_cm
                    .resize(source.skeleton.joint_count(), 0.0);
                evaluator
                    .joint_errors_cm_at(local_secs as f32, &mut self.compare_errors_cm)
                    .map_err(|e| e.to_string())?;
                Some((
                    player.animator().model_matrices(),
                    self.compare_errors_cm.as_slice(),
                ))
            }
            _ => None,
        };
        encode_pose(
            &mut self.out,
            t,
            local_secs,
            progress,
            &root,
            &self.pose,
            compared,
        );
        Ok(fired)
    }
}

fn finite_or_zero(v: glam::Vec3) -> [f32; 3] {
    if v.is_finite() {
        v.to_array()
    } else {
        [0.0; 3]
    }
}

fn error(message: String) -> Reply {
    Reply::Error { message }
}

/// Writes a pose frame into `out` (cleared first), little-endian:
///
/// | bytes | content |
/// |---|---|
/// | 0..4 | [`POSE_MAGIC`] |
/// | 4..8, 8..12, 12..16 | palette matrices P (all skins), morph weights W, joints J (`u32`) |
/// | 16..24 | global time, s (`f64`) |
/// | 24..32 | base clip's local time, s (`f64`) |
/// | 32..40 | cross-fade progress in `[0, 1)`, −1 when none (`f64`) |
/// | 40..68 | accumulated root motion: translation xyz, rotation xyzw (`f32`) |
/// | 68..72 | joints C of the compared clip, 0 when none (`u32`) |
/// | 72.. | P × 16 `f32` palettes (column-major), W `f32` weights, J × 16 `f32` model matrices, then C × 16 `f32` model matrices of the compressed clip and C `f32` joint errors (cm) |
pub fn encode_pose(
    out: &mut Vec<u8>,
    t: f64,
    local_secs: f64,
    progress: f64,
    root: &marionette_core::animator::RootMotionAccum,
    pose: &marionette_core::PoseBuffers,
    compared: Option<(&[glam::Mat4], &[f32])>,
) {
    out.clear();
    let palette_count: usize = pose.palettes.iter().map(Vec::len).sum();
    out.extend_from_slice(&POSE_MAGIC.to_le_bytes());
    for n in [palette_count, pose.weights.len(), pose.model.len()] {
        out.extend_from_slice(&(n as u32).to_le_bytes());
    }
    for v in [t, local_secs, progress] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let tr = root.translation.as_vec3();
    let q = root.rotation.as_quat();
    for v in [tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let compared_joints = compared.map_or(0, |(m, _)| m.len() as u32);
    out.extend_from_slice(&compared_joints.to_le_bytes());
    debug_assert_eq!(out.len(), POSE_HEADER_BYTES);
    let mats = pose.palettes.iter().flatten();
    for m in mats {
        for v in m.to_cols_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for &w in &pose.weights {
        out.extend_from_slice(&w.to_le_bytes());
    }
    for m in &pose.model {
        for v in m.to_cols_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    if let Some((model, errors)) = compared {
        for m in model {
            for v in m.to_cols_array() {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        for i in 0..model.len() {
            out.extend_from_slice(&errors.get(i).copied().unwrap_or(0.0).to_le_bytes());
        }
    }
}

/// Magic number of a point-cache frame (`MVC1`).
pub const POINTS_MAGIC: u32 = u32::from_le_bytes(*b"MVC1");

/// A point-cache frame: [`POINTS_MAGIC`], the vertex count N (`u32`), global and local
/// time (`f64`, bytes 8..24), then N × 3 `f32` positions.
pub fn encode_points(out: &mut Vec<u8>, t: f64, local_secs: f64, positions: &[glam::Vec3]) {
    out.clear();
    out.extend_from_slice(&POINTS_MAGIC.to_le_bytes());
    out.extend_from_slice(&(positions.len() as u32).to_le_bytes());
    out.extend_from_slice(&t.to_le_bytes());
    out.extend_from_slice(&local_secs.to_le_bytes());
    for p in positions {
        for v in p.to_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}
