//! Inputs files: timed parameter changes and triggers, so a run of a graph is
//! reproducible.
//!
//! ```toml
//! [[input]]
//! time = 0.5        # seconds since the character spawned; entries in time order
//! speed = 1.2       # a float parameter
//! grounded = false  # a bool parameter
//! jump = true       # a trigger: `true` fires it
//! over = 0.5        # optional: the floats of this entry move there linearly over 0.5 s
//! ```

use marionette_core::graph::{GraphDef, ParamId, ParamKind};
use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

use crate::error::{ScriptError, Source};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InputsFile {
    #[serde(default)]
    input: Vec<BTreeMap<String, Spanned<toml::Value>>>,
}

/// One parameter change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InputValue {
    /// A float parameter's new value.
    Float(f32),
    /// A bool parameter's new value.
    Bool(bool),
    /// A trigger fired.
    Fire,
}

/// Changes at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct InputEntry {
    /// Character time, seconds.
    pub time_secs: f64,
    /// The changes, in the file's key order.
    pub changes: Vec<(ParamId, InputValue)>,
    /// Seconds over which the entry's floats move linearly to their new values (0: at
    /// once).
    pub over_secs: f64,
}

/// A parsed inputs file: entries in non-decreasing time order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Inputs {
    /// The entries.
    pub entries: Vec<InputEntry>,
}

impl Inputs {
    /// Parses `text` (the file labelled `file`) against `graph`'s parameters: every key
    /// but `time` names a parameter, with a value of its type (`true` for a trigger).
    pub fn parse(file: &str, text: &str, graph: &GraphDef) -> Result<Inputs, ScriptError> {
        let src = Source { file, text };
        let spec: InputsFile = toml::from_str(text).map_err(|e| src.toml(&e))?;
        let mut entries: Vec<InputEntry> = Vec::with_capacity(spec.input.len());
        for (i, entry) in spec.input.iter().enumerate() {
            let Some(time) = entry.get("time") else {
                let span = entry.values().next().map_or(0..0, |v| v.span());
                return Err(src.error(&span, format!("input {i}: no `time = SECONDS`")));
            };
            let t = match time.get_ref() {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(x) => *x as f64,
                _ => {
                    return Err(src.error(&time.span(), format!("input {i}: time must be a number")))
                }
            };
            if !(t.is_finite() && t >= 0.0) {
                return Err(src.error(
                    &time.span(),
                    format!("input {i}: time {t} must be finite and >= 0"),
                ));
            }
            if let Some(prev) = entries.last() {
                if t < prev.time_secs {
                    return Err(src.error(
                        &time.span(),
                        format!(
                            "input {i}: time {t} is before the previous entry's {}",
                            prev.time_secs
                        ),
                    ));
                }
            }
            let over_secs = match entry.get("over") {
                None => 0.0,
                Some(v) => match v.get_ref() {
                    toml::Value::Float(x) if x.is_finite() && *x >= 0.0 => *x,
                    toml::Value::Integer(x) if *x >= 0 => *x as f64,
                    _ => {
                        return Err(src.error(
                            &v.span(),
                            format!("input {i}: over must be a number of seconds >= 0"),
                        ))
                    }
                },
            };
            let mut changes = Vec::new();
            for (key, value) in entry
                .iter()
                .filter(|(k, _)| k.as_str() != "time" && k.as_str() != "over")
            {
                let span = value.span();
                let Some(p) = graph.find_param(key) else {
                    let names: Vec<&str> = graph.params().iter().map(|p| p.name.as_str()).collect();
                    return Err(src.error(
                        &span,
                        format!(
                            "input {i} (time {t}): unknown parameter '{key}' (parameters: {})",
                            names.join(", ")
                        ),
                    ));
                };
                let kind = graph.params()[p.0 as usize].kind;
                let v = match (kind, value.get_ref()) {
                    (ParamKind::Float, toml::Value::Float(x)) if x.is_finite() => {
                        InputValue::Float(*x as f32)
                    }
                    (ParamKind::Float, toml::Value::Integer(x)) => InputValue::Float(*x as f32),
                    (ParamKind::Bool, toml::Value::Boolean(b)) => InputValue::Bool(*b),
                    (ParamKind::Trigger, toml::Value::Boolean(true)) => InputValue::Fire,
                    (kind, _) => {
                        let expected = match kind {
                            ParamKind::Float => "a finite number",
                            ParamKind::Bool => "true or false",
                            ParamKind::Trigger => "true (a trigger is fired)",
                        };
                        return Err(src.error(
                            &span,
                            format!("input {i} (time {t}): '{key}' takes {expected}"),
                        ));
                    }
                };
                changes.push((p, v));
            }
            entries.push(InputEntry {
                time_secs: t,
                changes,
                over_secs,
            });
        }
        Ok(Inputs { entries })
    }

    /// The last entry's time (0 without entries).
    #[must_use]
    pub fn end_secs(&self) -> f64 {
        self.entries.last().map_or(0.0, |e| e.time_secs)
    }
}
