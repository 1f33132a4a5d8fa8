//! A timeline file (TOML; the schema is `docs/TIMELINE.md`): a scripted, non-interactive
//! sequence of clips on the global clock, as in an in-game cinematic.
//!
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
//! [`TimelineSpec::parse`] checks everything that does not need the asset: at least one
//! entry; every number finite; weights `>= 0`; `start` strictly increasing; the first entry
//! has no fade; a fade ends no later than the next entry's start (so at most two entries
//! are ever blended); a phase-synced fade joins two single-clip, repeating, forward
//! entries; unknown keys are errors. Clip names and indices are resolved by the caller
//! against its asset ([`ClipRef`]). Each error is one line naming the file, the entry and
//! the field.

use marionette_core::animator::TransitionMode;
use marionette_core::{FadeCurve, LoopMode};
use serde::Deserialize;

/// Why a timeline was refused: one line, `FILE[:LINE:COL]: entry N ('name'): what`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct TimelineError(pub String);

/// A clip as a timeline names it, resolved by the caller.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ClipRef {
    /// By index in the asset's clip list (as written; may be out of range or negative).
    Index(i64),
    /// By name.
    Name(String),
}

/// A cross-fade into an entry from the previous one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimelineFade {
    /// Fade length, seconds (finite, `>= 0`; 0 cuts).
    pub duration_secs: f64,
    /// Weight curve.
    pub curve: FadeCurve,
    /// Cross-fade or inertialization.
    pub mode: TransitionMode,
    /// Both entries run as one phase-synced group during the fade.
    pub phase_sync: bool,
}

/// One validated entry.
#[derive(Clone, Debug, PartialEq)]
pub struct TimelineEntry {
    /// `FILE: entry N` or `FILE: entry N ('name')`, the prefix of this entry's errors.
    pub label: String,
    /// The optional `name`.
    pub name: Option<String>,
    /// The main clip.
    pub clip: ClipRef,
    /// The main clip's weight when `blend` is given (`>= 0`).
    pub weight: Option<f32>,
    /// Global seconds at which the entry starts.
    pub start_secs: f64,
    /// Playback rate (finite; negative plays in reverse).
    pub rate: f64,
    /// Loop mode.
    pub loop_mode: LoopMode,
    /// Further clips blended in, with their weights (`>= 0`).
    pub blend: Vec<(ClipRef, f32)>,
    /// `clip` and `blend` run as one sync group.
    pub sync: bool,
    /// The fade from the previous entry.
    pub fade: Option<TimelineFade>,
}

impl TimelineEntry {
    /// A single clip (no blend, no sync group): what a phase-synced fade joins.
    pub fn is_single(&self) -> bool {
        self.blend.is_empty() && !self.sync
    }

    /// When its fade ends, global seconds.
    pub fn fade_end_secs(&self) -> Option<f64> {
        self.fade.map(|f| self.start_secs + f.duration_secs)
    }

    /// An error about this entry: `label: message`.
    pub fn error(&self, message: impl std::fmt::Display) -> TimelineError {
        TimelineError(format!("{}: {message}", self.label))
    }
}

/// A parsed, validated timeline, its clips not yet resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct TimelineSpec {
    /// The entries, in increasing order of start.
    pub entries: Vec<TimelineEntry>,
}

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

impl From<&ClipSpec> for ClipRef {
    fn from(c: &ClipSpec) -> ClipRef {
        match c {
            ClipSpec::Index(i) => ClipRef::Index(*i),
            ClipSpec::Name(n) => ClipRef::Name(n.clone()),
        }
    }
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

/// One line for a TOML error: `FILE:LINE:COL: entry N, field `x`: message`.
fn toml_error(file: &str, text: &str, e: &toml::de::Error) -> TimelineError {
    let message = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else {
        return TimelineError(format!("{file}: {message}"));
    };
    // Spans index bytes; step back to a character boundary before slicing.
    let mut start = span.start.min(text.len());
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let before = &text[..start];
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
    TimelineError(if at.is_empty() {
        format!("{file}:{line}:{col}: {message}")
    } else {
        format!("{file}:{line}:{col}:{at}: {message}")
    })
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

fn fade(f: &FadeSpec) -> Result<TimelineFade, String> {
    let duration_secs = finite("fade.duration", f.duration)?;
    if duration_secs < 0.0 {
        return Err(format!("fade.duration {duration_secs} must be >= 0"));
    }
    let curve: FadeCurve = f
        .curve
        .as_deref()
        .unwrap_or("linear")
        .parse()
        .map_err(|m| format!("fade.curve: {m}"))?;
    let mode = match f.mode.as_deref() {
        None | Some("crossfade") => TransitionMode::CrossFade,
        Some("inertialize") => TransitionMode::Inertialize,
        Some(other) => {
            return Err(format!(
                "fade.mode '{other}': expected \"crossfade\" or \"inertialize\""
            ))
        }
    };
    Ok(TimelineFade {
        duration_secs,
        curve,
        mode,
        phase_sync: phase("fade.sync", &f.sync)?,
    })
}

impl TimelineSpec {
    /// Parses and validates `text`, the contents of the file labelled `file`.
    pub fn parse(file: &str, text: &str) -> Result<TimelineSpec, TimelineError> {
        let spec: TimelineFile = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        if spec.entries.is_empty() {
            return Err(TimelineError(format!(
                "{file}: no [[entry]] tables (a timeline needs at least one)"
            )));
        }
        let mut entries: Vec<TimelineEntry> = Vec::with_capacity(spec.entries.len());
        for (i, e) in spec.entries.iter().enumerate() {
            let short = match &e.name {
                Some(n) => format!("entry {i} ('{n}')"),
                None => format!("entry {i}"),
            };
            let label = format!("{file}: {short}");
            let fail = |m: String| TimelineError(format!("{label}: {m}"));
            let start_secs = finite("start", e.start).map_err(fail)?;
            let rate = finite("rate", e.rate.unwrap_or(1.0)).map_err(fail)?;
            let loop_mode: LoopMode = e
                .loop_mode
                .as_deref()
                .unwrap_or("once")
                .parse()
                .map_err(|m| fail(format!("loop: {m}")))?;
            let base_weight = e
                .weight
                .map(|w| weight("weight", w))
                .transpose()
                .map_err(fail)?;
            let mut blend = Vec::with_capacity(e.blend.len());
            for (j, b) in e.blend.iter().enumerate() {
                let w = weight(&format!("blend[{j}].weight"), b.weight).map_err(fail)?;
                blend.push((ClipRef::from(&b.clip), w));
            }
            let sync = phase("sync", &e.sync).map_err(fail)?;
            if let Some(prev) = entries.last() {
                if start_secs <= prev.start_secs {
                    return Err(fail(format!(
                        "start {start_secs} is not after the start {} of {} \
                         (entries must be in increasing order of start)",
                        prev.start_secs,
                        prev.label.trim_start_matches(&format!("{file}: "))
                    )));
                }
            }
            let entry = TimelineEntry {
                label: label.clone(),
                name: e.name.clone(),
                clip: ClipRef::from(&e.clip),
                weight: base_weight,
                start_secs,
                rate,
                loop_mode,
                blend,
                sync,
                fade: e.fade.as_ref().map(fade).transpose().map_err(fail)?,
            };
            if let Some(f) = entry.fade {
                let Some(prev) = entries.last() else {
                    return Err(fail(
                        "fade: the first entry has no previous entry to fade from".into(),
                    ));
                };
                if f.phase_sync {
                    if !prev.is_single() || !entry.is_single() {
                        return Err(fail(
                            "fade.sync: both entries must be single clips (no blend, no sync)"
                                .into(),
                        ));
                    }
                    for (s, which) in [(prev, "previous"), (&entry, "this")] {
                        if s.loop_mode != LoopMode::Repeat || s.rate <= 0.0 {
                            return Err(fail(format!(
                                "fade.sync: the {which} entry must have loop = \"repeat\" and rate > 0"
                            )));
                        }
                    }
                }
            }
            if let Some(prev) = entries.last() {
                if let Some(end) = prev.fade_end_secs() {
                    if end > start_secs {
                        return Err(fail(format!(
                            "start {start_secs} overlaps the fade of {} which ends at {end}",
                            prev.label.trim_start_matches(&format!("{file}: ")),
                        )));
                    }
                }
            }
            entries.push(entry);
        }
        Ok(TimelineSpec { entries })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_bundled_timeline() {
        let text = include_str!("../../../assets/timelines/fox_walk_run.toml");
        let spec = TimelineSpec::parse("fox_walk_run.toml", text).unwrap();
        assert!(spec.entries.len() >= 2);
        assert!(spec
            .entries
            .windows(2)
            .all(|w| w[0].start_secs < w[1].start_secs));
    }

    #[test]
    fn errors_are_one_line_naming_entry_and_field() {
        let cases = [
            ("", "no [[entry]]"),
            ("[[entry]]\nclip = 0\nstart = 0\nbogus = 1\n", "t.toml:4:"),
            ("[[entry]]\nclip = 0\nstart = 1\n[[entry]]\nclip = 0\nstart = 1\n", "entry 1"),
            ("[[entry]]\nclip = 0\nstart = 0\n[entry.fade]\nduration = 1\n", "first entry"),
            ("[[entry]]\nclip = 0\nstart = 0\nweight = -1\n", "must be >= 0"),
            ("[[entry]]\nclip = 0\nstart = 0\nrate = nan\n", "not a finite number"),
            (
                "[[entry]]\nclip = 0\nstart = 0\n[[entry]]\nclip = 1\nstart = 1\n[entry.fade]\nduration = 2\n[[entry]]\nclip = 0\nstart = 2\n",
                "overlaps the fade",
            ),
            (
                "[[entry]]\nclip = 0\nstart = 0\n[[entry]]\nclip = 1\nstart = 1\n[entry.fade]\nduration = 0.5\nsync = \"phase\"\n",
                "loop = \"repeat\"",
            ),
        ];
        for (text, needle) in cases {
            let e = TimelineSpec::parse("t.toml", text).unwrap_err().0;
            assert!(e.contains(needle), "{text:?}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }
}
