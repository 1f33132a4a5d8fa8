//! `marionette convert`: any model file to a glTF 2.0 `.glb` (BVH → glTF, `.mcc` → glTF,
//! glTF re-export).

use crate::load::{self, check_input, check_not_an_input, check_out_file, write_output};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct ConvertArgs {
    /// The file to convert (.bvh, .mcc, .gltf, .glb).
    pub input: PathBuf,
    /// The `.glb` to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Fails unless `out` names a `.glb` file that can be written and is not an input.
pub fn check_glb_out(out: &Path, inputs: &[&Path]) -> Result<(), String> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref() != Some("glb") {
        return Err(format!(
            "--out {}: give a .glb file name (binary glTF is what is written)",
            out.display()
        ));
    }
    check_out_file("--out", out)?;
    check_not_an_input("--out", out, inputs)
}

/// A glTF file as bytes and imported, for re-export.
pub struct GltfSource {
    pub bytes: Vec<u8>,
    pub base: PathBuf,
    pub asset: marionette_gltf::GltfAsset,
}

/// Reads and imports a `.gltf`/`.glb`; errors are one line naming the path.
pub fn read_gltf(path: &Path) -> Result<GltfSource, String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {}", load::io_reason(&e)))?;
    let base = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let asset = marionette_gltf::load_slice_with_root(&bytes, Some(&base), load::asset_root())
        .map_err(|e| format!("{shown}: {e}"))?;
    Ok(GltfSource { bytes, base, asset })
}

/// Re-exports `source` with `clips` appended after its own animations.
pub fn append_clips(
    source: &GltfSource,
    clips: &[marionette_core::Clip],
) -> Result<marionette_gltf::Glb, String> {
    marionette_gltf::append_clips_glb(
        &source.bytes,
        Some(&source.base),
        load::asset_root(),
        &source.asset,
        clips,
    )
    .map_err(|e| e.to_string())
}

pub fn run(args: &ConvertArgs) -> Result<(), String> {
    check_input(&args.input, &[])?;
    check_glb_out(&args.out, &[&args.input])?;
    let ext = args
        .input
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let shown = args.input.display();
    let glb = if ext == "gltf" || ext == "glb" {
        append_clips(&read_gltf(&args.input)?, &[]).map_err(|e| format!("{shown}: {e}"))?
    } else {
        let asset = load::load(&args.input)?;
        let mut clips = asset.model.clips.clone();
        for (clip, name) in clips.iter_mut().zip(&asset.clip_names) {
            if let Some(name) = name {
                clip.name.clone_from(name);
            }
        }
        marionette_gltf::skeleton_glb(&asset.model.skeleton, &clips)
            .map_err(|e| format!("{shown}: {e}"))?
    };
    for w in &glb.warnings {
        eprintln!("warning: {w}");
    }
    write_output(&args.out, &glb.bytes)?;
    println!(
        "wrote {} ({} bytes) from {shown}",
        args.out.display(),
        glb.bytes.len()
    );
    Ok(())
}
