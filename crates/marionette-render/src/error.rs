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
    NoAdapter {
        /// The wgpu backends that were searched (from `WGPU_BACKEND`, or all).
        backends: String,
        /// Why none matched (wgpu's message, or the `WGPU_ADAPTER_NAME` filter).
        reason: String,
    },
    /// The adapter lacks something the renderer needs.
    #[error("adapter '{adapter}' cannot be used: {reason}")]
    Unsupported {
        /// The adapter's name.
        adapter: String,
        /// What it lacks.
        reason: String,
    },
    /// Creating the device failed.
    #[error("requesting a device from '{adapter}': {reason}")]
    Device {
        /// The adapter's name.
        adapter: String,
        /// wgpu's message.
        reason: String,
    },
    /// A GPU validation or out-of-memory error, with the step that raised it.
    #[error("GPU error while {during}: {reason}")]
    Gpu {
        /// The step that raised it (e.g. "compiling shaders").
        during: String,
        /// wgpu's message.
        reason: String,
    },
    /// The model or an argument cannot be rendered as given.
    #[error("{what}: {reason}")]
    Input {
        /// The model part or argument concerned.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Reading or writing a file.
    #[error("{path}: {source}")]
    Io {
        /// The file being read or written.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// Encoding a GIF or PNG.
    #[error("encoding {path}: {reason}")]
    Encode {
        /// The file being written.
        path: PathBuf,
        /// The encoder's message.
        reason: String,
    },
}

impl RenderError {
    pub(crate) fn input(what: impl Into<String>, reason: impl Into<String>) -> Self {
        RenderError::Input {
            what: what.into(),
            reason: reason.into(),
        }
    }
}
