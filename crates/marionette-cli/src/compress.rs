//! `marionette compress`: ACL-metric compression of every clip of one or more files.

use crate::load::load;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use marionette_core::compress::{
    compress, guess_units, CompressedAsset, CompressionSettings, ContainerClip, ContainerInfo,
    UNITS_PER_CM_METRES,
};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct CompressArgs {
    /// Files (.gltf, .glb, .bvh) or folders (their .gltf, .glb and .bvh files,
    /// subfolders included).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Only the clip with this name (or index).
    #[arg(long)]
    pub clip: Option<String>,
    /// Error threshold, centimetres (ACL: 0.01).
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub error: f32,
    /// Virtual-vertex shell distance, centimetres (ACL: 3).
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub shell: f32,
    /// Asset units per centimetre. Default: 0.01 for glTF (metres, by the specification);
    /// for BVH guessed from the skeleton's size (a human-sized figure in metres, CMU units
    /// of inch / 0.45 = 0.177165, inches, centimetres or millimetres), and printed.
    #[arg(long, allow_negative_numbers = true)]
    pub units_per_cm: Option<f32>,
    /// Write `.mcc` containers (the skeleton and every compressed clip of a file, readable
    /// by info/sample/render): a file for a single source file, else a folder receiving
    /// `<file stem>.mcc`, mirroring the subfolders of a folder argument.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// One JSON object per clip (one per line) instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// One compressed clip's figures.
struct Row {
    file: String,
    clip: String,
    clip_index: usize,
    /// The asset's length unit and how it was found.
    units: String,
    units_per_cm: f32,
    joints: usize,
    samples: u32,
    raw_bytes: usize,
    /// The source's own key data (times and values), bytes.
    source_key_bytes: usize,
    compressed_bytes: usize,
    ratio: f64,
    /// `source_key_bytes / compressed_bytes`.
    ratio_vs_source: f64,
    max_error_cm: f32,
    p99_error_cm: f32,
    share_under: f32,
    seconds: f64,
}

/// One source file's rows and, with `--out`, its `.mcc` container.
struct FileResult {
    file: String,
    rows: Vec<Row>,
    /// The container's bytes (only with `--out`).
    bytes: Vec<u8>,
    /// Output path for folder output, without `.mcc`.
    out_stem: PathBuf,
}

fn is_source(f: &Path) -> bool {
    matches!(
        f.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("gltf" | "glb" | "bvh")
    )
}

/// The files to compress, each with its output stem (folder arguments: the path below the
/// folder; files: the file stem). Folders are walked depth-first in name order, without
/// following symbolic links to folders.
fn expand(paths: &[PathBuf]) -> Result<Vec<(PathBuf, PathBuf)>, String> {
    let stem_of = |p: &Path| PathBuf::from(p.file_stem().unwrap_or_default());
    let mut files = Vec::new();
    for p in paths {
        if !p.is_dir() {
            files.push((p.clone(), stem_of(p)));
            continue;
        }
        let mut found = Vec::new();
        let mut stack = vec![p.clone()];
        while let Some(dir) = stack.pop() {
            for e in std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))? {
                let e = e.map_err(|e| format!("{}: {e}", dir.display()))?;
                let path = e.path();
                let kind = e
                    .file_type()
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                if kind.is_dir() {
                    stack.push(path);
                } else if path.is_file() && is_source(&path) {
                    found.push(path);
                }
            }
        }
        found.sort();
        for f in found {
            let rel = f.strip_prefix(p).unwrap_or(&f);
            let out = rel.with_file_name(rel.file_stem().unwrap_or_default());
            files.push((f, out));
        }
    }
    Ok(files)
}

/// The unit of an asset: glTF is in metres by its specification; a BVH file does not say,
/// so its unit is guessed from the size of its skeleton ([`guess_units`]). Units per
/// centimetre, and how they were found (for the report).
pub(crate) fn asset_units(asset: &crate::load::Asset) -> (f32, String) {
    if asset.format == "BVH" {
        let g = guess_units(&asset.model.skeleton);
        (
            g.units_per_cm,
            format!(
                "{}, guessed from the skeleton's {:.1}-unit extent (--units-per-cm overrides)",
                g.unit, g.extent_units
            ),
        )
    } else {
        (UNITS_PER_CM_METRES, "metres (glTF)".to_string())
    }
}

/// Units per centimetre of an asset (see [`asset_units`]).
pub(crate) fn asset_units_per_cm(asset: &crate::load::Asset) -> f32 {
    asset_units(asset).0
}

fn compress_file(path: &Path, out_stem: &Path, args: &CompressArgs) -> Result<FileResult, String> {
    let asset = load(path)?;
    let (units_per_cm, units) = match args.units_per_cm {
        Some(u) => (u, format!("{u} units per cm (--units-per-cm)")),
        None => asset_units(&asset),
    };
    let settings = CompressionSettings {
        shell_distance_cm: args.shell,
        error_threshold_cm: args.error,
        units_per_cm,
        ..CompressionSettings::default()
    };
    settings.validate().map_err(|e| e.to_string())?;
    let model = &asset.model;
    let indices: Vec<usize> = match &args.clip {
        Some(name) => vec![model
            .find_clip(name)
            .ok_or_else(|| format!("{}: no clip '{name}'", path.display()))?],
        None => (0..model.clips.len()).collect(),
    };
    let mut clips = Vec::new();
    let rows = indices
        .into_iter()
        .map(|c| {
            let clip = &model.clips[c];
            let start = Instant::now();
            let (compressed, report) = compress(clip, &model.skeleton, &settings)
                .map_err(|e| format!("{} clip {c}: {e}", path.display()))?;
            let seconds = start.elapsed().as_secs_f64();
            if args.out.is_some() {
                let mut entry = ContainerClip::new(clip, compressed, &report);
                if entry.name.is_empty() {
                    entry.name = asset
                        .clip_names
                        .get(c)
                        .cloned()
                        .flatten()
                        .unwrap_or_default();
                }
                clips.push(entry);
            }
            Ok(Row {
                file: path.display().to_string(),
                clip: asset
                    .clip_names
                    .get(c)
                    .cloned()
                    .flatten()
                    .unwrap_or_else(|| format!("#{c}")),
                clip_index: c,
                units: units.clone(),
                units_per_cm,
                joints: model.skeleton.joint_count(),
                samples: report.sample_count,
                raw_bytes: report.raw_bytes,
                source_key_bytes: report.source_key_bytes,
                compressed_bytes: report.compressed_bytes,
                ratio: report.ratio,
                ratio_vs_source: report.ratio_vs_source,
                max_error_cm: report.error.max_cm,
                p99_error_cm: report.error.p99_cm,
                share_under: report.error.share_under_threshold,
                seconds,
            })
        })
        .collect::<Result<Vec<Row>, String>>()?;
    let bytes = if clips.is_empty() {
        Vec::new()
    } else {
        let info = ContainerInfo::new(&settings, asset.format);
        CompressedAsset::for_model(model, info, clips)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .to_bytes()
    };
    Ok(FileResult {
        file: path.display().to_string(),
        rows,
        bytes,
        out_stem: out_stem.to_path_buf(),
    })
}

/// Runs the command.
pub fn run(args: &CompressArgs) -> Result<(), String> {
    // Inputs and --out are checked before any work (and before anything is printed).
    for f in args.files.iter().filter(|f| !f.is_dir()) {
        crate::load::check_input(f, &[])?;
    }
    if let Some(out) = &args.out {
        check_out(out)?;
        let inputs: Vec<&Path> = args.files.iter().map(|f| f.as_path()).collect();
        crate::load::check_not_an_input("--out", out, &inputs)?;
    }
    CompressionSettings {
        shell_distance_cm: args.shell,
        error_threshold_cm: args.error,
        units_per_cm: args.units_per_cm.unwrap_or(UNITS_PER_CM_METRES),
        ..CompressionSettings::default()
    }
    .validate()
    .map_err(|e| e.to_string())?;
    let files = expand(&args.files)?;
    if files.is_empty() {
        return Err("no .gltf, .glb or .bvh files found".into());
    }
    let bar = ProgressBar::new(files.len() as u64);
    if std::io::stderr().is_terminal() {
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} {msg}")
                .map_err(|e| e.to_string())?,
        );
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let results: Vec<Result<FileResult, String>> = files
        .par_iter()
        .map(|(f, out_stem)| {
            let r = compress_file(f, out_stem, args);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut done = Vec::new();
    let mut failures = Vec::new();
    for r in results {
        match r {
            Ok(v) => done.push(v),
            Err(e) => failures.push(e),
        }
    }
    if let Some(out) = &args.out {
        write_outputs(out, &done)?;
    }
    let rows: Vec<&Row> = done.iter().flat_map(|f| &f.rows).collect();
    if args.json {
        for r in &rows {
            let v = serde_json::json!({
                "file": r.file, "clip": r.clip, "clip_index": r.clip_index,
                "units": r.units, "units_per_cm": r.units_per_cm, "joints": r.joints,
                "samples": r.samples, "raw_bytes": r.raw_bytes,
                "source_key_bytes": r.source_key_bytes, "compressed_bytes": r.compressed_bytes,
                "ratio": r.ratio, "ratio_vs_source": r.ratio_vs_source, "max_error_cm": r.max_error_cm, "p99_error_cm": r.p99_error_cm,
                "share_under_threshold": r.share_under, "seconds": r.seconds,
            });
            println!("{v}");
        }
    } else {
        let width = rows
            .iter()
            .map(|r| r.file.chars().count())
            .fold(28, usize::max);
        println!(
            "{:<width$} {:<22} {:>6} {:>7} {:>10} {:>10} {:>10} {:>7} {:>7} {:>9} {:>9} {:>7}",
            "file",
            "clip",
            "joints",
            "samples",
            "raw B",
            "source B",
            "packed B",
            "ratio",
            "vs src",
            "max cm",
            "p99 cm",
            "secs"
        );
        // The paths as given or found under a folder argument, so files of the same name
        // in different folders stay apart.
        for r in &rows {
            let file = &r.file;
            println!(
                "{:<width$} {:<22} {:>6} {:>7} {:>10} {:>10} {:>10} {:>7.2} {:>7.2} {:>9.5} {:>9.5} {:>7.3}",
                file,
                r.clip,
                r.joints,
                r.samples,
                r.raw_bytes,
                r.source_key_bytes,
                r.compressed_bytes,
                r.ratio,
                r.ratio_vs_source,
                r.max_error_cm,
                r.p99_error_cm,
                r.seconds
            );
        }
        let mut files_seen: Vec<&str> = Vec::new();
        for r in &rows {
            if !files_seen.contains(&r.file.as_str()) {
                files_seen.push(&r.file);
                println!("units of {}: {}", r.file, r.units);
            }
        }
        let raw: usize = rows.iter().map(|r| r.raw_bytes).sum();
        let source: usize = rows.iter().map(|r| r.source_key_bytes).sum();
        let packed: usize = rows.iter().map(|r| r.compressed_bytes).sum();
        let max = rows.iter().map(|r| r.max_error_cm).fold(0.0, f32::max);
        println!(
            "total: {} clips, {raw} → {packed} bytes, ratio {:.2} ({:.2} against the source's {source} key bytes), max error {max:.5} cm",
            rows.len(),
            raw as f64 / packed.max(1) as f64,
            source as f64 / packed.max(1) as f64
        );
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(failures.join("; "))
    }
}

/// `--out`: an existing folder, a new folder, or an `.mcc` file in an existing folder.
fn check_out(out: &Path) -> Result<(), String> {
    if out.is_dir() {
        return Ok(());
    }
    if out.exists() {
        return crate::load::check_out_file("--out", out);
    }
    let is_file = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcc"));
    if is_file {
        crate::load::check_out_file("--out", out)
    } else {
        Ok(())
    }
}

fn write_outputs(out: &Path, files: &[FileResult]) -> Result<(), String> {
    let is_file = !out.is_dir()
        && (out.exists()
            || out
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mcc")));
    let files: Vec<&FileResult> = files.iter().filter(|f| !f.bytes.is_empty()).collect();
    if files.len() == 1 && !out.is_dir() {
        return crate::load::write_output(out, &files[0].bytes);
    }
    if is_file {
        return Err(format!(
            "--out {} is a file, but there are {} source files (give a folder)",
            out.display(),
            files.len()
        ));
    }
    let mut seen = std::collections::HashMap::new();
    let mut paths = Vec::with_capacity(files.len());
    for r in &files {
        let mut name = r.out_stem.clone().into_os_string();
        name.push(".mcc");
        let path = out.join(name);
        if let Some(other) = seen.insert(path.clone(), &r.file) {
            return Err(format!(
                "{}: both {other} and {} would be written there",
                path.display(),
                r.file
            ));
        }
        paths.push(path);
    }
    for (r, path) in files.iter().zip(paths) {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        crate::load::write_output(&path, &r.bytes)?;
    }
    Ok(())
}
