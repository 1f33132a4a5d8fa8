//! Why a retarget could not be set up.

/// Errors of map building and retargeting; each message is one line naming the joints.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RetargetError {
    #[error("{side} skeleton: no built-in naming convention matched its joints ({joints}); give a map file")]
    /// No convention (and no same-name match) places the skeleton's joints.
    NoConvention {
        /// `"source"` or `"target"`.
        side: &'static str,
        /// The first joint names, for the message.
        joints: String,
    },
    #[error("{what}: {side} joints not found: {joints}")]
    /// A map names joints the skeleton does not have.
    MissingJoints {
        /// Where the names come from (`"map file"`).
        what: String,
        /// `"source"` or `"target"`.
        side: &'static str,
        /// The names not found, comma-separated.
        joints: String,
    },
    #[error("{0}: no target joint could be matched to a source joint")]
    /// A map that pairs nothing.
    NothingMatched(String),
    #[error(
        "the map places no hips: joints {joints} have no counterpart, so the root cannot be placed"
    )]
    /// Core joints (the hips) are not on both sides.
    NoHips {
        /// The joints that could not be placed.
        joints: String,
    },
    #[error("map file: {0}")]
    /// The map file is not valid TOML or not of the expected shape.
    MapFile(String),
    #[error("{side} skeleton: hips '{joint}' are not above the lowest joint at rest, so the hip-height ratio is undefined")]
    /// The hip height (hips above the lowest joint) is not positive.
    HipHeight {
        /// `"source"` or `"target"`.
        side: &'static str,
        /// The hip joint's name.
        joint: String,
    },
    #[error("source clip '{clip}': {reason}")]
    /// The clip does not fit the source skeleton or yields an invalid track.
    Clip {
        /// The clip's name.
        clip: String,
        /// What is wrong.
        reason: String,
    },
}
