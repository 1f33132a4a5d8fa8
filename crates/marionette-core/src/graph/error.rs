//! The graph's error type: every check happens when a graph is built, so evaluation returns
//! no `Result`.

/// What part of a graph an error is about, by index into what was given to
/// [`super::GraphDef::new`] (a file reader maps it back to a line).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Place {
    /// The graph as a whole (or a blend space).
    #[default]
    Graph,
    /// A parameter.
    Parameter(usize),
    /// A layer's machine.
    Machine(usize),
    /// A state of a machine.
    State {
        /// The machine.
        machine: usize,
        /// The state.
        state: usize,
    },
    /// A transition of a machine.
    Transition {
        /// The machine.
        machine: usize,
        /// The transition.
        transition: usize,
    },
}

/// Why a graph (or a 2D blend space) was refused: one line naming the layer, state or
/// transition, and where it lies ([`Place`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct GraphError {
    /// Where the error lies.
    pub place: Place,
    /// What is wrong, naming the layer / state / transition.
    pub message: String,
}

impl GraphError {
    /// An error about the graph as a whole.
    pub(crate) fn new(message: String) -> Self {
        GraphError {
            place: Place::Graph,
            message,
        }
    }

    pub(crate) fn at(place: Place, message: String) -> Self {
        GraphError { place, message }
    }
}
