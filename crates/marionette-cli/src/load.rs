//! Loading any supported file into a format-neutral [`Asset`].

use marionette_core::{JointIndex, Model};
use std::path::{Path, PathBuf};

/// A node (joint) as the file numbers it.
pub struct NodeInfo {
    /// The file's own index (glTF node index, BVH joint order).
    pub index: usize,
    pub name: Option<String>,
    pub joint: JointIndex,
}

/// A loaded file, whatever its format.
pub struct Asset {
    pub format: &'static str,
    /// Shared with the animators that play it.
    pub model: std::sync::Arc<Model>,
    /// Nodes to report, in the file's order (glTF: those of the default scene).
    pub nodes: Vec<NodeInfo>,
    /// File node index of each mesh instance.
    pub instance_nodes: Vec<usize>,
    /// Display name of each clip (`None` where the file gives none).
    pub clip_names: Vec<Option<String>>,
    /// Channels per clip as the file counts them.
    pub clip_channels: Vec<usize>,
    pub scene_count: usize,
    /// File node count (glTF: all nodes, also those outside the scene).
    pub node_count: usize,
    pub mesh_names: Vec<Option<String>>,
    pub warnings: Vec<String>,
}

/// Model files [`load`] reads.
pub const MODEL_TYPES: &str = ".gltf, .glb, .bvh, .mcc";

/// Further inputs of `info` and `sample`: (extension, as the error lists it).
pub const SHEETS_AND_CACHES: &[(&str, &str)] = &[
    ("json", ".json Aseprite sheets"),
    ("mdd", ".mdd"),
    ("pc2", ".pc2"),
];

/// Further input of `render`.
pub const SHEETS: &[(&str, &str)] = &[("json", ".json Aseprite sheets")];

/// Fails with one line when `path` is missing, a directory, or of a type that neither
/// [`MODEL_TYPES`] nor `also` (further types the command reads) names.
pub fn check_input(path: &Path, also: &[(&str, &str)]) -> Result<(), String> {
    let shown = path.display();
    match std::fs::metadata(path) {
        Err(e) => return Err(format!("{shown}: cannot read ({})", io_reason(&e))),
        Ok(m) if m.is_dir() => {
            return Err(format!("{shown} is a directory, not a file"));
        }
        Ok(_) => {}
    }
    let ext = extension(path);
    if matches!(ext.as_str(), "gltf" | "glb" | "bvh" | "mcc") || also.iter().any(|a| a.0 == ext) {
        return Ok(());
    }
    let mut supported = MODEL_TYPES.to_string();
    for (_, label) in also {
        supported.push_str(", ");
        supported.push_str(label);
    }
    let what = if ext.is_empty() {
        "no file extension".to_string()
    } else {
        format!("unsupported file type '.{ext}'")
    };
    Err(format!("{shown}: {what} (this command reads {supported})"))
}

/// An I/O error without the "(os error N)" tail.
pub fn io_reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default()
}

/// Prefixes `message` with the path unless it already names it.
fn with_path(path: &Path, message: String) -> String {
    let shown = path.display().to_string();
    if message.contains(&shown) {
        message
    } else {
        format!("{shown}: {message}")
    }
}

/// Loads a file, choosing the importer by extension. Errors are one line, naming the path
/// once.
pub fn load(path: &Path) -> Result<Asset, String> {
    check_input(path, &[])?;
    match extension(path).as_str() {
        "gltf" | "glb" => load_gltf(path).map_err(|e| with_path(path, e.to_string())),
        "bvh" => load_bvh(path).map_err(|e| with_path(path, e.to_string())),
        _ => load_mcc(path),
    }
}

/// BVH: nodes are the joints (end sites included, as `<parent>/EndSite`) in file order; one
/// clip named after the file stem (none for `Frames: 0`).
fn load_bvh(path: &Path) -> Result<Asset, marionette_bvh::BvhError> {
    let bvh = marionette_bvh::load(path)?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bvh".into());
    let model = bvh.to_model(&stem)?;
    let nodes = bvh
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| NodeInfo {
            index: i,
            name: Some(j.name.clone()),
            joint: i as JointIndex,
        })
        .collect();
    let clips = model.clips.len();
    Ok(Asset {
        format: "BVH",
        nodes,
        instance_nodes: Vec::new(),
        clip_names: vec![Some(stem); clips],
        clip_channels: vec![bvh.channel_count; clips],
        scene_count: 1,
        node_count: bvh.joints.len(),
        mesh_names: Vec::new(),
        warnings: Vec::new(),
        model: std::sync::Arc::new(model),
    })
}

/// Reads and validates a `.mcc` compressed-clip container, with the container version
/// it was written in. Errors are one line.
pub fn read_mcc_with_version(
    path: &Path,
) -> Result<(marionette_core::compress::CompressedAsset, u16), String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {}", io_reason(&e)))?;
    let asset = marionette_core::compress::CompressedAsset::from_bytes(&bytes)
        .map_err(|e| format!("{shown}: {e}"))?;
    Ok((asset, u16::from_le_bytes([bytes[4], bytes[5]])))
}

/// `.mcc`: nodes are the joints in skeleton order; every clip decoded by the compressed
/// sampler to one LINEAR key per grid sample (see docs/COMPRESSION.md); no meshes.
fn load_mcc(path: &Path) -> Result<Asset, String> {
    let (mcc, _) = read_mcc_with_version(path)?;
    let model = mcc.to_model().map_err(|e| with_path(path, e.to_string()))?;
    let nodes = model
        .skeleton
        .names()
        .iter()
        .enumerate()
        .map(|(i, name)| NodeInfo {
            index: i,
            name: Some(name.clone()),
            joint: i as JointIndex,
        })
        .collect();
    let clip_channels = mcc
        .clips
        .iter()
        .map(|c| c.clip.tracks().len() + c.clip.weight_tracks().len())
        .collect();
    Ok(Asset {
        format: "marionette compressed clip",
        nodes,
        instance_nodes: Vec::new(),
        clip_names: mcc
            .clips
            .iter()
            .map(|c| (!c.name.is_empty()).then(|| c.name.clone()))
            .collect(),
        clip_channels,
        scene_count: 1,
        node_count: model.skeleton.joint_count(),
        mesh_names: Vec::new(),
        warnings: Vec::new(),
        model: std::sync::Arc::new(model),
    })
}

fn load_gltf(path: &Path) -> Result<Asset, marionette_gltf::GltfError> {
    let g = marionette_gltf::load_with_root(path, asset_root())?;
    let nodes = g
        .scene_nodes
        .iter()
        .map(|&n| NodeInfo {
            index: n,
            name: g.node_names[n].clone(),
            joint: g.node_to_joint[n],
        })
        .collect();
    let instance_nodes = (0..g.model.instances.len())
        .map(|i| g.instance_node(i))
        .collect();
    Ok(Asset {
        format: "glTF 2.0",
        nodes,
        instance_nodes,
        clip_names: g.clip_sources.iter().map(|c| c.name.clone()).collect(),
        clip_channels: g.clip_sources.iter().map(|c| c.channels).collect(),
        scene_count: g.scene_count,
        node_count: g.node_names.len(),
        mesh_names: g.mesh_names.clone(),
        warnings: g.warnings.clone(),
        model: std::sync::Arc::new(g.model),
    })
}

static ASSET_ROOT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// `--asset-root DIR`: external files may come from inside `DIR` (an existing folder).
pub fn set_asset_root(dir: &Path) -> Result<(), String> {
    if !dir.is_dir() {
        return Err(format!("--asset-root {} is not a folder", dir.display()));
    }
    let _ = ASSET_ROOT.set(dir.to_path_buf());
    Ok(())
}

/// The `--asset-root` given, if any.
pub fn asset_root() -> Option<&'static Path> {
    ASSET_ROOT.get().map(PathBuf::as_path)
}

/// Fails before any work when `out` cannot be an output file: it is a directory, or its
/// folder does not exist. `flag` names the option in the message (`--out`).
pub fn check_out_file(flag: &str, out: &Path) -> Result<(), String> {
    let shown = out.display();
    if out.is_dir() {
        return Err(format!("{flag} {shown} is a directory; give a file name"));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(format!(
            "{flag} {shown}: the folder {} does not exist",
            parent.display()
        ));
    }
    Ok(())
}

/// Fails when `out` names one of `inputs` (also through a link or another spelling of the
/// path): an output never replaces the file it was made from.
pub fn check_not_an_input(flag: &str, out: &Path, inputs: &[&Path]) -> Result<(), String> {
    let Ok(out_real) = std::fs::canonicalize(out) else {
        return Ok(()); // does not exist yet
    };
    for input in inputs {
        if std::fs::canonicalize(input).is_ok_and(|i| i == out_real) {
            return Err(format!(
                "{flag} {} is the input file {}; choose another name",
                out.display(),
                input.display()
            ));
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically (a temporary file beside it, flushed, then renamed;
/// on failure nothing is left at `path`). Errors say that writing failed.
pub fn write_output(path: &Path, bytes: &[u8]) -> Result<(), String> {
    use std::io::Write;
    let fail = |e: std::io::Error| format!("cannot write {}: {}", path.display(), io_reason(&e));
    marionette_render::write_atomically(
        path,
        |temp| {
            let mut f = std::fs::File::create(temp).map_err(fail)?;
            f.write_all(bytes).map_err(fail)?;
            f.sync_all().map_err(fail)
        },
        fail,
    )
}
