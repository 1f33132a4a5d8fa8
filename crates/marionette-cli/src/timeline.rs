//! `marionette sample FILE --timeline FILE.toml --time T`: a small declarative timeline, a
//! scripted non-interactive sequence as in an in-game cinematic. See `docs/TIMELINE.md`.
//!
//! The file's schema and its own rules are `marionette_script::timeline` (parsed there);
//! this module resolves its clips against the asset and wires it to the animator.
//!
//! Each entry maps one-to-one onto the options of a plain `sample` invocation
//! (`--clip CLIP[:WEIGHT] --blend ... --sync phase --start --rate --loop`), parsed by the
//! same [`Plan`] into a motion of one shared rig. The timeline is a core `Sequence` of
//! cues — entry `i` starts at its `start`, cutting to its motion or fading into it —
//! played by the core animator. Entry `i` is shown from its `start` until entry `i + 1`
//! starts; before the first start the first entry holds its start pose. A fade blends the
//! two entries by the fade's weight `w` (poses and morph weights); `mode = "inertialize"`
//! evaluates only the target and decays the source's offset instead.
//!
//! A phase-synced fade (`fade.sync = "phase"`, single-clip entries with `loop = "repeat"`
//! and `rate > 0` on both sides) starts the target at the source's phase and runs both as
//! one sync group whose cycle slides from `d_a / rate_a` to `d_b / rate_b`; the phase is
//! integrated over each update (Simpson's rule), so it does not depend on how time is
//! stepped. After the fade the target keeps the phase the group reached: nothing jumps.

use crate::load::{load, Asset};
use crate::playback_args::{Plan, PlaybackArgs, Script};
use crate::sample::{print_samples, resolve_clip, Output, SampleArgs};
use marionette_core::animator::{Cue, SequencePlayer, SyncMode, Transition};
use marionette_core::RootMotionSettings;
use marionette_script::timeline::{ClipRef, TimelineSpec};
use std::path::Path;

/// A resolved entry.
struct Entry {
    /// The global time the entry begins to show (its `start`).
    start: f64,
    plan: Plan,
    /// End of its fade, global seconds.
    fade_end: Option<f64>,
}

/// A parsed, validated timeline: its entries and the script they make.
pub struct Timeline {
    entries: Vec<Entry>,
    script: Script,
}

fn clip_index(asset: &Asset, spec: &ClipRef) -> Result<usize, String> {
    match spec {
        ClipRef::Name(name) => resolve_clip(asset, name),
        ClipRef::Index(i) => usize::try_from(*i)
            .ok()
            .filter(|&i| i < asset.model.clips.len())
            .ok_or_else(|| {
                format!(
                    "clip index {i} out of range ({} clips)",
                    asset.model.clips.len()
                )
            }),
    }
}

impl Timeline {
    /// Parses and validates `text` (the contents of `file`) against `asset`: the file's
    /// own rules in [`TimelineSpec::parse`], then its clips against the asset.
    pub fn parse(
        file: &str,
        text: &str,
        asset: &Asset,
        root: Option<RootMotionSettings>,
    ) -> Result<Timeline, String> {
        let spec = TimelineSpec::parse(file, text).map_err(|e| e.to_string())?;
        let mut entries: Vec<Entry> = Vec::with_capacity(spec.entries.len());
        let mut rig = Script::rig(asset, root)?;
        let mut cues = Vec::with_capacity(spec.entries.len());
        for (i, e) in spec.entries.iter().enumerate() {
            let fail = |m: String| e.error(m).to_string();
            let clip = clip_index(asset, &e.clip).map_err(|m| fail(format!("clip: {m}")))?;
            let mut blend = Vec::with_capacity(e.blend.len());
            for (j, (c, w)) in e.blend.iter().enumerate() {
                let c = clip_index(asset, c).map_err(|m| fail(format!("blend[{j}].clip: {m}")))?;
                blend.push(format!("{c}:{w}"));
            }
            let transition = match e.fade {
                None => None,
                Some(f) => {
                    let sync = if f.phase_sync {
                        let previous = &spec.entries[i - 1];
                        let duration_of = |c: &ClipRef| {
                            clip_index(asset, c).map(|c| f64::from(asset.model.clips[c].duration))
                        };
                        if duration_of(&previous.clip)? <= 0.0 || duration_of(&e.clip)? <= 0.0 {
                            return Err(fail("fade.sync: a clip has zero length".into()));
                        }
                        SyncMode::Phase
                    } else {
                        SyncMode::None
                    };
                    Some(Transition {
                        duration_secs: f.duration_secs,
                        curve: f.curve,
                        sync,
                        mode: f.mode,
                    })
                }
            };
            let clip_arg = match e.weight {
                Some(w) => format!("{clip}:{w}"),
                None => clip.to_string(),
            };
            let args = PlaybackArgs {
                rate: e.rate,
                start: e.start_secs,
                loop_mode: e.loop_mode.as_str().to_string(),
                blend,
                sync: e.sync.then(|| "phase".to_string()),
                additive: None,
                mask: None,
                graph: Default::default(),
            };
            let plan = Plan::new(asset, &clip_arg, &args).map_err(fail)?;
            let motion = plan
                .add_motion(&mut rig, &format!("entry {i}"))
                .map_err(fail)?;
            cues.push(Cue {
                at_secs: e.start_secs,
                layer: 0,
                motion,
                play: plan.play(),
                transition,
            });
            entries.push(Entry {
                start: e.start_secs,
                plan,
                fade_end: e.fade_end_secs(),
            });
        }
        let script = Script::base_layer(rig, cues);
        Ok(Timeline { entries, script })
    }

    /// An animator playing the timeline, movable to any time.
    pub fn player(&self) -> Result<SequencePlayer, String> {
        Script {
            rig: self.script.rig.clone(),
            layers: self.script.layers.clone(),
            cues: self.script.cues.clone(),
        }
        .player()
    }

    /// Where the timeline ends, global seconds: the last entry's start (or the end of its
    /// fade) plus one cycle of it ([`Plan::cycle_secs`]).
    pub fn end_secs(&self, asset: &Asset) -> Result<f64, String> {
        let last = &self.entries[self.entries.len() - 1];
        Ok(last.fade_end.unwrap_or(last.start) + last.plan.cycle_secs(asset)?)
    }

    /// Whether the last entry loops (`loop = "repeat"` or `"pingpong"`).
    pub fn loops(&self) -> bool {
        self.entries[self.entries.len() - 1].plan.loops()
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }
}

/// Flags of `sample` that `--timeline` replaces.
fn conflicting(args: &SampleArgs) -> Vec<&'static str> {
    playback_flags_given(args.clip.is_some(), &args.playback, "once")
}

/// The playback flags given (`--clip` when `clip`; `--loop` when it is not `loop_default`).
pub fn playback_flags_given(clip: bool, p: &PlaybackArgs, loop_default: &str) -> Vec<&'static str> {
    let mut out = Vec::new();
    if clip {
        out.push("--clip");
    }
    if p.rate != 1.0 {
        out.push("--rate");
    }
    if p.start != 0.0 {
        out.push("--start");
    }
    if p.loop_mode != loop_default {
        out.push("--loop");
    }
    if !p.blend.is_empty() {
        out.push("--blend");
    }
    if p.sync.is_some() {
        out.push("--sync");
    }
    if p.additive.is_some() {
        out.push("--additive");
    }
    if p.mask.is_some() {
        out.push("--mask");
    }
    out
}

/// `sample --timeline`.
pub fn run(args: &SampleArgs, timeline: &Path) -> Result<(), String> {
    let shown = timeline.display().to_string();
    let conflicts = conflicting(args);
    if !conflicts.is_empty() {
        return Err(format!(
            "--timeline {shown} cannot be combined with {} (the timeline file sets the clips and their playback)",
            conflicts.join(", ")
        ));
    }
    if let Some(t) = args.times.iter().find(|t| !t.is_finite()) {
        return Err(format!("--time {t} is not a finite number of seconds"));
    }
    let text = std::fs::read_to_string(timeline).map_err(|e| format!("{shown}: {e}"))?;
    let asset = load(&args.file)?;
    let root = crate::sample::root_motion_settings(&asset, args)?;
    let timeline = Timeline::parse(&shown, &text, &asset, root)?;
    let samples = crate::sample::sample_player(&asset, timeline.player()?, args)?;
    let out = Output {
        clip: None,
        samples,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
    } else {
        println!("timeline {shown}: {} entries", timeline.len());
        print_samples(&out.samples);
    }
    Ok(())
}
