//! # marionette-view
//!
//! `marionette view FILE`: a local web page that plays an asset through marionette's own
//! animator. The server (axum on tokio) opens the file once; each page connects over a
//! WebSocket and gets its own [`session::Session`], an animator it configures (clip, rate,
//! loop mode, a blended or cross-faded second clip, root motion) and moves to the global
//! times the page's clock asks for. Each reply is the pose as skinning palettes, morph
//! weights and joint matrices; the page skins in its WebGL2 vertex shader and lights like
//! `marionette render` (its camera and light conventions).
//!
//! Only the opened file and the external files it names are served ([`files`]); the
//! server listens on loopback unless told otherwise. Conventions as in `marionette-core`:
//! metres, seconds, radians, right-handed Y-up, column-major matrices.

#![warn(missing_docs)]

pub mod asset;
pub mod files;
pub mod graph;
pub mod server;
pub mod session;
pub mod web;

pub use asset::{EventSpec, LoadError, MarkerSpec, ViewAsset};

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::Arc;

/// What `marionette view` opens and where it listens.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    /// The asset.
    pub file: PathBuf,
    /// Address to listen on (loopback unless the user named another).
    pub bind: IpAddr,
    /// Port (0: any free one).
    pub port: u16,
    /// Folder external files may come from (default: the asset's folder).
    pub asset_root: Option<PathBuf>,
    /// Events added to every clip.
    pub events: Vec<EventSpec>,
    /// A `.mcc` compressed from one of the file's clips, shown beside it.
    pub compare: Option<PathBuf>,
    /// Sync markers set on clips.
    pub markers: Vec<MarkerSpec>,
    /// A character graph driving the animator (its parameters become the page's controls).
    pub graph: Option<PathBuf>,
    /// The graph's inputs file (timed parameter changes).
    pub inputs: Option<PathBuf>,
}

impl ViewOptions {
    /// `file` on 127.0.0.1, any free port.
    #[must_use]
    pub fn new(file: PathBuf) -> Self {
        ViewOptions {
            file,
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: 0,
            asset_root: None,
            events: Vec::new(),
            compare: None,
            markers: Vec::new(),
            graph: None,
            inputs: None,
        }
    }
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {reason}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        reason: String,
    },
    /// The runtime or the server failed.
    #[error("server: {0}")]
    Server(String),
}

/// Opens the asset (a file that fails to open is served as a page showing its error,
/// which `on_ready` also receives), listens, calls `on_ready(url, load_error)` once
/// listening, and serves until the process ends.
pub fn run(
    options: &ViewOptions,
    on_ready: impl FnOnce(&str, Option<&LoadError>),
) -> Result<(), ViewError> {
    let opened = ViewAsset::open(
        &options.file,
        options.asset_root.as_deref(),
        &options.events,
    )
    .and_then(|mut a| {
        a.set_markers(&options.markers)?;
        if let Some(mcc) = &options.compare {
            a.compare_with(mcc)?;
        }
        if let Some(graph) = &options.graph {
            a.with_graph(graph, options.inputs.as_deref())?;
        }
        Ok(a)
    });
    let (asset, error) = match opened {
        Ok(a) => (a, None),
        Err(e) => (ViewAsset::failed(&options.file, &e), Some(e)),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| ViewError::Server(e.to_string()))?;
    runtime.block_on(async move {
        let addr = SocketAddr::new(options.bind, options.port);
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|e| ViewError::Bind {
                addr,
                reason: e.to_string(),
            })?;
        let local = listener
            .local_addr()
            .map_err(|e| ViewError::Server(e.to_string()))?;
        on_ready(&url_of(local), error.as_ref());
        axum::serve(listener, server::router(Arc::new(asset)))
            .await
            .map_err(|e| ViewError::Server(e.to_string()))
    })
}

/// `http://ADDR:PORT/` (IPv6 in brackets).
#[must_use]
pub fn url_of(addr: SocketAddr) -> String {
    format!("http://{addr}/")
}
