//! `marionette`: inspect and sample animation assets from the command line.

mod bake_cache;
mod bake_sprites;
mod bench;
mod bench_compressed;
mod compress;
mod convert;
mod events;
mod graph_args;
mod ik_spec;
mod info;
mod load;
mod playback_args;
mod pointcache_cmd;
mod render;
mod retarget;
mod sample;
mod sprite_cmd;
mod sprite_render;
mod stats;
mod timeline;
mod view;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "marionette",
    version,
    about = "Inspect, sample and convert character animation assets"
)]
struct Cli {
    /// Folder that a glTF's or a sprite sheet's external files (buffers, images) may be read
    /// from; by default only the asset's own folder (see docs/ROBUSTNESS.md).
    #[arg(long, global = true, value_name = "DIR")]
    asset_root: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Summarize a file: scenes, nodes, skins, meshes, clips.
    Info {
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate the animated state (node transforms, skinned and morphed vertices) at times.
    Sample(sprite_cmd::SampleAll),
    /// List the events a clip fires over a span of global time.
    Events(events::EventsArgs),
    /// Bake a skinned or morphed clip into a PC2 point cache and measure its playback error.
    BakeCache(bake_cache::BakeCacheArgs),
    /// Bytes per second of a clip as per-vertex data, morph weights and skeletal keys, with errors.
    Stats(stats::StatsArgs),
    /// Compress clips under ACL's error metric and report size, ratio and error.
    Compress(compress::CompressArgs),
    /// Render a clip on the GPU to an animated GIF, PNG frames or a contact sheet (a sprite
    /// sheet .json plays its tag into a GIF).
    Render(sprite_render::RenderAll),
    /// Bake a skeletal clip from several view directions into a sprite sheet PNG + Aseprite JSON.
    BakeSprites(bake_sprites::BakeSpritesArgs),
    /// Time the runtime's stages (sampling, blending, local-to-model, skinning, crowds) on a file.
    Bench(bench::BenchArgs),
    /// Write a file as glTF 2.0 binary (.glb): BVH → glTF, .mcc → glTF, glTF re-export.
    Convert(convert::ConvertArgs),
    /// Put a clip from one skeleton onto a glTF character and write the character with the
    /// new clip appended (.glb).
    Retarget(retarget::RetargetArgs),
    /// Serve a local web page that plays the file through the animator (see docs/VIEWER.md).
    View(view::ViewArgs),
}

/// Headless, Mesa's Vulkan loader probes Wayland, and libwayland prints
/// `XDG_RUNTIME_DIR is invalid or not set` when the variable is unset or not an absolute
/// path to a folder. Before any GPU work (and before any thread exists), point it at a
/// private folder of ours (mode 0700) so nothing is printed; a valid value is kept.
fn quiet_runtime_dir() {
    use std::path::Path;
    let valid = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| {
        let d = Path::new(&d);
        d.is_absolute() && d.is_dir()
    });
    if valid {
        return;
    }
    #[cfg(unix)]
    let owner = {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata("/proc/self").map_or_else(|_| std::process::id(), |m| m.uid())
    };
    #[cfg(not(unix))]
    let owner = std::process::id();
    let dir = std::env::temp_dir().join(format!("marionette-runtime-{owner}"));
    let mut builder = std::fs::DirBuilder::new();
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    if (builder.create(&dir).is_ok() || dir.is_dir()) && dir.is_absolute() {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

/// A closed stdout (`marionette … | head`) ends the process quietly, as it does other
/// command-line tools, instead of a panic in `println!` (exit 101).
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: restores the default disposition of SIGPIPE before any thread starts; Rust's
    // runtime set it to "ignore".
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    default_sigpipe();
    let cli = Cli::parse();
    if let Some(root) = &cli.asset_root {
        if let Err(e) = load::set_asset_root(root) {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    }
    if matches!(cli.command, Command::Render(_) | Command::BakeSprites(_)) {
        quiet_runtime_dir();
    }
    let result = match cli.command {
        Command::Info { file, json } => sprite_cmd::run_info(&file, json),
        Command::Sample(args) => sprite_cmd::run_sample(&args),
        Command::BakeCache(args) => bake_cache::run(&args),
        Command::Stats(args) => stats::run(&args),
        Command::Render(args) => sprite_render::run_any(&args),
        Command::BakeSprites(args) => bake_sprites::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Compress(args) => compress::run(&args),
        Command::Events(args) => events::run(&args),
        Command::Convert(args) => convert::run(&args),
        Command::Retarget(args) => retarget::run(&args),
        Command::View(args) => view::run(&args, load::asset_root()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
