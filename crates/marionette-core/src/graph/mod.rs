//! Character graphs: a state machine per animator layer, driven by parameters a game sets
//! (floats, bools, triggers), and the 2D blend spaces their states may play.
//!
//! ```text
//! GraphDef (shared, validated once): parameters; per layer a machine: states (a clip, an
//!   N-way blend, a 1D or 2D blend space of the Rig) and transitions (conditions, exit
//!   time, duration / curve / sync / inertialization, priority, any-state)
//! GraphInstance (one per character): parameter values, each machine's state and
//!   transition in flight ──update(animator, dt)──▶ Animator::transition / play /
//!   set_blend_parameter(s) at the exact instants, then the animator's update
//! ```
//!
//! The machine drives the [`crate::Animator`] through its commands, so transitions,
//! interruptions (the current output becomes the source: no jump), sync and
//! inertialization are the animator's. See [`instance`] for the order of one update.

mod blend2d;
mod crowd_graph;
mod error;
pub mod instance;
mod machine;
mod params;

pub use blend2d::{BlendSpace2D, POLAR_ANGLE_SCALE};
pub use crowd_graph::{crowd_graph, CrowdGraph};
pub use error::{GraphError, Place};
pub use instance::{GraphInstance, MachineStatus, StateEvent, MAX_STATE_EVENTS};
pub use machine::{
    Drive, GraphDef, MachineDef, StateDef, TransitionDef, MAX_TRANSITIONS_PER_UPDATE,
};
pub use params::{Compare, Condition, ParamDef, ParamId, ParamKind};
