//! Import errors: each says what is wrong and where.

use std::path::PathBuf;

/// Why a glTF file could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum GltfError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("GLB container: {0}")]
    Container(String),
    #[error("invalid JSON: {0}")]
    Json(String),
    #[error("glTF validation failed: {0}")]
    Validation(String),
    #[error("requires extension {0}, which marionette does not support")]
    UnsupportedExtension(String),
    #[error("image {index}: {reason}")]
    Image { index: usize, reason: String },
    #[error("decoded data: {0}")]
    TooLarge(String),
    #[error("buffer {index}: {reason}")]
    Buffer { index: usize, reason: String },
    #[error("accessor {index} ({usage}): {reason}")]
    Accessor {
        index: usize,
        usage: String,
        reason: String,
    },
    #[error("node {node}: {reason}")]
    Node { node: usize, reason: String },
    #[error("mesh {mesh} primitive {primitive}: {reason}")]
    Primitive {
        mesh: usize,
        primitive: usize,
        reason: String,
    },
    #[error("mesh {mesh}: {reason}")]
    Mesh { mesh: usize, reason: String },
    #[error("skin {skin}: {reason}")]
    Skin { skin: usize, reason: String },
    #[error("animation {animation} channel {channel}: {reason}")]
    Channel {
        animation: usize,
        channel: usize,
        reason: String,
    },
    #[error("node hierarchy: {0}")]
    Hierarchy(#[from] marionette_core::SkeletonError),
    #[error("animation {animation}: {source}")]
    Clip {
        animation: usize,
        source: marionette_core::ClipError,
    },
    #[error("model: {0}")]
    Model(#[from] marionette_core::ModelError),
}
