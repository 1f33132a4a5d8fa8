//! `marionette sample FILE --timeline FILE.toml --time T`: a small declarative timeline, a
//! scripted non-interactive sequence as in an in-game cinematic. See `docs/TIMELINE.md`.
//!
//! ## Schema
//! ```toml
//! [[entry]]                 # one per clip (or sync group), in order of `start`
//! name  = "walk"            # optional label, used in error messages
//! clip  = "Walk"            # clip name, or index (integer)
//! weight = 1.0              # optional: weight of `clip` when `blend` is given
//! start = 1.0               # global seconds (since spawn) at which the entry starts
//! rate  = 1.0               # optional, default 1; negative plays in reverse
//! loop  = "repeat"          # optional: once (default), repeat, pingpong
//! blend = [{ clip = "Run", weight = 0.5 }]  # optional further clips blended in
//! sync  = "phase"           # optional: `clip` and `blend` run as one sync group
//!
//! [entry.fade]              # optional: cross-fade from the previous entry
//! duration = 0.5            # seconds, finite and >= 0 (0 cuts)
//! curve = "smoothstep"      # optional: linear (default) or smoothstep
//! sync = "phase"            # optional: run both clips as a sync group during the fade
//! mode = "crossfade"        # optional: crossfade (default) or inertialize
//! ```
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
//!
//! Rules (each violation is one error line naming the file, the entry and the field): at
//! least one entry; `start` strictly increasing; a fade must end no later than the next
//! entry's start (so at most two entries are ever blended) and the first entry has no fade;
//! every number finite; weights `>= 0`; unknown keys are errors.

use crate::load::{load, Asset};
use crate::playback_args::{Plan, PlaybackArgs, Script};
use crate::sample::{print_samples, resolve_clip, Output, SampleArgs};
use marionette_core::animator::{Cue, SequencePlayer, SyncMode, Transition, TransitionMode};
use marionette_core::{FadeCurve, LoopMode, RootMotionSettings};
use serde::Deserialize;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TimelineFile {
    #[serde(default, rename = "entry")]
    entries: Vec<EntrySpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EntrySpec {
    name: Option<String>,
    clip: ClipSpec,
    weight: Option<f64>,
    start: f64,
    rate: Option<f64>,
    #[serde(rename = "loop")]
    loop_mode: Option<String>,
    #[serde(default)]
    blend: Vec<BlendSpec>,
    sync: Option<String>,
    fade: Option<FadeSpec>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum ClipSpec {
    Index(i64),
    Name(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BlendSpec {
    clip: ClipSpec,
    weight: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FadeSpec {
    duration: f64,
    curve: Option<String>,
    sync: Option<String>,
    mode: Option<String>,
}

/// A resolved entry.
struct Entry {
    /// The global time the entry begins to show (its `start`).
    start: f64,
    plan: Plan,
    /// Single-clip entries: (clip, rate, loop mode), for the phase-sync rules.
    single: Option<(usize, f64, LoopMode)>,
    /// End of its fade, global seconds.
    fade_end: Option<f64>,
}

/// A parsed, validated timeline: its entries and the script they make.
pub struct Timeline {
    entries: Vec<Entry>,
    script: Script,
}

/// One line for a TOML error: `FILE:LINE:COL: entry N (field): message`.
fn toml_error(file: &str, text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else {
        return format!("{file}: {message}");
    };
    let before = &text[..span.start.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    // The entry: `[[entry]]` headers up to and including the error's line.
    let line_end = text[before.len()..]
        .find('\n')
        .map_or(text.len(), |i| before.len() + i);
    let headers = text[..line_end]
        .lines()
        .filter(|l| l.trim_start().starts_with("[[entry]]"))
        .count();
    let this_line = text[..line_end].lines().last().unwrap_or("").trim();
    let key = this_line
        .split_once('=')
        .map(|(k, _)| k.trim())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    let mut at = String::new();
    if headers > 0 {
        at.push_str(&format!(" entry {}", headers - 1));
    }
    if let Some(k) = key {
        at.push_str(&format!(
            "{}field `{k}`",
            if at.is_empty() { " " } else { ", " }
        ));
    }
    if at.is_empty() {
        format!("{file}:{line}:{col}: {message}")
    } else {
        format!("{file}:{line}:{col}:{at}: {message}")
    }
}

fn clip_index(asset: &Asset, spec: &ClipSpec) -> Result<usize, String> {
    match spec {
        ClipSpec::Name(name) => resolve_clip(asset, name),
        ClipSpec::Index(i) => usize::try_from(*i)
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

fn finite(what: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{what} {v} is not a finite number"))
    }
}

fn weight(what: &str, v: f64) -> Result<f32, String> {
    let w = finite(what, v)?;
    if w < 0.0 {
        return Err(format!("{what} {w} must be >= 0"));
    }
    Ok(w as f32)
}

fn phase(what: &str, sync: &Option<String>) -> Result<bool, String> {
    match sync.as_deref() {
        None => Ok(false),
        Some("phase") => Ok(true),
        Some(other) => Err(format!("{what} '{other}': expected \"phase\"")),
    }
}

impl Timeline {
    /// Parses and validates `text` (the contents of `file`) against `asset`.
    pub fn parse(
        file: &str,
        text: &str,
        asset: &Asset,
        root: Option<RootMotionSettings>,
    ) -> Result<Timeline, String> {
        let spec: TimelineFile = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        if spec.entries.is_empty() {
            return Err(format!(
                "{file}: no [[entry]] tables (a timeline needs at least one)"
            ));
        }
        let mut entries: Vec<Entry> = Vec::with_capacity(spec.entries.len());
        let mut rig = Script::rig(asset, root)?;
        let mut cues = Vec::with_capacity(spec.entries.len());
        let mut previous: Option<(f64, String)> = None;
        for (i, e) in spec.entries.iter().enumerate() {
            let label = match &e.name {
                Some(n) => format!("{file}: entry {i} ('{n}')"),
                None => format!("{file}: entry {i}"),
            };
            let fail = |m: String| format!("{label}: {m}");
            let start = finite("start", e.start).map_err(fail)?;
            let rate = finite("rate", e.rate.unwrap_or(1.0)).map_err(fail)?;
            let mode: LoopMode = e
                .loop_mode
                .as_deref()
                .unwrap_or("once")
                .parse()
                .map_err(|m| fail(format!("loop: {m}")))?;
            let clip = clip_index(asset, &e.clip).map_err(|m| fail(format!("clip: {m}")))?;
            let base_weight = e
                .weight
                .map(|w| weight("weight", w))
                .transpose()
                .map_err(fail)?;
            let mut blend = Vec::with_capacity(e.blend.len());
            for (j, b) in e.blend.iter().enumerate() {
                let c = clip_index(asset, &b.clip)
                    .map_err(|m| fail(format!("blend[{j}].clip: {m}")))?;
                let w = weight(&format!("blend[{j}].weight"), b.weight).map_err(fail)?;
                blend.push(format!("{c}:{w}"));
            }
            let sync = phase("sync", &e.sync).map_err(fail)?;
            if let Some((prev, prev_label)) = &previous {
                if start <= *prev {
                    return Err(fail(format!(
                        "start {start} is not after the start {prev} of {prev_label} \
                         (entries must be in increasing order of start)"
                    )));
                }
            }
            let single = (e.blend.is_empty() && !sync).then_some((clip, rate, mode));
            let transition = match &e.fade {
                None => None,
                Some(f) => {
                    if i == 0 {
                        return Err(fail(
                            "fade: the first entry has no previous entry to fade from".into(),
                        ));
                    }
                    let duration = finite("fade.duration", f.duration).map_err(fail)?;
                    if duration < 0.0 {
                        return Err(fail(format!("fade.duration {duration} must be >= 0")));
                    }
                    let curve: FadeCurve = f
                        .curve
                        .as_deref()
                        .unwrap_or("linear")
                        .parse()
                        .map_err(|m| fail(format!("fade.curve: {m}")))?;
                    let mode = match f.mode.as_deref() {
                        None | Some("crossfade") => TransitionMode::CrossFade,
                        Some("inertialize") => TransitionMode::Inertialize,
                        Some(other) => {
                            return Err(fail(format!(
                                "fade.mode '{other}': expected \"crossfade\" or \"inertialize\""
                            )))
                        }
                    };
                    let sync = if phase("fade.sync", &f.sync).map_err(fail)? {
                        let (Some(a), Some(b)) = (entries[i - 1].single, single) else {
                            return Err(fail(
                                "fade.sync: both entries must be single clips (no blend, no sync)"
                                    .into(),
                            ));
                        };
                        for (s, which) in [(a, "previous"), (b, "this")] {
                            if s.2 != LoopMode::Repeat || s.1 <= 0.0 {
                                return Err(fail(format!(
                                    "fade.sync: the {which} entry must have loop = \"repeat\" and rate > 0"
                                )));
                            }
                        }
                        let duration_of = |c: usize| f64::from(asset.model.clips[c].duration);
                        if duration_of(a.0) <= 0.0 || duration_of(b.0) <= 0.0 {
                            return Err(fail("fade.sync: a clip has zero length".into()));
                        }
                        SyncMode::Phase
                    } else {
                        SyncMode::None
                    };
                    Some(Transition {
                        duration_secs: duration,
                        curve,
                        sync,
                        mode,
                    })
                }
            };
            if let Some(prev) = entries.last() {
                if let Some(end) = prev.fade_end {
                    if end > start {
                        return Err(fail(format!(
                            "start {start} overlaps the fade of {} which ends at {end}",
                            previous.as_ref().map_or("", |p| p.1.as_str()),
                        )));
                    }
                }
            }
            let clip_arg = match base_weight {
                Some(w) => format!("{clip}:{w}"),
                None => clip.to_string(),
            };
            let args = PlaybackArgs {
                rate,
                start,
                loop_mode: mode.as_str().to_string(),
                blend,
                sync: sync.then(|| "phase".to_string()),
                additive: None,
                mask: None,
                graph: Default::default(),
            };
            let plan = Plan::new(asset, &clip_arg, &args).map_err(fail)?;
            let motion = plan
                .add_motion(&mut rig, &format!("entry {i}"))
                .map_err(fail)?;
            cues.push(Cue {
                at_secs: start,
                layer: 0,
                motion,
                play: plan.play(),
                transition,
            });
            entries.push(Entry {
                start,
                plan,
                single,
                fade_end: transition.map(|t| start + t.duration_secs),
            });
            previous = Some((
                start,
                match &e.name {
                    Some(n) => format!("entry {i} ('{n}')"),
                    None => format!("entry {i}"),
                },
            ));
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
