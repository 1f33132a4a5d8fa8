//! Import errors: each says what is wrong and where.

use std::path::PathBuf;

/// Why a glTF file could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum GltfError {
    /// The `.glb`/`.gltf` file itself could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file that was being read.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The binary GLB header or chunk layout is malformed (truncated, bad magic, chunk lengths).
    #[error("GLB container: {0}")]
    Container(String),
    /// The JSON does not parse, nests too deeply, or does not match the glTF schema.
    #[error("invalid JSON: {0}")]
    Json(String),
    /// The document is not valid glTF 2.x (e.g. missing or non-2.x `asset.version`, failed `gltf` crate validation).
    #[error("glTF validation failed: {0}")]
    Validation(String),
    /// `extensionsRequired` names an extension marionette cannot honour (e.g. Draco, meshopt); holds its name.
    #[error("requires extension {0}, which marionette does not support")]
    UnsupportedExtension(String),
    /// A texture image had to be refused (not merely skipped with a warning).
    #[error("image {index}: {reason}")]
    Image {
        /// glTF image index.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// The data built from accessors (or texture coordinates) would exceed the import size limit.
    #[error("decoded data: {0}")]
    TooLarge(String),
    /// A buffer could not be loaded or is inconsistent (bad URI, missing file, wrong length).
    #[error("buffer {index}: {reason}")]
    Buffer {
        /// glTF buffer index.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// An accessor has the wrong type, component type or count, or runs past its buffer view.
    #[error("accessor {index} ({usage}): {reason}")]
    Accessor {
        /// glTF accessor index.
        index: usize,
        /// What the accessor was being read as (e.g. a primitive attribute or a channel input).
        usage: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A node is invalid: a missing child, mesh or skin, or two parents (the node graph must be a tree).
    #[error("node {node}: {reason}")]
    Node {
        /// glTF node index.
        node: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A mesh primitive is invalid (unsupported mode, missing or mismatched attributes, bad indices).
    #[error("mesh {mesh} primitive {primitive}: {reason}")]
    Primitive {
        /// glTF mesh index.
        mesh: usize,
        /// Primitive index within that mesh.
        primitive: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A mesh as a whole is invalid: morph target counts differ between its primitives or from its default `weights`.
    #[error("mesh {mesh}: {reason}")]
    Mesh {
        /// glTF mesh index.
        mesh: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A skin is invalid: a joint listed twice or missing, or too few or bad inverse bind matrices.
    #[error("skin {skin}: {reason}")]
    Skin {
        /// glTF skin index.
        skin: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// An animation channel or its sampler is invalid (missing target, bad interpolation or key counts).
    #[error("animation {animation} channel {channel}: {reason}")]
    Channel {
        /// glTF animation index.
        animation: usize,
        /// Channel index within that animation.
        channel: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// The node hierarchy could not become a skeleton (e.g. it contains a cycle).
    #[error("node hierarchy: {0}")]
    Hierarchy(#[from] marionette_core::SkeletonError),
    /// `marionette-core` rejected the clip built from an animation.
    #[error("animation {animation}: {source}")]
    Clip {
        /// glTF animation index.
        animation: usize,
        /// Why the clip was rejected.
        source: marionette_core::ClipError,
    },
    /// `marionette-core` rejected the assembled model.
    #[error("model: {0}")]
    Model(#[from] marionette_core::ModelError),
}
