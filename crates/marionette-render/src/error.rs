//! Renderer errors: each says what failed and where.

use std::path::PathBuf;

/// The hint printed when no GPU adapter can be found.
pub const DRIVER_HINT: &str = "no usable GPU adapter; for a software renderer install Mesa's \
lavapipe Vulkan driver (`apt-get install mesa-vulkan-drivers libvulkan1`) and run with \
WGPU_BACKEND=vulkan";

/// Why rendering failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter matched (or none is installed).
    #[error("{DRIVER_HINT} (backends tried: {backends}; {reason})")]
    NoAdapter { backends: String, reason: String },
    /// The adapter lacks something the renderer needs.
    #[error("adapter '{adapter}' cannot be used: {reason}")]
    Unsupported { adapter: String, reason: String },
    /// Creating the device failed.
    #[error("requesting a device from '{adapter}': {reason}")]
    Device { adapter: String, reason: String },
    /// A GPU validation or out-of-memory error, with the step that raised it.
    #[error("GPU error while {during}: {reason}")]
    Gpu { during: String, reason: String },
    /// The model or an argument cannot be rendered as given.
    #[error("{what}: {reason}")]
    Input { what: String, reason: String },
    /// Reading or writing a file.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Encoding a GIF or PNG.
    #[error("encoding {path}: {reason}")]
    Encode { path: PathBuf, reason: String },
}

impl RenderError {
    pub(crate) fn input(what: impl Into<String>, reason: impl Into<String>) -> Self {
        RenderError::Input {
            what: what.into(),
            reason: reason.into(),
        }
    }
}
