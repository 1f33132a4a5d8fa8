//! `--graph G.toml [--inputs I.toml]`: a character graph drives each page's animator.
//!
//! The graph and its inputs are read once ([`GraphAsset`]); each page plays them with a
//! [`GraphPlay`]: the file's inputs plus the parameter changes the page sends, each
//! recorded at the global time it was made. The pose at any time is
//! `marionette-script`'s [`GraphRun`] moved there, exactly as `marionette sample --graph
//! … --inputs …` moves it, so the recorded inputs ([`GraphPlay::inputs_toml`]) reproduce
//! the page from the command line.

use marionette_core::graph::{Condition, ParamKind};
use marionette_core::Model;
use marionette_script::run::MAX_RUN_SECS;
use marionette_script::{CharacterGraph, GraphRun, InputEntry, InputValue, Inputs};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

/// Most input entries a page may hold (the file's and its own), so a run's replay and the
/// recorded inputs stay small.
pub const MAX_PAGE_INPUTS: usize = 4096;

/// A parameter as the page shows it.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// Name.
    pub name: String,
    /// `float`, `bool` or `trigger`.
    pub kind: &'static str,
    /// Initial value (bools: 0 or 1).
    pub default: f32,
    /// Smallest value of a float's slider: the least of 0, the default, the values its
    /// conditions compare with and its blend-space coordinates.
    pub min: f32,
    /// Largest value of a float's slider (as `min`, at least `min + 1`).
    pub max: f32,
}

/// A layer's state machine as the page lists it.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct MachineInfo {
    /// The layer's name.
    pub layer: String,
    /// Its states (nested machines flattened, `Outer/Inner`).
    pub states: Vec<String>,
}

/// What `/api/asset` says about the graph.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct GraphInfo {
    /// The graph file's name.
    pub file: String,
    /// The inputs file's name, if one was given.
    pub inputs_file: Option<String>,
    /// Parameters, in the file's order.
    pub params: Vec<ParamInfo>,
    /// One machine per layer, bottom first.
    pub machines: Vec<MachineInfo>,
    /// Time of the inputs file's last entry (0 without one), seconds.
    pub inputs_end_secs: f64,
}

/// A graph and its inputs, read for the opened model.
pub struct GraphAsset {
    /// The graph (its rig holds the model and the command line's sync markers).
    pub graph: CharacterGraph,
    /// The inputs file's entries (empty without one).
    pub inputs: Inputs,
    /// The page's description.
    pub info: GraphInfo,
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    )
}

fn read(path: &Path) -> Result<(String, String), String> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{shown}: cannot read ({e})"))?;
    Ok((shown, text))
}

impl GraphAsset {
    /// Reads `graph` (and `inputs`) for `model`; errors are one line naming the file and
    /// line.
    pub fn load(graph: &Path, inputs: Option<&Path>, model: Arc<Model>) -> Result<Self, String> {
        let (shown, text) = read(graph)?;
        let folder = graph.parent().unwrap_or(Path::new("."));
        let parsed =
            CharacterGraph::parse(&shown, &text, folder, model).map_err(|e| e.to_string())?;
        let inputs_read = match inputs {
            Some(path) => {
                let (shown, text) = read(path)?;
                Inputs::parse(&shown, &text, &parsed.def).map_err(|e| e.to_string())?
            }
            None => Inputs::default(),
        };
        // A run must start: the entry states' motions and the layers fit the rig.
        GraphRun::new(parsed.clone(), inputs_read.clone())?;
        let coordinates = blend_space_coordinates(&text);
        let def = &parsed.def;
        let params = def
            .params()
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut lo = 0.0f32.min(p.default);
                let mut hi = 1.0f32.max(p.default);
                let mut widen = |v: f32| {
                    if v.is_finite() {
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                };
                for m in def.machines() {
                    for t in &m.transitions {
                        for c in &t.conditions {
                            if let Condition::Float { param, value, .. } = *c {
                                if usize::from(param.0) == i {
                                    widen(value);
                                }
                            }
                        }
                    }
                }
                for (name, v) in &coordinates {
                    if *name == p.name {
                        widen(*v);
                    }
                }
                ParamInfo {
                    name: p.name.clone(),
                    kind: match p.kind {
                        ParamKind::Float => "float",
                        ParamKind::Bool => "bool",
                        ParamKind::Trigger => "trigger",
                    },
                    default: p.default,
                    min: lo,
                    max: hi.max(lo + 1.0),
                }
            })
            .collect();
        let machines = def
            .machines()
            .iter()
            .map(|m| MachineInfo {
                layer: m.name.clone(),
                states: m.states.iter().map(|s| s.name.clone()).collect(),
            })
            .collect();
        let info = GraphInfo {
            file: file_name(graph),
            inputs_file: inputs.map(file_name),
            params,
            machines,
            inputs_end_secs: inputs_read.end_secs(),
        };
        Ok(GraphAsset {
            graph: parsed,
            inputs: inputs_read,
            info,
        })
    }
}

/// Every (parameter, coordinate) of the file's blend spaces (`parameter` with `points.at`,
/// `parameters` with `points.at[i]`, `xs`, `ys`), for the sliders' ranges.
fn blend_space_coordinates(text: &str) -> Vec<(String, f32)> {
    // Only called on a file the graph parser accepted.
    let Ok(table) = text.parse::<toml::Table>() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    let Some(motions) = table.get("motion").and_then(toml::Value::as_array) else {
        return out;
    };
    for m in motions {
        let points = m.get("points").and_then(toml::Value::as_array);
        if let Some(p) = m.get("parameter").and_then(toml::Value::as_str) {
            for point in points.into_iter().flatten() {
                if let Some(v) = point.get("at").and_then(num) {
                    out.push((p.to_string(), v as f32));
                }
            }
        }
        if let Some(ps) = m.get("parameters").and_then(toml::Value::as_array) {
            for (i, p) in ps.iter().enumerate() {
                let Some(p) = p.as_str() else { continue };
                for point in points.into_iter().flatten() {
                    let at = point.get("at").and_then(toml::Value::as_array);
                    if let Some(v) = at.and_then(|a| a.get(i)).and_then(num) {
                        out.push((p.to_string(), v as f32));
                    }
                }
                let axis = if i == 0 { "xs" } else { "ys" };
                for v in m
                    .get(axis)
                    .and_then(toml::Value::as_array)
                    .into_iter()
                    .flatten()
                {
                    if let Some(v) = num(v) {
                        out.push((p.to_string(), v as f32));
                    }
                }
            }
        }
    }
    out
}

/// A parameter change from the page.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamChange {
    /// A float's new value.
    Float(f32),
    /// A bool's new value.
    Bool(bool),
    /// A trigger fired.
    Fire,
}

/// One machine's state as the page shows it.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct StateInfo {
    /// The layer.
    pub layer: String,
    /// The state (during a transition: the one being left).
    pub state: String,
    /// The transition in flight: its target.
    pub to: Option<String>,
    /// Its progress in `[0, 1)` (time since it started over its duration).
    pub progress: Option<f32>,
}

/// One page's run of the graph.
pub struct GraphPlay {
    graph: Arc<GraphAsset>,
    inputs: Inputs,
    run: GraphRun,
    /// The inputs changed since the run was made.
    stale: bool,
}

impl GraphPlay {
    /// The graph at time 0 under the inputs file's entries.
    pub fn new(graph: Arc<GraphAsset>) -> Result<Self, String> {
        let run = GraphRun::new(graph.graph.clone(), graph.inputs.clone())?;
        Ok(GraphPlay {
            inputs: graph.inputs.clone(),
            graph,
            run,
            stale: false,
        })
    }

    /// Whether `name` is a trigger of the graph.
    #[must_use]
    pub fn is_trigger(&self, name: &str) -> bool {
        let def = &self.graph.graph.def;
        def.find_param(name)
            .is_some_and(|p| def.params()[usize::from(p.0)].kind == ParamKind::Trigger)
    }

    /// The run (its animator holds the pose at the last [`GraphPlay::seek`]).
    #[must_use]
    pub fn run(&self) -> &GraphRun {
        &self.run
    }

    /// The inputs played: the file's, then the page's.
    #[must_use]
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }

    /// Records `change` of parameter `name` at global `t_secs`: inputs after `t_secs`
    /// are dropped (a change made after scrubbing back replaces what followed), and the
    /// run plays the new inputs from the next [`GraphPlay::seek`].
    pub fn set(&mut self, name: &str, change: ParamChange, t_secs: f64) -> Result<(), String> {
        if !(t_secs.is_finite() && (0.0..=MAX_RUN_SECS).contains(&t_secs)) {
            return Err(format!(
                "parameter change at {t_secs} s: must be in [0, {MAX_RUN_SECS}] s"
            ));
        }
        let def = &self.graph.graph.def;
        let id = def
            .find_param(name)
            .ok_or_else(|| format!("the graph has no parameter '{name}'"))?;
        let kind = def.params()[usize::from(id.0)].kind;
        let value = match (kind, change) {
            (ParamKind::Float, ParamChange::Float(v)) if v.is_finite() => InputValue::Float(v),
            (ParamKind::Bool, ParamChange::Bool(b)) => InputValue::Bool(b),
            (ParamKind::Trigger, ParamChange::Fire) => InputValue::Fire,
            (ParamKind::Float, _) => {
                return Err(format!(
                    "parameter '{name}' is a float: send a finite number"
                ))
            }
            (ParamKind::Bool, _) => {
                return Err(format!("parameter '{name}' is a bool: send true or false"))
            }
            (ParamKind::Trigger, _) => {
                return Err(format!(
                    "parameter '{name}' is a trigger: send true to fire it"
                ))
            }
        };
        // Entries are in time order: those kept are a prefix.
        let kept = self
            .inputs
            .entries
            .partition_point(|e| e.time_secs <= t_secs);
        let merges = kept > 0 && {
            let last = &self.inputs.entries[kept - 1];
            last.time_secs == t_secs && last.over_secs == 0.0
        };
        if !merges && kept >= MAX_PAGE_INPUTS {
            return Err(format!(
                "at most {MAX_PAGE_INPUTS} input entries: scrub back to replace some"
            ));
        }
        self.inputs.entries.truncate(kept);
        match self.inputs.entries.last_mut() {
            Some(last) if last.time_secs == t_secs && last.over_secs == 0.0 => {
                match last
                    .changes
                    .iter_mut()
                    .find(|c| c.0 == id && value != InputValue::Fire)
                {
                    Some(c) => c.1 = value,
                    None => last.changes.push((id, value)),
                }
            }
            _ => self.inputs.entries.push(InputEntry {
                time_secs: t_secs,
                changes: vec![(id, value)],
                over_secs: 0.0,
            }),
        }
        self.stale = true;
        Ok(())
    }

    /// Moves the run to global `t_secs` (from time 0 after a change or a jump back).
    pub fn seek(&mut self, t_secs: f64) -> Result<(), String> {
        if self.stale {
            self.run = GraphRun::new(self.graph.graph.clone(), self.inputs.clone())?;
            self.stale = false;
        }
        self.run.seek(t_secs)
    }

    /// Each machine's state now.
    #[must_use]
    pub fn states(&self) -> Vec<StateInfo> {
        let def = &self.graph.graph.def;
        self.run
            .statuses()
            .zip(def.machines())
            .map(|(s, m)| StateInfo {
                layer: m.name.clone(),
                state: m.states[s.state].name.clone(),
                to: s.transition.map(|(to, _)| m.states[to].name.clone()),
                progress: s.transition.map(|(_, p)| p),
            })
            .collect()
    }

    /// Every parameter's value now (bools and triggers 0 or 1).
    #[must_use]
    pub fn values(&self) -> Vec<f32> {
        let instance = self.run.instance();
        (0..self.graph.graph.def.params().len())
            .map(|i| instance.value(marionette_core::graph::ParamId(i as u16)))
            .collect()
    }

    /// The inputs played, as an inputs file (`docs/GRAPHS.md`): `marionette sample FILE
    /// --graph G.toml --inputs` it to reproduce the page.
    #[must_use]
    pub fn inputs_toml(&self) -> String {
        let params = self.graph.graph.def.params();
        let mut out = String::new();
        for e in &self.inputs.entries {
            let _ = writeln!(
                out,
                "[[input]]\ntime = {}",
                toml_float(format!("{:?}", e.time_secs))
            );
            for &(p, v) in &e.changes {
                let name = &params[usize::from(p.0)].name;
                let value = match v {
                    InputValue::Float(x) => toml_float(format!("{x:?}")),
                    InputValue::Bool(b) => b.to_string(),
                    InputValue::Fire => "true".into(),
                };
                let _ = writeln!(out, "{} = {value}", toml_key(name));
            }
            if e.over_secs > 0.0 {
                let _ = writeln!(out, "over = {}", toml_float(format!("{:?}", e.over_secs)));
            }
            out.push('\n');
        }
        out
    }
}

/// A TOML float from Rust's shortest round-trip digits (`{:?}` of an `f32` or `f64`), so
/// it reads back as the same value.
fn toml_float(s: String) -> String {
    if s.contains(['.', 'e', 'E']) || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML key: bare when it can be, else quoted.
fn toml_key(name: &str) -> String {
    let bare = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        name.to_string()
    } else {
        toml::Value::String(name.to_string()).to_string()
    }
}
