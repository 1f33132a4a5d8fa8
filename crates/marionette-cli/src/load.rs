//! Loading any supported file into a format-neutral [`Asset`].

use marionette_core::{JointIndex, Model};
use std::path::Path;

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
    pub model: Model,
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

/// Loads a file, choosing the importer by extension. Errors are one line.
pub fn load(path: &Path) -> Result<Asset, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let shown = path.display();
    match ext.as_str() {
        "gltf" | "glb" => load_gltf(path).map_err(|e| format!("{shown}: {e}")),
        "bvh" => load_bvh(path).map_err(|e| format!("{shown}: {e}")),
        "mcc" => load_mcc(path),
        other => Err(format!(
            "{shown}: unsupported file type '{other}' (supported: .gltf, .glb, .bvh, .mcc)"
        )),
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
        model,
    })
}

/// Reads and validates a `.mcc` compressed-clip container. Errors are one line.
pub fn read_mcc(path: &Path) -> Result<marionette_core::compress::CompressedAsset, String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    marionette_core::compress::CompressedAsset::from_bytes(&bytes)
        .map_err(|e| format!("{shown}: {e}"))
}

/// `.mcc`: nodes are the joints in skeleton order; one clip, decoded by the compressed
/// sampler to one LINEAR key per grid sample (see docs/COMPRESSION.md); no meshes.
fn load_mcc(path: &Path) -> Result<Asset, String> {
    let mcc = read_mcc(path)?;
    let model = mcc
        .to_model()
        .map_err(|e| format!("{}: {e}", path.display()))?;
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
    let channels = mcc.clip.tracks().len() + mcc.clip.weight_tracks().len();
    Ok(Asset {
        format: "marionette compressed clip",
        nodes,
        instance_nodes: Vec::new(),
        clip_names: vec![(!mcc.clip_name.is_empty()).then(|| mcc.clip_name.clone())],
        clip_channels: vec![channels],
        scene_count: 1,
        node_count: model.skeleton.joint_count(),
        mesh_names: Vec::new(),
        warnings: Vec::new(),
        model,
    })
}

fn load_gltf(path: &Path) -> Result<Asset, marionette_gltf::GltfError> {
    let g = marionette_gltf::load(path)?;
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
        model: g.model,
    })
}
