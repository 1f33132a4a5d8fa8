//! Character graph files (TOML; the schema is `docs/GRAPHS.md`): parameters, blends and
//! blend spaces, layers with their state machines, root motion — read into a
//! [`CharacterGraph`].

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::Vec2;
use marionette_core::animator::{LayerSpec, Rig, RootMotionSettings, SyncMode, Transition};
use marionette_core::graph::{
    BlendSpace2D, Compare, Condition, Drive, GraphDef, MachineDef, ParamDef, ParamId, ParamKind,
    Place, StateDef, TransitionDef,
};
use marionette_core::{
    Clip, FadeCurve, Interpolation, JointMask, LoopMode, Model, MorphWeightsTrack, MotionId, Play,
};
use serde::Deserialize;
use toml::Spanned;

use crate::error::{ScriptError, Source};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GraphFile {
    asset: Option<Spanned<String>>,
    #[serde(default)]
    parameters: Vec<ParamSpec>,
    root_motion: Option<RootSpec>,
    #[serde(default, rename = "motion")]
    motions: Vec<MotionSpec>,
    #[serde(default, rename = "layer")]
    layers: Vec<LayerFile>,
    #[serde(default, rename = "event")]
    events: Vec<EventSpec>,
    #[serde(default, rename = "machine")]
    nested: Vec<NestedFile>,
}

/// A nested machine: a state of a layer whose inside is a machine of its own.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NestedFile {
    name: Spanned<String>,
    entry: Spanned<String>,
    #[serde(default, rename = "state")]
    states: Vec<StateFile>,
    #[serde(default, rename = "transition")]
    transitions: Vec<TransitionFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EventSpec {
    clip: Spanned<ClipRef>,
    name: String,
    time: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamSpec {
    name: Spanned<String>,
    #[serde(rename = "type")]
    kind: Spanned<String>,
    default: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RootSpec {
    joint: Spanned<String>,
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum ClipRef {
    Index(i64),
    Name(String),
}

#[derive(Deserialize)]
#[serde(untagged)]
enum At {
    X(f32),
    Xy([f32; 2]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PointSpec {
    clip: Spanned<ClipRef>,
    at: Spanned<At>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ClipWeight {
    clip: Spanned<ClipRef>,
    weight: Spanned<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MotionSpec {
    name: Spanned<String>,
    kind: Spanned<String>,
    parameter: Option<Spanned<String>>,
    parameters: Option<Vec<Spanned<String>>>,
    #[serde(default)]
    points: Vec<PointSpec>,
    #[serde(default)]
    clips: Vec<ClipWeight>,
    sync: Option<bool>,
    xs: Option<Vec<f32>>,
    ys: Option<Vec<f32>>,
    #[serde(default)]
    cells: Vec<Spanned<ClipRef>>,
    slot: Option<Spanned<i64>>,
    weights: Option<Spanned<Vec<f32>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LayerFile {
    name: Spanned<String>,
    mode: Option<Spanned<String>>,
    weight: Option<Spanned<f32>>,
    mask: Option<Spanned<String>>,
    entry: Spanned<String>,
    #[serde(default, rename = "state")]
    states: Vec<StateFile>,
    #[serde(default, rename = "transition")]
    transitions: Vec<TransitionFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StateFile {
    name: Spanned<String>,
    motion: Option<Spanned<ClipRef>>,
    machine: Option<Spanned<String>>,
    rate: Option<f64>,
    #[serde(rename = "loop")]
    loop_mode: Option<Spanned<String>>,
    start: Option<f64>,
    weight: Option<Spanned<f32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TransitionFile {
    from: Spanned<String>,
    to: Spanned<String>,
    #[serde(default)]
    when: Vec<Spanned<String>>,
    exit_time: Option<f64>,
    duration: Option<f64>,
    curve: Option<Spanned<String>>,
    sync: Option<Spanned<String>>,
    mode: Option<Spanned<String>>,
    priority: Option<i32>,
    interruptible: Option<bool>,
}

/// A character graph read from a file: the rig it plays (the model's clips, the file's
/// blends and blend spaces, its root motion), the animator's layers, and the validated
/// graph of one state machine per layer.
#[derive(Clone, Debug)]
pub struct CharacterGraph {
    /// The file's default asset (`asset = "…"`, relative to the graph file's folder).
    pub asset: Option<PathBuf>,
    /// The rig (its model is the asset's, plus any morph poses the file defines).
    pub rig: Arc<Rig>,
    /// The animator's layers, in the file's order.
    pub layers: Vec<LayerSpec>,
    /// The parameters and machines.
    pub def: Arc<GraphDef>,
}

/// Only the `asset` key of a graph file, resolved against `folder` (the graph file's), so
/// a caller can load the asset before parsing the rest.
pub fn default_asset(
    file: &str,
    text: &str,
    folder: &Path,
) -> Result<Option<PathBuf>, ScriptError> {
    let src = Source { file, text };
    let table: toml::Table = toml::from_str(text).map_err(|e| src.toml(&e))?;
    match table.get("asset") {
        None => Ok(None),
        Some(toml::Value::String(a)) => Ok(Some(folder.join(a))),
        Some(_) => Err(src.error(&(0..0), "`asset` must be a path (a string)")),
    }
}

/// What a parsed motion needs from its states.
struct MotionInfo {
    id: MotionId,
    params: Vec<Spanned<String>>,
}

struct Builder<'a> {
    src: Source<'a>,
    model: &'a Model,
    params: Vec<ParamDef>,
    param_spans: Vec<Range<usize>>,
}

fn parse_loop(src: &Source, s: &Spanned<String>) -> Result<LoopMode, ScriptError> {
    s.get_ref()
        .parse()
        .map_err(|e| src.error(&s.span(), format!("loop: {e}")))
}

impl Builder<'_> {
    fn err(&self, span: &Range<usize>, message: impl Into<String>) -> ScriptError {
        self.src.error(span, message)
    }

    fn clip(&self, r: &Spanned<ClipRef>) -> Result<usize, ScriptError> {
        let clips = &self.model.clips;
        match r.get_ref() {
            ClipRef::Index(i) => usize::try_from(*i)
                .ok()
                .filter(|&i| i < clips.len())
                .ok_or_else(|| {
                    self.err(
                        &r.span(),
                        format!("clip {i} out of range ({} clips)", clips.len()),
                    )
                }),
            ClipRef::Name(n) => clips.iter().position(|c| &c.name == n).ok_or_else(|| {
                let names: Vec<&str> = clips.iter().map(|c| c.name.as_str()).collect();
                self.err(
                    &r.span(),
                    format!("no clip '{n}' (clips: {})", names.join(", ")),
                )
            }),
        }
    }

    fn param(
        &self,
        name: &Spanned<String>,
        kind: Option<ParamKind>,
    ) -> Result<ParamId, ScriptError> {
        let Some(i) = self.params.iter().position(|p| &p.name == name.get_ref()) else {
            let names: Vec<&str> = self.params.iter().map(|p| p.name.as_str()).collect();
            return Err(self.err(
                &name.span(),
                format!(
                    "unknown parameter '{}' (parameters: {})",
                    name.get_ref(),
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            ));
        };
        if let Some(k) = kind {
            if self.params[i].kind != k {
                return Err(self.err(
                    &name.span(),
                    format!(
                        "parameter '{}' is a {}, not a {}",
                        name.get_ref(),
                        kind_name(self.params[i].kind),
                        kind_name(k)
                    ),
                ));
            }
        }
        Ok(ParamId(i as u16))
    }

    /// `"jump"`, `"!grounded"`, `"speed > 0.5"` (`>`, `>=`, `<`, `<=`).
    fn condition(&self, s: &Spanned<String>) -> Result<Condition, ScriptError> {
        let text = s.get_ref().trim();
        let span = s.span();
        for (op, compare) in [
            (">=", Compare::GreaterOrEqual),
            ("<=", Compare::LessOrEqual),
            (">", Compare::Greater),
            ("<", Compare::Less),
        ] {
            if let Some((name, value)) = text.split_once(op) {
                let name = Spanned::new(span.clone(), name.trim().to_string());
                let param = self.param(&name, Some(ParamKind::Float))?;
                let value: f32 = value
                    .trim()
                    .parse()
                    .ok()
                    .filter(|v: &f32| v.is_finite())
                    .ok_or_else(|| {
                        self.err(
                            &span,
                            format!(
                                "condition '{text}': '{}' is not a finite number",
                                value.trim()
                            ),
                        )
                    })?;
                return Ok(Condition::Float {
                    param,
                    compare,
                    value,
                });
            }
        }
        let (name, negated) = match text.strip_prefix('!') {
            Some(n) => (n.trim(), true),
            None => (text, false),
        };
        let name = Spanned::new(span.clone(), name.to_string());
        let param = self.param(&name, None)?;
        match self.params[param.0 as usize].kind {
            ParamKind::Bool => Ok(Condition::Bool {
                param,
                value: !negated,
            }),
            ParamKind::Trigger if !negated => Ok(Condition::Trigger(param)),
            ParamKind::Trigger => Err(self.err(
                &span,
                format!("condition '{text}': a trigger cannot be negated"),
            )),
            ParamKind::Float => Err(self.err(
                &span,
                format!(
                    "condition '{text}': '{}' is a float; compare it (e.g. \"{} > 0.5\")",
                    name.get_ref(),
                    name.get_ref()
                ),
            )),
        }
    }
}

fn kind_name(k: ParamKind) -> &'static str {
    match k {
        ParamKind::Float => "float",
        ParamKind::Bool => "bool",
        ParamKind::Trigger => "trigger",
    }
}

fn words(s: &Spanned<String>) -> (&str, Range<usize>) {
    (s.get_ref().as_str(), s.span())
}

impl CharacterGraph {
    /// Parses `text` (the graph file labelled `file`, in folder `folder`) for `model`.
    pub fn parse(
        file: &str,
        text: &str,
        folder: &Path,
        model: Arc<Model>,
    ) -> Result<CharacterGraph, ScriptError> {
        let src = Source { file, text };
        let spec: GraphFile = toml::from_str(text).map_err(|e| src.toml(&e))?;
        let mut b = Builder {
            src,
            model: &model,
            params: Vec::new(),
            param_spans: Vec::new(),
        };
        // Parameters.
        for p in &spec.parameters {
            let (name, span) = words(&p.name);
            if b.params.iter().any(|q| q.name == name) {
                return Err(b.err(&span, format!("parameter '{name}' is defined twice")));
            }
            let kind = match p.kind.get_ref().as_str() {
                "float" => ParamKind::Float,
                "bool" => ParamKind::Bool,
                "trigger" => ParamKind::Trigger,
                other => {
                    return Err(b.err(
                        &p.kind.span(),
                        format!(
                            "parameter '{name}': type '{other}' (expected float, bool or trigger)"
                        ),
                    ))
                }
            };
            let default = match (&p.default, kind) {
                (None, _) => 0.0,
                (Some(v), ParamKind::Float) => match v.get_ref() {
                    toml::Value::Float(x) => *x as f32,
                    toml::Value::Integer(x) => *x as f32,
                    _ => {
                        return Err(b.err(
                            &v.span(),
                            format!("parameter '{name}': default must be a number"),
                        ))
                    }
                },
                (Some(v), ParamKind::Bool) => match v.get_ref() {
                    toml::Value::Boolean(x) => f32::from(u8::from(*x)),
                    _ => {
                        return Err(b.err(
                            &v.span(),
                            format!("parameter '{name}': default must be true or false"),
                        ))
                    }
                },
                (Some(v), ParamKind::Trigger) => {
                    return Err(b.err(
                        &v.span(),
                        format!("parameter '{name}': a trigger has no default"),
                    ))
                }
            };
            if !default.is_finite() {
                return Err(b.err(
                    &span,
                    format!("parameter '{name}': default {default} is not finite"),
                ));
            }
            b.params.push(ParamDef {
                name: name.to_string(),
                kind,
                default,
            });
            b.param_spans.push(span);
        }
        // Morph poses become clips of a copy of the model.
        let mut model_out = (*model).clone();
        for m in spec.motions.iter().filter(|m| m.kind.get_ref() == "morph") {
            let (name, span) = words(&m.name);
            let bad = |msg: String| b.err(&span, format!("motion '{name}': {msg}"));
            let slot = m
                .slot
                .as_ref()
                .ok_or_else(|| bad("a morph pose needs `slot`".into()))?;
            let s = usize::try_from(*slot.get_ref())
                .ok()
                .and_then(|s| model.morph_slots.get(s).map(|d| (s, d)))
                .ok_or_else(|| {
                    bad(format!(
                        "morph slot {} does not exist ({} slots)",
                        slot.get_ref(),
                        model.morph_slots.len()
                    ))
                })?;
            let weights = m
                .weights
                .as_ref()
                .ok_or_else(|| bad("a morph pose needs `weights`".into()))?;
            if weights.get_ref().len() != s.1.count as usize {
                return Err(bad(format!(
                    "{} weights for morph slot {} of {} targets",
                    weights.get_ref().len(),
                    s.0,
                    s.1.count
                )));
            }
            let mut values = weights.get_ref().clone();
            values.extend_from_within(..);
            let track = MorphWeightsTrack::new(
                name,
                s.0 as u32,
                Interpolation::Linear,
                vec![0.0, 1.0],
                values,
                s.1.count as usize,
            )
            .map_err(|e| bad(e.to_string()))?;
            if model_out.clips.iter().any(|c| c.name == name) {
                return Err(bad("a clip already has this name".into()));
            }
            model_out
                .clips
                .push(Clip::new(name, vec![], vec![], vec![], vec![track]));
        }
        let model = Arc::new(model_out);
        b.model = &model;
        let mut rig = Rig::new(model.clone()).map_err(|e| b.err(&(0..0), e.to_string()))?;
        if let Some(r) = &spec.root_motion {
            let (joint, span) = words(&r.joint);
            let j = model.skeleton.find_by_name(joint).ok_or_else(|| {
                b.err(
                    &span,
                    format!("root_motion: no joint '{joint}' in the skeleton"),
                )
            })?;
            rig.set_root_motion(RootMotionSettings::new(j))
                .map_err(|e| b.err(&span, format!("root_motion: {e}")))?;
        }
        // Clip events (the animator reports them with the character time they fell on).
        let mut per_clip: Vec<Vec<marionette_core::ClipEvent>> =
            vec![Vec::new(); model.clips.len()];
        for e in &spec.events {
            let c = b.clip(&e.clip)?;
            per_clip[c].push(marionette_core::ClipEvent {
                name: e.name.clone(),
                time_secs: *e.time.get_ref(),
            });
        }
        for (c, events) in per_clip.into_iter().enumerate() {
            if events.is_empty() {
                continue;
            }
            let span = spec
                .events
                .iter()
                .find(|e| b.clip(&e.clip).ok() == Some(c))
                .map_or(0..0, |e| e.time.span());
            rig.set_events(c, events).map_err(|e| {
                b.err(
                    &span,
                    format!("event of clip '{}': {e}", model.clips[c].name),
                )
            })?;
        }
        // Blends and blend spaces.
        let mut motions: HashMap<String, MotionInfo> = HashMap::new();
        for m in &spec.motions {
            let (name, span) = words(&m.name);
            let bad = |msg: String| b.err(&span, format!("motion '{name}': {msg}"));
            if motions.contains_key(name) {
                return Err(bad("defined twice".into()));
            }
            let kind = m.kind.get_ref().as_str();
            let one_param = |m: &MotionSpec| -> Result<Vec<Spanned<String>>, ScriptError> {
                let p = m
                    .parameter
                    .as_ref()
                    .ok_or_else(|| bad(format!("a {kind} needs `parameter`")))?;
                b.param(p, Some(ParamKind::Float))?;
                Ok(vec![p.clone()])
            };
            let two_params = |m: &MotionSpec| -> Result<Vec<Spanned<String>>, ScriptError> {
                let p = m
                    .parameters
                    .as_ref()
                    .filter(|p| p.len() == 2)
                    .ok_or_else(|| bad(format!("a {kind} needs `parameters = [\"x\", \"y\"]`")))?;
                for q in p {
                    b.param(q, Some(ParamKind::Float))?;
                }
                Ok(p.clone())
            };
            let (id, params) = match kind {
                "blend" => {
                    let mut clips = Vec::new();
                    for c in &m.clips {
                        clips.push((b.clip(&c.clip)?, *c.weight.get_ref()));
                    }
                    let id = rig
                        .add_blend(name, &clips, m.sync.unwrap_or(false))
                        .map_err(|e| bad(e.to_string()))?;
                    (id, Vec::new())
                }
                "space1d" => {
                    let params = one_param(m)?;
                    let mut points = Vec::new();
                    for p in &m.points {
                        let At::X(x) = p.at.get_ref() else {
                            return Err(b.err(&p.at.span(), format!("motion '{name}': a 1D point is `at = NUMBER`")));
                        };
                        points.push((*x, b.clip(&p.clip)?));
                    }
                    let id = rig.add_blend_space_1d(name, &points).map_err(|e| bad(e.to_string()))?;
                    (id, params)
                }
                "freeform" | "band" | "polar_band" => {
                    let params = two_params(m)?;
                    let mut points = Vec::new();
                    for p in &m.points {
                        let At::Xy([x, y]) = p.at.get_ref() else {
                            return Err(b.err(&p.at.span(), format!("motion '{name}': a 2D point is `at = [X, Y]`")));
                        };
                        points.push((Vec2::new(*x, *y), b.clip(&p.clip)?));
                    }
let space = if kind == "band" {
                        BlendSpace2D::gradient_band(&points)
                    } else if kind == "polar_band" {
                        BlendSpace2D::polar_gradient_band(&points)
                    } else {
                        BlendSpace2D::freeform(&points)
                    }
                    .map_err(|e| bad(e.to_string()))?;
                    let id = rig.add_blend_space_2d(name, space).map_err(|e| bad(e.to_string()))?;
                    (id, params)
                }
                "grid" => {
                    let params = two_params(m)?;
                    let (Some(xs), Some(ys)) = (&m.xs, &m.ys) else {
                        return Err(bad("a grid needs `xs`, `ys` and `cells`".into()));
                    };
                    let mut cells = Vec::new();
                    for c in &m.cells {
                        cells.push(b.clip(c)?);
                    }
                    let space = BlendSpace2D::grid(xs, ys, &cells).map_err(|e| bad(e.to_string()))?;
                    let id = rig.add_blend_space_2d(name, space).map_err(|e| bad(e.to_string()))?;
                    (id, params)
                }
                "morph" => (
                    rig.find(name).map_err(|e| bad(e.to_string()))?,
                    Vec::new(),
                ),
                other => {
                    return Err(b.err(
                        &m.kind.span(),
                        format!("motion '{name}': kind '{other}' (expected blend, space1d, freeform, band, polar_band, grid or morph)"),
                    ))
                }
            };
            motions.insert(name.to_string(), MotionInfo { id, params });
        }
        // Layers and machines.
        if spec.layers.is_empty() {
            return Err(b.err(&(0..0), "a graph needs at least one [[layer]]"));
        }
        let mut layers = Vec::new();
        let mut machines = Vec::new();
        // Spans for the core's places: per machine, state names and transition `from`s.
        let mut state_spans: Vec<Vec<Range<usize>>> = Vec::new();
        let mut transition_spans: Vec<Vec<Range<usize>>> = Vec::new();
        let mut layer_spans = Vec::new();
        for (li, l) in spec.layers.iter().enumerate() {
            let (lname, lspan) = words(&l.name);
            if spec.layers[..li].iter().any(|o| o.name.get_ref() == lname) {
                return Err(b.err(&lspan, format!("layer '{lname}' is defined twice")));
            }
            let mode = l.mode.as_ref().map_or("override", |m| m.get_ref().as_str());
            let weight = l.weight.as_ref().map_or(1.0, |w| *w.get_ref());
            let mask = match &l.mask {
                None => None,
                Some(j) => Some(
                    JointMask::subtree_by_name(&model.skeleton, j.get_ref()).map_err(|_| {
                        b.err(
                            &j.span(),
                            format!(
                                "layer '{lname}': mask: no joint '{}' in the skeleton",
                                j.get_ref()
                            ),
                        )
                    })?,
                ),
            };
            let spec_l = match mode {
                "override" => LayerSpec {
                    mask,
                    ..LayerSpec::base(lname)
                },
                "additive" => LayerSpec::additive(lname, weight, mask),
                other => {
                    let span = l.mode.as_ref().map_or(lspan.clone(), |m| m.span());
                    return Err(b.err(
                        &span,
                        format!("layer '{lname}': mode '{other}' (expected override or additive)"),
                    ));
                }
            };
            let spec_l = LayerSpec { weight, ..spec_l };
            if mode == "override" && !(0.0..=1.0).contains(&weight) {
                let span = l.weight.as_ref().map_or(lspan.clone(), |w| w.span());
                return Err(b.err(
                    &span,
                    format!("layer '{lname}': weight {weight} is outside [0, 1]"),
                ));
            }
            layers.push(spec_l);
            let (flat_states, flat_transitions, entry_name) = flatten(&b, lname, l, &spec.nested)?;
            // States.
            let mut states = Vec::new();
            let mut spans = Vec::new();
            for (flat_name, s) in &flat_states {
                let (sname, sspan) = (flat_name.as_str(), s.name.span());
                let motion_ref = s
                    .motion
                    .as_ref()
                    .expect("flatten keeps states with a motion");
                let at = |span: &Range<usize>, msg: String| {
                    b.err(span, format!("layer '{lname}' state '{sname}': {msg}"))
                };
                if states.iter().any(|o: &StateDef| o.name == sname) {
                    return Err(at(&sspan, "defined twice".into()));
                }
                let (motion, params) = match motion_ref.get_ref() {
                    ClipRef::Name(n) if motions.contains_key(n) => {
                        let info = &motions[n];
                        (info.id, info.params.clone())
                    }
                    _ => (
                        MotionId(b.clip(motion_ref).map_err(|e| ScriptError {
                            message: format!(
                                "layer '{lname}' state '{sname}': {} (nor a [[motion]])",
                                e.message
                            ),
                            ..e
                        })? as u32),
                        Vec::new(),
                    ),
                };
                let drive = match params.as_slice() {
                    [] => Drive::Fixed,
                    [p] => Drive::Space1D(b.param(p, Some(ParamKind::Float))?),
                    [p, q] => Drive::Space2D(
                        b.param(p, Some(ParamKind::Float))?,
                        b.param(q, Some(ParamKind::Float))?,
                    ),
                    _ => Drive::Fixed,
                };
                let play = Play {
                    rate: s.rate.unwrap_or(1.0),
                    loop_mode: match &s.loop_mode {
                        Some(m) => parse_loop(&b.src, m)?,
                        None => LoopMode::Repeat,
                    },
                    start_ratio: s.start.unwrap_or(0.0),
                    ..Play::default()
                };
                if let Some(w) = &s.weight {
                    let v = *w.get_ref();
                    if !v.is_finite() || (mode == "override" && !(0.0..=1.0).contains(&v)) {
                        return Err(at(&w.span(), format!("layer weight {v} is outside [0, 1]")));
                    }
                }
                states.push(StateDef {
                    name: sname.to_string(),
                    motion,
                    play,
                    drive,
                    layer_weight: s.weight.as_ref().map(|w| *w.get_ref()),
                });
                spans.push(sspan);
            }
            let find_state = |n: &Spanned<String>, what: &str| {
                states
                    .iter()
                    .position(|s| &s.name == n.get_ref())
                    .ok_or_else(|| {
                        let names: Vec<&str> = states.iter().map(|s| s.name.as_str()).collect();
                        b.err(
                            &n.span(),
                            format!(
                                "layer '{lname}': {what} '{}' is not a state (states: {})",
                                n.get_ref(),
                                names.join(", ")
                            ),
                        )
                    })
            };
            let entry = find_state(&entry_name, "entry")?;
            let mut transitions = Vec::new();
            let mut tspans = Vec::new();
            for (flat_from, flat_to, t) in &flat_transitions {
                let from = match flat_from {
                    None => None,
                    Some(f) => Some(find_state(f, "from")?),
                };
                let to = find_state(flat_to, "to")?;
                let label = format!(
                    "layer '{lname}' transition {} -> {}",
                    t.from.get_ref(),
                    t.to.get_ref()
                );
                let opt = |s: &Option<Spanned<String>>,
                           what: &str,
                           allowed: &[&str]|
                 -> Result<Option<String>, ScriptError> {
                    match s {
                        None => Ok(None),
                        Some(v) if allowed.contains(&v.get_ref().as_str()) => {
                            Ok(Some(v.get_ref().clone()))
                        }
                        Some(v) => Err(b.err(
                            &v.span(),
                            format!(
                                "{label}: {what} '{}' (expected {})",
                                v.get_ref(),
                                allowed.join(", ")
                            ),
                        )),
                    }
                };
                let curve = match opt(&t.curve, "curve", &["linear", "smoothstep"])?.as_deref() {
                    Some("smoothstep") => FadeCurve::SmoothStep,
                    _ => FadeCurve::Linear,
                };
                let sync = match opt(&t.sync, "sync", &["none", "phase", "markers"])?.as_deref() {
                    Some("phase") => SyncMode::Phase,
                    Some("markers") => SyncMode::Markers,
                    _ => SyncMode::None,
                };
                let secs = t.duration.unwrap_or(0.0);
                let blend = match opt(&t.mode, "mode", &["crossfade", "inertialize"])?.as_deref() {
                    Some("inertialize") => Transition::inertialize(secs),
                    _ => Transition::cross_fade(secs),
                }
                .synced(sync)
                .with_curve(curve);
                let mut conditions = Vec::new();
                for c in &t.when {
                    conditions.push(b.condition(c).map_err(|e| ScriptError {
                        message: format!("{label}: {}", e.message),
                        ..e
                    })?);
                }
                transitions.push(TransitionDef {
                    from,
                    to,
                    conditions,
                    exit_time: t.exit_time,
                    blend,
                    priority: t.priority.unwrap_or(0),
                    interruptible: t.interruptible.unwrap_or(true),
                });
                tspans.push(t.from.span());
            }
            machines.push(MachineDef {
                name: lname.to_string(),
                layer: li,
                states,
                transitions,
                entry,
            });
            state_spans.push(spans);
            transition_spans.push(tspans);
            layer_spans.push(lspan);
        }
        let def = GraphDef::new(&rig, layers.len(), b.params.clone(), machines).map_err(|e| {
            let span = match e.place {
                Place::Graph => 0..0,
                Place::Parameter(i) => b.param_spans[i].clone(),
                Place::Machine(m) => layer_spans[m].clone(),
                Place::State { machine, state } => state_spans[machine][state].clone(),
                Place::Transition {
                    machine,
                    transition,
                } => transition_spans[machine][transition].clone(),
            };
            b.err(&span, e.message)
        })?;
        Ok(CharacterGraph {
            asset: spec.asset.map(|a| folder.join(a.get_ref())),
            rig: Arc::new(rig),
            layers,
            def: Arc::new(def),
        })
    }
}

/// A transition after flattening: from (a state, `None` for any state), to, its spec.
type FlatTransition<'a> = (Option<Spanned<String>>, Spanned<String>, &'a TransitionFile);

/// A layer's flattened states (name, spec) and transitions, and the state its entry leads to.
type Flat<'a> = (
    Vec<(String, &'a StateFile)>,
    Vec<FlatTransition<'a>>,
    Spanned<String>,
);

/// Most levels of machines inside machines (the layer's own counts as none).
pub const MAX_NESTING: usize = 8;

/// A layer's states and transitions with nested machines flattened, at any depth: a state
/// `S` that is machine `M` becomes the states `S/X` for each state `X` of `M` (and
/// `S/X/Y` where `X` is a machine in turn); transitions into `S` enter `M`'s entry (down to
/// a state that plays a motion), transitions out of `S` leave from every state inside `S`,
/// and `M`'s own any-state transitions apply within `M` only.
fn flatten<'a>(
    b: &Builder,
    lname: &str,
    l: &'a LayerFile,
    nested: &'a [NestedFile],
) -> Result<Flat<'a>, ScriptError> {
    let owner = Owner::Layer(lname);
    let mut stack = Vec::new();
    let level = flatten_level(
        b,
        &owner,
        "",
        &l.states,
        &l.transitions,
        &l.entry,
        nested,
        &mut stack,
    )?;
    Ok((
        level.states,
        level.transitions,
        Spanned::new(l.entry.span(), level.entry),
    ))
}

/// Whose states a level holds, for messages.
enum Owner<'a> {
    Layer(&'a str),
    Machine(&'a str),
}

/// One machine's flattened states and transitions, with the state its entry leads to.
struct Level<'a> {
    states: Vec<(String, &'a StateFile)>,
    transitions: Vec<FlatTransition<'a>>,
    /// The flat name of the state (playing a motion) the level's entry leads to.
    entry: String,
}

#[allow(clippy::too_many_arguments)]
fn flatten_level<'a>(
    b: &Builder,
    owner: &Owner<'_>,
    prefix: &str,
    level_states: &'a [StateFile],
    level_transitions: &'a [TransitionFile],
    entry: &Spanned<String>,
    nested: &'a [NestedFile],
    stack: &mut Vec<String>,
) -> Result<Level<'a>, ScriptError> {
    let mut states: Vec<(String, &StateFile)> = Vec::new();
    // Name at this level -> (the flat state entering it leads to, every flat state inside).
    let mut inside: HashMap<String, (String, Vec<String>)> = HashMap::new();
    let mut transitions: Vec<FlatTransition> = Vec::new();
    let spanned = |like: &Spanned<String>, text: String| Spanned::new(like.span(), text);
    let whose = match owner {
        Owner::Layer(n) => format!("layer '{n}'"),
        Owner::Machine(n) => format!("machine '{n}'"),
    };
    for s in level_states {
        let (sname, sspan) = words(&s.name);
        let flat = format!("{prefix}{sname}");
        match (&s.motion, &s.machine) {
            (Some(_), None) => {
                states.push((flat.clone(), s));
                inside.insert(sname.to_string(), (flat.clone(), vec![flat]));
            }
            (None, Some(mname)) => {
                let m = nested
                    .iter()
                    .find(|m| m.name.get_ref() == mname.get_ref())
                    .ok_or_else(|| {
                        b.err(
                            &mname.span(),
                            format!(
                                "{whose} state '{sname}': no [[machine]] '{}'",
                                mname.get_ref()
                            ),
                        )
                    })?;
                if stack.iter().any(|n| n == mname.get_ref()) {
                    return Err(b.err(
                        &mname.span(),
                        format!(
                            "{whose} state '{sname}': machine '{}' contains itself ({} → {})",
                            mname.get_ref(),
                            stack.join(" → "),
                            mname.get_ref()
                        ),
                    ));
                }
                if stack.len() >= MAX_NESTING {
                    return Err(b.err(
                        &mname.span(),
                        format!(
                            "{whose} state '{sname}': machines nest at most {MAX_NESTING} levels deep"
                        ),
                    ));
                }
                stack.push(mname.get_ref().clone());
                let sub = flatten_level(
                    b,
                    &Owner::Machine(mname.get_ref()),
                    &format!("{flat}/"),
                    &m.states,
                    &m.transitions,
                    &m.entry,
                    nested,
                    stack,
                )?;
                stack.pop();
                let names = sub.states.iter().map(|(n, _)| n.clone()).collect();
                states.extend(sub.states);
                transitions.extend(sub.transitions);
                inside.insert(sname.to_string(), (sub.entry, names));
            }
            _ => {
                return Err(b.err(
                    &sspan,
                    format!("{whose} state '{sname}': give either `motion` or `machine`"),
                ))
            }
        }
    }
    let leaves: Vec<String> = states.iter().map(|(n, _)| n.clone()).collect();
    for t in level_transitions {
        let to = match inside.get(t.to.get_ref()) {
            Some((entry, _)) => spanned(&t.to, entry.clone()),
            None => spanned(&t.to, format!("{prefix}{}", t.to.get_ref())),
        };
        if t.from.get_ref() == "*" {
            match owner {
                // The layer's any-state: the core's, from any state.
                Owner::Layer(_) => transitions.push((None, to, t)),
                // A machine's: from each of its states (at any depth) but the target.
                Owner::Machine(_) => {
                    for n in leaves.iter().filter(|n| **n != *to.get_ref()) {
                        transitions.push((Some(spanned(&t.from, n.clone())), to.clone(), t));
                    }
                }
            }
        } else if let Some((_, names)) = inside.get(t.from.get_ref()) {
            for n in names {
                transitions.push((Some(spanned(&t.from, n.clone())), to.clone(), t));
            }
        } else {
            let from = spanned(&t.from, format!("{prefix}{}", t.from.get_ref()));
            transitions.push((Some(from), to, t));
        }
    }
    let Some((entry_flat, _)) = inside.get(entry.get_ref()) else {
        let names: Vec<&str> = level_states
            .iter()
            .map(|s| s.name.get_ref().as_str())
            .collect();
        return Err(b.err(
            &entry.span(),
            match owner {
                Owner::Layer(n) => format!(
                    "layer '{n}': entry '{}' is not a state (states: {})",
                    entry.get_ref(),
                    names.join(", ")
                ),
                Owner::Machine(n) => format!(
                    "machine '{n}': entry '{}' is not one of its states",
                    entry.get_ref()
                ),
            },
        ));
    };
    Ok(Level {
        states,
        transitions,
        entry: entry_flat.clone(),
    })
}
