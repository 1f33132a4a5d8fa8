//! # marionette-script
//!
//! The character files of marionette, read into the core's types:
//!
//! * [`graph`]: a character graph (TOML; the schema is `docs/GRAPHS.md`) — parameters,
//!   layers (mask, mode, weight), blends and 1D / 2D blend spaces, one state machine per
//!   layer, root-motion settings — into a [`marionette_core::Rig`], the animator's layer
//!   specs and a validated [`marionette_core::graph::GraphDef`];
//! * [`inputs`]: a list of timed parameter changes and triggers, so a run is reproducible;
//! * [`run`]: an animator, its graph and the inputs played to any time;
//! * [`timeline`]: a scripted sequence of clips on the global clock (`docs/TIMELINE.md`),
//!   validated, its clips resolved by the caller.
//!
//! Every error is one line, `FILE:LINE: what, naming the layer / state / transition`
//! ([`ScriptError`]). The crate performs no I/O itself: callers pass the text and a label
//! for it.

#![warn(missing_docs)]

mod error;
pub mod graph;
pub mod inputs;
pub mod run;
pub mod timeline;

pub use error::ScriptError;
pub use graph::CharacterGraph;
pub use inputs::{InputEntry, InputValue, Inputs};
pub use run::GraphRun;
