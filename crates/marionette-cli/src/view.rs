//! `marionette view FILE`: serves a local web page that plays the file through the
//! animator (the server and the page are `marionette-view`).

use clap::Args;
use marionette_view::{EventSpec, MarkerSpec, ViewOptions};
use std::io::Write;
use std::net::IpAddr;
use std::path::PathBuf;

#[derive(Args)]
pub struct ViewArgs {
    /// The asset: .gltf, .glb, .bvh, .mcc, an Aseprite sprite-sheet .json, or an .mdd / .pc2
    /// point cache.
    pub file: PathBuf,
    /// Port to listen on (0: any free port; the URL printed names it).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to listen on (default 127.0.0.1; any other address, e.g. 0.0.0.0, exposes
    /// the page to the network).
    #[arg(long, value_name = "ADDR")]
    pub bind: Option<IpAddr>,
    /// Open the page in the default browser.
    #[arg(long)]
    pub open: bool,
    /// An event on every clip as NAME@SECONDS (clip-local time; repeatable), shown as a
    /// timeline marker and logged when it fires.
    #[arg(long = "event", value_name = "NAME@SECONDS")]
    pub events: Vec<String>,
    /// A .mcc compressed from one of FILE's clips: drawn over it, with the per-joint error
    /// (ACL's metric, cm) as colour and the error curve over the clip.
    #[arg(long, value_name = "X.mcc", conflicts_with = "graph")]
    pub compare: Option<PathBuf>,
    /// A sync marker on one clip as CLIP:NAME@SECONDS (clip name or index, clip-local
    /// time; repeatable), drawn on the timeline.
    #[arg(long = "marker", value_name = "CLIP:NAME@SECONDS")]
    pub markers: Vec<String>,
    /// A character graph (TOML, see docs/GRAPHS.md) drives the animator: its parameters
    /// become sliders, checkboxes and buttons, and the page shows each layer's state.
    #[arg(long, value_name = "G.toml")]
    pub graph: Option<PathBuf>,
    /// Timed parameter changes for --graph (TOML, see docs/GRAPHS.md), played before the
    /// page's own.
    #[arg(long, value_name = "I.toml", requires = "graph")]
    pub inputs: Option<PathBuf>,
}

pub fn run(args: &ViewArgs, asset_root: Option<&std::path::Path>) -> Result<(), String> {
    crate::load::check_input(&args.file, crate::load::SHEETS_AND_CACHES)?;
    let events = args
        .events
        .iter()
        .map(|s| s.parse::<EventSpec>())
        .collect::<Result<Vec<_>, _>>()?;
    let markers = args
        .markers
        .iter()
        .map(|s| s.parse::<MarkerSpec>())
        .collect::<Result<Vec<_>, _>>()?;
    let mut options = ViewOptions::new(args.file.clone());
    options.markers = markers;
    options.graph.clone_from(&args.graph);
    options.inputs.clone_from(&args.inputs);
    options.port = args.port;
    if let Some(bind) = args.bind {
        options.bind = bind;
    }
    options.asset_root = asset_root.map(std::path::Path::to_path_buf);
    options.events = events;
    if let Some(mcc) = &args.compare {
        crate::load::check_input(mcc, &[])?;
        options.compare = Some(mcc.clone());
    }
    let open = args.open;
    marionette_view::run(&options, |url, error| {
        if let Some(e) = error {
            eprintln!("error: {e} (the page shows it)");
        }
        println!("marionette view: {url}");
        let _ = std::io::stdout().flush();
        if open {
            open_browser(url);
        }
    })
    .map_err(|e| e.to_string())
}

/// Best effort: the platform's opener; failure only prints a line.
fn open_browser(url: &str) {
    let opener = if cfg!(target_os = "macos") {
        "open"
    } else if cfg!(windows) {
        "explorer"
    } else {
        "xdg-open"
    };
    if let Err(e) = std::process::Command::new(opener).arg(url).spawn() {
        eprintln!("could not start {opener} ({e}); open {url} yourself");
    }
}
