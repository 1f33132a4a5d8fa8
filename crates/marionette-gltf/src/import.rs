//! Builds runtime data from validated glTF JSON and buffers.

use crate::accessor::{self, Expect, FLOAT, FLOAT_OR_NORMALIZED, QUANTIZED, UNSIGNED_INT};
use crate::container;
use crate::error::GltfError;
use glam::{Mat4, Quat, Vec3};
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::animation::{Interpolation as JsonInterpolation, Property};
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;
use gltf::json::Root;
use marionette_core::clip::Track;
use marionette_core::{
    Clip, Influences, Interpolation, JointDef, JointIndex, Mesh, MeshInstance, Model, MorphSlot,
    MorphTarget, Primitive, Skeleton, Skin, Transform,
};
use std::cell::{Cell, RefCell};
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::rc::Rc;

/// Most bytes of accessor data decoded per file (each accessor counted once, however many
/// primitives or channels share it): 256 MiB. Checked from the JSON before allocating.
pub const MAX_DECODED_BYTES: u64 = 256 << 20;
/// Most bytes of accessor data handed to the model per file, counting every use of a
/// shared accessor (each use is copied into its primitive or track): 1 GiB.
pub const MAX_MATERIALIZED_BYTES: u64 = 1 << 30;

/// Extensions that do not change geometry or motion: accepted even when required.
const HARMLESS_EXTENSIONS: &[&str] = &[
    "KHR_mesh_quantization",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_pbrSpecularGlossiness",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_materials_variants",
    "KHR_materials_volume",
    "KHR_materials_clearcoat",
    "KHR_materials_sheen",
    "KHR_materials_iridescence",
    "KHR_materials_anisotropy",
    "KHR_materials_dispersion",
    "KHR_texture_transform",
    "KHR_texture_basisu",
    "KHR_lights_punctual",
    "EXT_texture_webp",
    "EXT_texture_avif",
];

/// Where a clip came from in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipSource {
    /// glTF animation index.
    pub animation: usize,
    /// The animation's `name`, if it has one.
    pub name: Option<String>,
    /// Channels imported.
    pub channels: usize,
    /// Channels skipped (e.g. `KHR_animation_pointer`), with a warning.
    pub skipped_channels: usize,
}

/// An imported glTF file: the runtime model plus the mapping back to glTF indices.
#[derive(Clone, Debug)]
pub struct GltfAsset {
    /// The runtime model: skeleton, meshes, skins and clips.
    pub model: Model,
    /// glTF node index → joint index.
    pub node_to_joint: Vec<JointIndex>,
    /// Joint index → glTF node index.
    pub joint_to_node: Vec<usize>,
    /// glTF node names (`None` where unnamed).
    pub node_names: Vec<Option<String>>,
    /// Default scene index (`None` when the file has no scenes: then every root counts).
    pub scene: Option<usize>,
    /// Number of scenes in the file.
    pub scene_count: usize,
    /// glTF node indices reachable from the default scene, ascending.
    pub scene_nodes: Vec<usize>,
    /// One per clip of `model.clips`.
    pub clip_sources: Vec<ClipSource>,
    /// glTF mesh names (`None` where unnamed).
    pub mesh_names: Vec<Option<String>>,
    /// Things imported with a caveat (unsupported extensions, non-unit keys, …).
    pub warnings: Vec<String>,
    /// The file's `extensionsUsed` list, as written.
    pub extensions_used: Vec<String>,
}

impl GltfAsset {
    /// The glTF node index of a mesh instance.
    #[must_use]
    pub fn instance_node(&self, instance: usize) -> usize {
        self.joint_to_node[self.model.instances[instance].joint as usize]
    }
}

pub fn import(
    bytes: &[u8],
    base_dir: Option<&Path>,
    asset_root: Option<&Path>,
) -> Result<GltfAsset, GltfError> {
    let c = container::split(bytes)?;
    let mut warnings = Vec::new();
    let (root, skipped) = parse_json(c.json, &mut warnings)?;
    let buffers = container::load_buffers(&root, c.bin, base_dir, asset_root)?;
    Importer {
        root: &root,
        buffers: &buffers,
        warnings,
        f32_cache: RefCell::default(),
        u32_cache: RefCell::default(),
        decoded: Cell::new(0),
        materialized: Cell::new(0),
    }
    .build(skipped)
}

/// Parses the JSON, rejects unsupported required extensions and strips channels without a
/// target node (`KHR_animation_pointer`), then lets the `gltf` crate validate indices.
fn parse_json(json: &[u8], warnings: &mut Vec<String>) -> Result<(Root, Vec<usize>), GltfError> {
    let mut value = container::parse_value(json)?;
    if !value.is_object() {
        return Err(GltfError::Json("the top level is not an object".into()));
    }
    match value
        .get("asset")
        .and_then(|a| a.get("version"))
        .and_then(|v| v.as_str())
    {
        Some(v) if v.split('.').next() == Some("2") => {}
        Some(v) => {
            return Err(GltfError::Validation(format!(
                "asset.version is \"{}\": only glTF 2.x is supported",
                v.chars().take(32).collect::<String>()
            )))
        }
        None => {
            return Err(GltfError::Validation(
                "asset.version is missing (glTF 2.x required)".into(),
            ))
        }
    }
    let list = |v: &serde_json::Value, key: &str| -> Vec<String> {
        v.get(key)
            .and_then(|x| x.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|s| s.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default()
    };
    for ext in list(&value, "extensionsRequired") {
        if !HARMLESS_EXTENSIONS.contains(&ext.as_str()) {
            return Err(GltfError::UnsupportedExtension(ext));
        }
    }
    for ext in list(&value, "extensionsUsed") {
        match ext.as_str() {
            "KHR_draco_mesh_compression" | "EXT_meshopt_compression" => warnings.push(format!(
                "{ext} is used but not supported: the uncompressed fallback data is read"
            )),
            "EXT_mesh_gpu_instancing" => warnings.push(format!(
                "{ext} is not supported: only the base mesh of each instanced node is used"
            )),
            _ => {}
        }
    }
    let mut skipped = Vec::new();
    if let Some(anims) = value.get_mut("animations").and_then(|a| a.as_array_mut()) {
        for (a, anim) in anims.iter_mut().enumerate() {
            let mut n = 0;
            if let Some(channels) = anim.get_mut("channels").and_then(|c| c.as_array_mut()) {
                let before = channels.len();
                channels.retain(|ch| ch.get("target").and_then(|t| t.get("node")).is_some());
                n = before - channels.len();
                if n > 0 {
                    warnings.push(format!(
                        "animation {a}: {n} channel(s) without a target node skipped (KHR_animation_pointer is not supported)"
                    ));
                }
            }
            skipped.push(n);
        }
    }
    let root: Root = serde_json::from_value(value).map_err(|e| GltfError::Json(e.to_string()))?;
    // The gltf crate's validation indexes `accessors` with POSITION's index unchecked (and
    // panics): check every attribute index first.
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= root.accessors.len() {
                    return Err(GltfError::Primitive {
                        mesh: m,
                        primitive: p,
                        reason: format!(
                            "attribute {semantic:?} uses accessor {}, which does not exist ({} accessors)",
                            index.value(),
                            root.accessors.len()
                        ),
                    });
                }
            }
        }
    }
    let document = gltf::Document::from_json(root).map_err(|e| match e {
        gltf::Error::Validation(errors) => GltfError::Validation(
            errors
                .iter()
                .take(5)
                .map(|(path, err)| format!("{}: {err}", path.as_str()))
                .collect::<Vec<_>>()
                .join("; "),
        ),
        other => GltfError::Validation(other.to_string()),
    })?;
    Ok((document.into_json(), skipped))
}

struct Importer<'a> {
    root: &'a Root,
    buffers: &'a [Vec<u8>],
    warnings: Vec<String>,
    /// Decoded accessors by index: shared accessors are decoded once.
    f32_cache: RefCell<HashMap<usize, Rc<[f32]>>>,
    u32_cache: RefCell<HashMap<usize, Rc<[u32]>>>,
    /// Bytes decoded so far (against [`MAX_DECODED_BYTES`]).
    decoded: Cell<u64>,
    /// Bytes handed out so far, every use counted (against [`MAX_MATERIALIZED_BYTES`]).
    materialized: Cell<u64>,
}

fn mode_number(mode: Checked<Mode>) -> u32 {
    match mode {
        Checked::Valid(Mode::Points) => 0,
        Checked::Valid(Mode::Lines) => 1,
        Checked::Valid(Mode::LineLoop) => 2,
        Checked::Valid(Mode::LineStrip) => 3,
        Checked::Valid(Mode::TriangleStrip) => 5,
        Checked::Valid(Mode::TriangleFan) => 6,
        _ => 4,
    }
}

fn vec3s(flat: &[f32]) -> Vec<Vec3> {
    flat.chunks_exact(3).map(Vec3::from_slice).collect()
}

impl Importer<'_> {
    /// Counts `bytes` more handed to the model; refuses past [`MAX_MATERIALIZED_BYTES`].
    fn charge_use(&self, bytes: u64, what: &str) -> Result<(), GltfError> {
        let total = self.materialized.get().saturating_add(bytes);
        if total > MAX_MATERIALIZED_BYTES {
            return Err(GltfError::TooLarge(format!(
                "{what} would bring the data built from accessors to {total} bytes, over the limit of {MAX_MATERIALIZED_BYTES} (shared accessors count once per use)"
            )));
        }
        self.materialized.set(total);
        Ok(())
    }

    /// Checks an accessor, charges its size, then decodes it (or reuses the cached decode).
    fn cached<T: Copy>(
        &self,
        index: usize,
        expect: &Expect,
        cache: &RefCell<HashMap<usize, Rc<[T]>>>,
        read: impl FnOnce() -> Result<accessor::Data<T>, GltfError>,
    ) -> Result<accessor::Data<T>, GltfError> {
        let (count, dims) = accessor::check(self.root, index, expect)?;
        let bytes = (count as u64) * (dims as u64) * 4;
        self.charge_use(bytes, &format!("accessor {index} ({})", expect.usage))?;
        if let Some(values) = cache.borrow().get(&index) {
            return Ok(accessor::Data {
                values: values.clone(),
                count,
            });
        }
        let total = self.decoded.get().saturating_add(bytes);
        if total > MAX_DECODED_BYTES {
            return Err(GltfError::Accessor {
                index,
                usage: expect.usage.to_string(),
                reason: format!(
                    "{count} elements decode to {bytes} bytes, bringing the file's decoded accessors to {total}, over the limit of {MAX_DECODED_BYTES}"
                ),
            });
        }
        self.decoded.set(total);
        let data = read()?;
        cache.borrow_mut().insert(index, data.values.clone());
        Ok(data)
    }

    fn f32s(
        &self,
        index: usize,
        usage: &str,
        types: &[Type],
        comps: &[(ComponentType, bool)],
    ) -> Result<accessor::Data<f32>, GltfError> {
        let expect = Expect {
            usage,
            types,
            components: comps,
        };
        self.cached(index, &expect, &self.f32_cache, || {
            accessor::read_f32(self.root, self.buffers, index, &expect)
        })
    }

    fn u32s(&self, index: usize, expect: &Expect) -> Result<accessor::Data<u32>, GltfError> {
        self.cached(index, expect, &self.u32_cache, || {
            accessor::read_u32(self.root, self.buffers, index, expect)
        })
    }

    fn build(mut self, skipped: Vec<usize>) -> Result<GltfAsset, GltfError> {
        let root = self.root;
        let node_count = root.nodes.len();

        // Hierarchy: one parent per node, then a skeleton that re-sorts and rejects cycles.
        let mut parents: Vec<Option<usize>> = vec![None; node_count];
        for (i, node) in root.nodes.iter().enumerate() {
            for child in node.children.iter().flatten() {
                let c = child.value();
                if c >= node_count {
                    return Err(GltfError::Node {
                        node: i,
                        reason: format!("child {c} does not exist"),
                    });
                }
                if let Some(p) = parents[c] {
                    return Err(GltfError::Node {
                        node: c,
                        reason: format!(
                            "has two parents, nodes {p} and {i} (the node graph must be a tree)"
                        ),
                    });
                }
                parents[c] = Some(i);
            }
        }
        let mut defs = Vec::with_capacity(node_count);
        for (i, node) in root.nodes.iter().enumerate() {
            let rest = self.node_transform(i, node)?;
            defs.push(JointDef {
                name: node.name.clone().unwrap_or_else(|| format!("node_{i}")),
                parent: parents[i],
                rest,
            });
        }
        let (skeleton, node_to_joint) = Skeleton::new(&defs)?;
        let mut joint_to_node = vec![0usize; node_count];
        for (node, &joint) in node_to_joint.iter().enumerate() {
            joint_to_node[joint as usize] = node;
        }

        // Default scene.
        let scene = root
            .scene
            .map(|s| s.value())
            .or((!root.scenes.is_empty()).then_some(0));
        let scene_roots: Vec<usize> = match scene {
            Some(s) => {
                let sc = root.scenes.get(s).ok_or_else(|| {
                    GltfError::Validation(format!("default scene {s} does not exist"))
                })?;
                sc.nodes.iter().map(|n| n.value()).collect()
            }
            None => (0..node_count).filter(|&i| parents[i].is_none()).collect(),
        };
        let mut in_scene = vec![false; node_count];
        let mut stack = Vec::new();
        for &r in &scene_roots {
            if r >= node_count {
                return Err(GltfError::Validation(format!(
                    "scene root {r} does not exist"
                )));
            }
            if parents[r].is_some() {
                self.warnings.push(format!("scene root node {r} has a parent; the glTF spec requires scene roots to be roots"));
            }
            stack.push(r);
        }
        while let Some(n) = stack.pop() {
            if in_scene[n] {
                continue;
            }
            in_scene[n] = true;
            stack.extend(root.nodes[n].children.iter().flatten().map(|c| c.value()));
        }
        let scene_nodes: Vec<usize> = (0..node_count).filter(|&i| in_scene[i]).collect();

        let meshes = (0..root.meshes.len())
            .map(|m| self.mesh(m))
            .collect::<Result<Vec<_>, _>>()?;
        let skins = (0..root.skins.len())
            .map(|s| self.skin(s, &node_to_joint, skeleton.joint_count()))
            .collect::<Result<Vec<_>, _>>()?;

        // Mesh instances in node order, with their morph-weight slots.
        let mut instances = Vec::new();
        let mut morph_slots = Vec::new();
        let mut rest_weights = Vec::new();
        let mut slot_of_node = vec![None; node_count];
        for &n in &scene_nodes {
            let node = &root.nodes[n];
            let Some(m) = node.mesh.map(|m| m.value()) else {
                continue;
            };
            let mesh: &Mesh = meshes.get(m).ok_or_else(|| GltfError::Node {
                node: n,
                reason: format!("mesh {m} does not exist"),
            })?;
            let mut skin = node.skin.map(|s| s.value());
            if let Some(s) = skin {
                let skin_data = skins.get(s).ok_or_else(|| GltfError::Node {
                    node: n,
                    reason: format!("skin {s} does not exist"),
                })?;
                for (p, prim) in mesh.primitives.iter().enumerate() {
                    if let Some(inf) = &prim.influences {
                        if let Some((v, j)) = max_weighted_joint(inf, skin_data.joints.len()) {
                            return Err(GltfError::Primitive {
                                mesh: m,
                                primitive: p,
                                reason: format!(
                                    "vertex {v} uses joint {j}, past the {} joints of skin {s} (node {n})",
                                    skin_data.joints.len()
                                ),
                            });
                        }
                    }
                }
                if mesh.primitives.iter().all(|p| p.influences.is_none()) {
                    self.warnings.push(format!("node {n}: has skin {s} but mesh {m} has no JOINTS_0/WEIGHTS_0; drawn unskinned"));
                    skin = None;
                }
            } else if mesh.primitives.iter().any(|p| p.influences.is_some()) {
                self.warnings.push(format!(
                    "node {n}: mesh {m} has joint weights but the node has no skin; drawn rigidly"
                ));
            }
            let targets = mesh.morph_target_count();
            let morph_slot = if targets > 0 {
                let weights = match &node.weights {
                    Some(w) if w.len() != targets => {
                        return Err(GltfError::Node {
                            node: n,
                            reason: format!(
                                "has {} morph weights but mesh {m} has {targets} morph targets",
                                w.len()
                            ),
                        })
                    }
                    Some(w) => w.clone(),
                    None => mesh.default_weights.clone(),
                };
                if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
                    return Err(GltfError::Node {
                        node: n,
                        reason: format!("morph weight {i} is not finite"),
                    });
                }
                morph_slots.push(MorphSlot {
                    joint: node_to_joint[n],
                    offset: rest_weights.len() as u32,
                    count: targets as u32,
                });
                rest_weights.extend_from_slice(&weights);
                slot_of_node[n] = Some(morph_slots.len() - 1);
                Some(morph_slots.len() - 1)
            } else {
                None
            };
            instances.push(MeshInstance {
                joint: node_to_joint[n],
                mesh: m,
                skin,
                morph_slot,
            });
        }

        let mut clips = Vec::new();
        let mut clip_sources = Vec::new();
        for a in 0..root.animations.len() {
            let (clip, source) = self.animation(
                a,
                &node_to_joint,
                &slot_of_node,
                &morph_slots,
                skipped.get(a).copied().unwrap_or(0),
            )?;
            clips.push(clip);
            clip_sources.push(source);
        }

        let model = Model::new(
            skeleton,
            skins,
            meshes,
            instances,
            morph_slots,
            rest_weights,
            clips,
        )?;
        Ok(GltfAsset {
            model,
            node_to_joint,
            joint_to_node,
            node_names: root.nodes.iter().map(|n| n.name.clone()).collect(),
            scene,
            scene_count: root.scenes.len(),
            scene_nodes,
            clip_sources,
            mesh_names: root.meshes.iter().map(|m| m.name.clone()).collect(),
            warnings: self.warnings,
            extensions_used: root.extensions_used.clone(),
        })
    }

    fn node_transform(
        &mut self,
        i: usize,
        node: &gltf::json::Node,
    ) -> Result<Transform, GltfError> {
        let bad = |reason: &str| GltfError::Node {
            node: i,
            reason: reason.to_string(),
        };
        if let Some(m) = node.matrix {
            if m.iter().any(|v| !v.is_finite()) {
                return Err(bad("matrix has a non-finite value"));
            }
            let mat = Mat4::from_cols_array(&m);
            let t = Transform::from_mat4(&mat);
            if !t.is_finite()
                || !t.to_mat4().abs_diff_eq(
                    mat,
                    1e-4 * mat
                        .abs()
                        .to_cols_array()
                        .iter()
                        .fold(1.0f32, |a, &b| a.max(b)),
                )
            {
                if !t.is_finite() {
                    return Err(bad(
                        "matrix cannot be decomposed into translation, rotation and scale",
                    ));
                }
                self.warnings.push(format!(
                    "node {i}: matrix has shear, which TRS cannot hold; it is dropped"
                ));
            }
            return Ok(t);
        }
        let translation = Vec3::from(node.translation.unwrap_or([0.0; 3]));
        let scale = Vec3::from(node.scale.unwrap_or([1.0; 3]));
        let q = node
            .rotation
            .map_or(Quat::IDENTITY, |r| Quat::from_array(r.0));
        if !(translation.is_finite() && scale.is_finite() && q.is_finite()) {
            return Err(bad("translation, rotation or scale has a non-finite value"));
        }
        let len = q.length();
        if !len.is_finite() || !(q / len).is_finite() {
            return Err(bad(
                "rotation is too large to normalize (its length overflows)",
            ));
        }
        if len < 1e-12 {
            return Err(bad("rotation has zero length"));
        }
        if (len - 1.0).abs() > 1e-3 {
            self.warnings
                .push(format!("node {i}: rotation has length {len}; normalized"));
        }
        Ok(Transform {
            translation,
            rotation: q / len,
            scale,
        })
    }

    fn mesh(&mut self, m: usize) -> Result<Mesh, GltfError> {
        let json = &self.root.meshes[m];
        let mut primitives = Vec::with_capacity(json.primitives.len());
        let mut targets = None;
        for (p, prim) in json.primitives.iter().enumerate() {
            let primitive = self.primitive(m, p, prim)?;
            match targets {
                None => targets = Some(primitive.morph_targets.len()),
                Some(t) if t != primitive.morph_targets.len() => {
                    return Err(GltfError::Mesh {
                        mesh: m,
                        reason: format!(
                        "morph target count mismatch: primitive 0 has {t}, primitive {p} has {}",
                        primitive.morph_targets.len()
                    ),
                    })
                }
                Some(_) => {}
            }
            primitives.push(primitive);
        }
        let targets = targets.unwrap_or(0);
        let default_weights = match &json.weights {
            Some(w) if w.len() != targets => {
                return Err(GltfError::Mesh {
                    mesh: m,
                    reason: format!(
                        "morph target count mismatch: {} default weights for {targets} targets",
                        w.len()
                    ),
                })
            }
            Some(w) => w.clone(),
            None => vec![0.0; targets],
        };
        Ok(Mesh {
            name: json.name.clone().unwrap_or_default(),
            primitives,
            default_weights,
        })
    }

    fn primitive(
        &mut self,
        m: usize,
        p: usize,
        prim: &gltf::json::mesh::Primitive,
    ) -> Result<Primitive, GltfError> {
        let bad = |reason: String| GltfError::Primitive {
            mesh: m,
            primitive: p,
            reason,
        };
        let usage = |what: &str| format!("mesh {m} primitive {p} {what}");
        let attr = |s: Semantic| prim.attributes.get(&Checked::Valid(s)).map(|i| i.value());
        let pos_index =
            attr(Semantic::Positions).ok_or_else(|| bad("has no POSITION attribute".into()))?;
        let positions = self.f32s(pos_index, &usage("POSITION"), &[Type::Vec3], QUANTIZED)?;
        let n = positions.count;
        if positions.values.iter().any(|v| !v.is_finite()) {
            return Err(bad("POSITION has a non-finite value".into()));
        }
        let check_count = |what: &str, count: usize| {
            if count == n {
                Ok(())
            } else {
                Err(bad(format!("{what} has {count} elements for {n} vertices")))
            }
        };
        let normals = match attr(Semantic::Normals) {
            Some(i) => {
                let d = self.f32s(i, &usage("NORMAL"), &[Type::Vec3], FLOAT_OR_NORMALIZED)?;
                check_count("NORMAL", d.count)?;
                if d.values.iter().any(|v| !v.is_finite()) {
                    return Err(bad("NORMAL has a non-finite value".into()));
                }
                Some(vec3s(&d.values))
            }
            None => None,
        };
        let indices = match prim.indices.map(|i| i.value()) {
            Some(i) => {
                let d = self.u32s(
                    i,
                    &Expect {
                        usage: &usage("indices"),
                        types: &[Type::Scalar],
                        components: UNSIGNED_INT,
                    },
                )?;
                if let Some((k, &v)) = d.values.iter().enumerate().find(|(_, &v)| v as usize >= n) {
                    return Err(bad(format!("index {k} is {v}, past the {n} vertices")));
                }
                Some(d.values.to_vec())
            }
            None => None,
        };
        // Skin influences: every JOINTS_i/WEIGHTS_i pair, 4 per set.
        let mut sets = 0;
        while attr(Semantic::Joints(sets)).is_some() || attr(Semantic::Weights(sets)).is_some() {
            sets += 1;
        }
        let influences = if sets > 0 {
            let per_vertex = 4 * sets as usize;
            self.charge_use(
                (n as u64) * (per_vertex as u64) * 6,
                &format!("mesh {m} primitive {p} skin influences"),
            )?;
            let mut joints = vec![0u16; n * per_vertex];
            let mut weights = vec![0f32; n * per_vertex];
            for s in 0..sets {
                let (Some(ji), Some(wi)) = (attr(Semantic::Joints(s)), attr(Semantic::Weights(s)))
                else {
                    return Err(bad(format!(
                        "JOINTS_{s} and WEIGHTS_{s} must come together"
                    )));
                };
                let j = self.u32s(
                    ji,
                    &Expect {
                        usage: &usage(&format!("JOINTS_{s}")),
                        types: &[Type::Vec4],
                        components: &[(ComponentType::U8, false), (ComponentType::U16, false)],
                    },
                )?;
                let w = self.f32s(
                    wi,
                    &usage(&format!("WEIGHTS_{s}")),
                    &[Type::Vec4],
                    &[
                        (ComponentType::F32, false),
                        (ComponentType::U8, true),
                        (ComponentType::U16, true),
                    ],
                )?;
                check_count(&format!("JOINTS_{s}"), j.count)?;
                check_count(&format!("WEIGHTS_{s}"), w.count)?;
                for v in 0..n {
                    for k in 0..4 {
                        joints[v * per_vertex + 4 * s as usize + k] = j.values[v * 4 + k] as u16;
                        weights[v * per_vertex + 4 * s as usize + k] = w.values[v * 4 + k];
                    }
                }
            }
            let inf = Influences::new(per_vertex, joints, weights, u16::MAX as usize + 1)
                .map_err(|e| bad(format!("skin weights: {e}")))?;
            if inf.renormalized_vertices > 0 {
                self.warnings.push(format!(
                    "mesh {m} primitive {p}: {} vertices have skin weights that do not sum to 1; renormalized",
                    inf.renormalized_vertices
                ));
            }
            Some(inf)
        } else {
            None
        };
        let mut morph_targets = Vec::new();
        for (t, target) in prim.targets.iter().flatten().enumerate() {
            let read = |index: Option<gltf::json::Index<gltf::json::Accessor>>,
                        what: &str|
             -> Result<Option<Vec<Vec3>>, GltfError> {
                let Some(i) = index else { return Ok(None) };
                let d = self.f32s(
                    i.value(),
                    &usage(&format!("target {t} {what}")),
                    &[Type::Vec3],
                    QUANTIZED,
                )?;
                if d.count != n {
                    return Err(bad(format!(
                        "morph target {t} {what} has {} elements for {n} vertices",
                        d.count
                    )));
                }
                if d.values.iter().any(|v| !v.is_finite()) {
                    return Err(bad(format!(
                        "morph target {t} {what} has a non-finite value"
                    )));
                }
                Ok(Some(vec3s(&d.values)))
            };
            let position_deltas = read(target.positions, "POSITION")?;
            let normal_deltas = read(target.normals, "NORMAL")?;
            morph_targets.push(MorphTarget {
                position_deltas,
                normal_deltas,
            });
        }
        Ok(Primitive {
            positions: vec3s(&positions.values),
            normals,
            indices,
            mode: mode_number(prim.mode),
            influences,
            morph_targets,
        })
    }

    fn skin(
        &mut self,
        s: usize,
        node_to_joint: &[JointIndex],
        joint_count: usize,
    ) -> Result<Skin, GltfError> {
        let json = &self.root.skins[s];
        let bad = |reason: String| GltfError::Skin { skin: s, reason };
        let mut joints = Vec::with_capacity(json.joints.len());
        let mut seen = HashMap::new();
        for (k, j) in json.joints.iter().enumerate() {
            let node = j.value();
            if let Some(first) = seen.insert(node, k) {
                return Err(bad(format!(
                    "joints {first} and {k} are both node {node} (a skin lists each joint once)"
                )));
            }
            let joint = *node_to_joint
                .get(node)
                .ok_or_else(|| bad(format!("joint {k} is node {node}, which does not exist")))?;
            joints.push(joint);
        }
        let ibm = match json.inverse_bind_matrices.map(|i| i.value()) {
            Some(i) => {
                let d = self.f32s(
                    i,
                    &format!("skin {s} inverseBindMatrices"),
                    &[Type::Mat4],
                    FLOAT,
                )?;
                if d.count < joints.len() {
                    return Err(bad(format!(
                        "{} inverse bind matrices for {} joints",
                        d.count,
                        joints.len()
                    )));
                }
                Some(
                    d.values
                        .chunks_exact(16)
                        .take(joints.len())
                        .map(Mat4::from_cols_slice)
                        .collect(),
                )
            }
            None => None,
        };
        Skin::new(
            json.name.clone().unwrap_or_else(|| format!("skin_{s}")),
            joints,
            ibm,
            joint_count,
        )
        .map_err(|e| bad(e.to_string()))
    }

    fn animation(
        &mut self,
        a: usize,
        node_to_joint: &[JointIndex],
        slot_of_node: &[Option<usize>],
        slots: &[MorphSlot],
        skipped: usize,
    ) -> Result<(Clip, ClipSource), GltfError> {
        let json = &self.root.animations[a];
        let (mut translations, mut rotations, mut scales, mut weights) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut targets: HashSet<(usize, u8)> = HashSet::new();
        for (c, channel) in json.channels.iter().enumerate() {
            let bad = |reason: String| GltfError::Channel {
                animation: a,
                channel: c,
                reason,
            };
            let label = format!("animation {a} channel {c}");
            let sampler = json.samplers.get(channel.sampler.value()).ok_or_else(|| {
                bad(format!(
                    "sampler {} does not exist",
                    channel.sampler.value()
                ))
            })?;
            let node = channel.target.node.value();
            let joint = *node_to_joint
                .get(node)
                .ok_or_else(|| bad(format!("targets node {node}, which does not exist")))?;
            let Checked::Valid(path) = channel.target.path else {
                return Err(bad("has an invalid target path".into()));
            };
            let (path_id, path_name) = match path {
                Property::Translation => (0u8, "translation"),
                Property::Rotation => (1, "rotation"),
                Property::Scale => (2, "scale"),
                Property::MorphTargetWeights => (3, "weights"),
            };
            if !targets.insert((node, path_id)) {
                return Err(bad(format!(
                    "targets node {node} {path_name} again (an animation may target each node and path once)"
                )));
            }
            let interpolation = match sampler.interpolation {
                Checked::Valid(JsonInterpolation::Step) => Interpolation::Step,
                Checked::Valid(JsonInterpolation::CubicSpline) => Interpolation::CubicSpline,
                Checked::Valid(JsonInterpolation::Linear) => Interpolation::Linear,
                Checked::Invalid => return Err(bad("has an invalid interpolation".into())),
            };
            let input = self.f32s(
                sampler.input.value(),
                &format!("{label} input"),
                &[Type::Scalar],
                FLOAT,
            )?;
            let keys = input.count;
            let per_key = if interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            let (types, comps): (&[Type], &[(ComponentType, bool)]) = match path {
                Property::Rotation => (&[Type::Vec4], FLOAT_OR_NORMALIZED),
                Property::Translation | Property::Scale => (&[Type::Vec3], QUANTIZED),
                Property::MorphTargetWeights => (&[Type::Scalar], QUANTIZED),
            };
            let output = self.f32s(
                sampler.output.value(),
                &format!("{label} output"),
                types,
                comps,
            )?;
            let width = match path {
                Property::MorphTargetWeights => match slot_of_node.get(node).copied().flatten() {
                    Some(slot) => slots[slot].count as usize,
                    None => {
                        self.warnings.push(format!("{label}: targets the weights of node {node}, which has no morph targets in the scene; skipped"));
                        continue;
                    }
                },
                _ => 1,
            };
            let expected = keys * per_key * width;
            if output.count != expected {
                return Err(bad(format!(
                    "output has {} elements, expected {expected} ({keys} keys{}{})",
                    output.count,
                    if per_key == 3 {
                        " × 3 for CUBICSPLINE"
                    } else {
                        ""
                    },
                    if width > 1 {
                        format!(" × {width} morph targets")
                    } else {
                        String::new()
                    }
                )));
            }
            let clip_err = |source| GltfError::Clip {
                animation: a,
                source,
            };
            let times = input.values.to_vec();
            let v = &output.values;
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("output value {i} is not finite")));
            }
            match path {
                Property::Translation => translations.push(
                    Track::new(&label, joint, interpolation, times, vec3s(v), 1)
                        .map_err(clip_err)?,
                ),
                Property::Scale => scales.push(
                    Track::new(&label, joint, interpolation, times, vec3s(v), 1)
                        .map_err(clip_err)?,
                ),
                Property::Rotation => {
                    let quats: Vec<Quat> = v.chunks_exact(4).map(Quat::from_slice).collect();
                    for (i, q) in quats.iter().enumerate() {
                        if per_key == 3 && i % 3 != 1 {
                            continue;
                        }
                        let len = q.length();
                        if !(len.is_finite() && len > 1e-12 && (*q / len).is_finite()) {
                            return Err(bad(format!(
                                "rotation key {} has length {len}: it cannot be normalized",
                                i / per_key
                            )));
                        }
                    }
                    let worst = quats
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| per_key == 1 || i % 3 == 1)
                        .map(|(_, q)| (q.length() - 1.0).abs())
                        .fold(0.0f32, f32::max);
                    if worst > 1e-4 {
                        self.warnings.push(format!("{label}: rotation keys are up to {worst:.2e} off unit length; normalized"));
                    }
                    rotations.push(
                        Track::new_rotation(&label, joint, interpolation, times, quats)
                            .map_err(clip_err)?,
                    )
                }
                Property::MorphTargetWeights => {
                    let slot = slot_of_node[node].unwrap_or(0) as u32;
                    weights.push(
                        Track::new(&label, slot, interpolation, times, v.to_vec(), width)
                            .map_err(clip_err)?,
                    )
                }
            }
        }
        let channels = translations.len() + rotations.len() + scales.len() + weights.len();
        let name = json.name.clone();
        let clip = Clip::new(
            name.clone().unwrap_or_else(|| format!("animation_{a}")),
            translations,
            rotations,
            scales,
            weights,
        );
        Ok((
            clip,
            ClipSource {
                animation: a,
                name,
                channels,
                skipped_channels: skipped,
            },
        ))
    }
}

/// The first weighted influence whose joint is past `joint_count`: (vertex, joint).
fn max_weighted_joint(inf: &Influences, joint_count: usize) -> Option<(usize, u16)> {
    inf.joints
        .iter()
        .zip(&inf.weights)
        .position(|(&j, &w)| w > 0.0 && j as usize >= joint_count)
        .map(|i| (i / inf.per_vertex, inf.joints[i]))
}
