//! glTF 2.0 export: `.glb` files written with `gltf-json`.
//!
//! Two entry points:
//! - [`skeleton_glb`]: a joint hierarchy and its clips (from BVH, a decoded `.mcc`, or a
//!   retargeted clip) as nodes and animations, without meshes;
//! - [`append_clips_glb`]: an existing glTF file re-exported as one `.glb` with its JSON
//!   kept as written (meshes, skins, materials, textures, clips, extensions, extras), all
//!   of its buffers and external images moved into the binary chunk, and new clips appended
//!   after its own animations.
//!
//! Clips are written as they are stored: one sampler per track with its own key times and
//! interpolation (STEP, LINEAR, CUBICSPLINE with its tangents), so the file reads back
//! sample for sample. glTF requires strictly increasing key times; where a track repeats a
//! time (a jump), the later key is moved to the next representable `f32` after it.

use crate::container;
use crate::error::GltfError;
use crate::import::GltfAsset;
use gltf::json;
use gltf::json::validation::{Checked, USize64};
use gltf::json::Index;
use marionette_core::clip::Track;
use marionette_core::{Clip, Interpolation, Skeleton, NO_PARENT};
use std::path::Path;

/// Why a file could not be exported. Messages name the clip, track or file part.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("reading the source glTF: {0}")]
    /// The glTF file being re-exported could not be read.
    Source(#[from] GltfError),
    #[error("clip '{clip}': {reason}")]
    /// A clip does not fit the skeleton or model it is written with.
    Clip {
        /// The clip's name.
        clip: String,
        /// What is wrong.
        reason: String,
    },
    #[error("the .glb would be {bytes} bytes, over the format's 4 GiB limit")]
    /// The output exceeds the GLB container's 32-bit length.
    TooLarge {
        /// Bytes the file would have.
        bytes: u64,
    },
}

/// An exported `.glb` and what could not be written into it.
#[derive(Clone, Debug, Default)]
pub struct Glb {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Parts of the input left out, one line each (e.g. morph-weight tracks of a clip
    /// exported without its meshes).
    pub warnings: Vec<String>,
}

/// The `generator` string written into `asset`.
pub const GENERATOR: &str = concat!("marionette ", env!("CARGO_PKG_VERSION"));

/// Writes `skeleton` as a node tree (one node per joint, named as the joint, with its rest
/// pose as TRS) and each clip as an animation; no meshes. Morph-weight tracks have no node
/// to drive without meshes: they are left out with a warning.
pub fn skeleton_glb(skeleton: &Skeleton, clips: &[Clip]) -> Result<Glb, ExportError> {
    let count = skeleton.joint_count();
    let mut root = json::Root {
        asset: asset(),
        ..Default::default()
    };
    let mut children: Vec<Vec<Index<json::Node>>> = vec![Vec::new(); count];
    let mut roots = Vec::new();
    for (j, &parent) in skeleton.parents().iter().enumerate() {
        if parent == NO_PARENT {
            roots.push(Index::new(j as u32));
        } else {
            children[parent as usize].push(Index::new(j as u32));
        }
    }
    for (j, (rest, kids)) in skeleton.rest_pose().iter().zip(children).enumerate() {
        let q = rest.rotation;
        let t = rest.translation;
        let s = rest.scale;
        root.nodes.push(json::Node {
            name: Some(skeleton.names()[j].clone()),
            children: (!kids.is_empty()).then_some(kids),
            translation: (t != glam::Vec3::ZERO).then(|| t.to_array()),
            rotation: (q != glam::Quat::IDENTITY)
                .then(|| json::scene::UnitQuaternion(q.to_array())),
            scale: (s != glam::Vec3::ONE).then(|| s.to_array()),
            camera: None,
            extensions: None,
            extras: Default::default(),
            matrix: None,
            mesh: None,
            skin: None,
            weights: None,
        });
    }
    root.scenes.push(json::Scene {
        nodes: roots,
        name: None,
        extensions: None,
        extras: Default::default(),
    });
    root.scene = Some(Index::new(0));
    let mut data = BinWriter::default();
    let mut warnings = Vec::new();
    let nodes: Vec<u32> = (0..count as u32).collect();
    for clip in clips {
        if !clip.weights.is_empty() {
            warnings.push(format!(
                "clip '{}': {} morph-weight track(s) left out (no meshes are written)",
                clip.name,
                clip.weights.len()
            ));
        }
        let animation = data.animation(clip, &nodes, &[], &mut root.accessors, 0, 0)?;
        root.animations.push(animation);
    }
    root.buffer_views = std::mem::take(&mut data.views);
    let bin = data.finish();
    if !bin.is_empty() {
        root.buffers.push(json::Buffer {
            byte_length: USize64(bin.len() as u64),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        });
    }
    let text = json::serialize::to_vec(&root).map_err(|e| ExportError::Clip {
        clip: String::new(),
        reason: format!("JSON serialization failed: {e}"),
    })?;
    Ok(Glb {
        bytes: glb_bytes(&text, &bin)?,
        warnings,
    })
}

/// Re-exports the glTF file `source` (`.glb` or `.gltf` bytes; `base_dir` and `asset_root`
/// as for [`crate::load_slice_with_root`]) as one `.glb`, with `clips` appended after its
/// animations. `asset` is the same file imported; clip tracks target its joints and morph
/// slots, which are written as the nodes they came from.
///
/// The JSON is kept as written except for what the single-buffer layout changes: every
/// buffer becomes part of the binary chunk (buffer views are re-pointed), external images
/// are embedded as buffer views, and the new accessors, buffer views and animations are
/// appended.
pub fn append_clips_glb(
    source: &[u8],
    base_dir: Option<&Path>,
    asset_root: Option<&Path>,
    asset: &GltfAsset,
    clips: &[Clip],
) -> Result<Glb, ExportError> {
    let c = container::split(source)?;
    let mut value = container::parse_value(c.json)?;
    let buffers_json = value
        .get("buffers")
        .cloned()
        .unwrap_or(serde_json::Value::Array(Vec::new()));
    let buffer_list: Vec<json::Buffer> = serde_json::from_value(buffers_json)
        .map_err(|e| GltfError::Json(format!("buffers: {e}")))?;
    let buffer_root = json::Root {
        buffers: buffer_list,
        ..Default::default()
    };
    let buffers = container::load_buffers(&buffer_root, c.bin, base_dir, asset_root)?;
    let mut bin = Vec::new();
    let mut starts = Vec::with_capacity(buffers.len());
    for b in &buffers {
        align(&mut bin, 16);
        starts.push(bin.len() as u64);
        bin.extend_from_slice(b);
    }
    let obj = value
        .as_object_mut()
        .ok_or_else(|| GltfError::Json("the top level is not an object".into()))?;
    let mut views = take_array(obj, "bufferViews");
    for (v, view) in views.iter_mut().enumerate() {
        let Some(view) = view.as_object_mut() else {
            return Err(GltfError::Validation(format!("buffer view {v} is not an object")).into());
        };
        let b = view.get("buffer").and_then(|x| x.as_u64()).unwrap_or(0) as usize;
        let start = *starts.get(b).ok_or_else(|| {
            GltfError::Validation(format!("buffer view {v}: buffer {b} does not exist"))
        })?;
        let offset = view.get("byteOffset").and_then(|x| x.as_u64()).unwrap_or(0);
        view.insert("buffer".into(), 0.into());
        view.insert("byteOffset".into(), (start + offset).into());
    }
    // External images move into the binary chunk.
    let mut images = take_array(obj, "images");
    for (i, image) in images.iter_mut().enumerate() {
        let Some(uri) = image.get("uri").and_then(|u| u.as_str()).map(String::from) else {
            continue;
        };
        if uri.starts_with("data:") {
            continue;
        }
        let base = base_dir.ok_or_else(|| GltfError::Image {
            index: i,
            reason: format!("external file '{uri}' but no base folder is known"),
        })?;
        let bytes = container::read_external(
            base,
            asset_root.unwrap_or(base),
            &uri,
            container::MAX_EXTERNAL_IMAGE_BYTES,
            false,
        )
        .map_err(|e| GltfError::Image {
            index: i,
            reason: e.to_string(),
        })?;
        align(&mut bin, 16);
        let start = bin.len();
        bin.extend_from_slice(&bytes);
        let mime = image
            .get("mimeType")
            .and_then(|m| m.as_str())
            .map(String::from)
            .unwrap_or_else(|| mime_from_uri(&uri).to_string());
        let map = image.as_object_mut().expect("images are objects");
        map.remove("uri");
        map.insert("bufferView".into(), views.len().into());
        map.insert("mimeType".into(), mime.into());
        views.push(serde_json::json!({
            "buffer": 0, "byteOffset": start, "byteLength": bytes.len()
        }));
    }
    // New clips: accessors and views appended after the file's own.
    let mut accessors = take_array(obj, "accessors");
    let renormalized = normalize_skin_weights(obj, &accessors, &views, &mut bin);
    let mut animations = take_array(obj, "animations");
    let slot_widths: Vec<usize> = asset
        .model
        .morph_slots
        .iter()
        .map(|s| s.count as usize)
        .collect();
    let nodes: Vec<u32> = asset.joint_to_node.iter().map(|&n| n as u32).collect();
    let slot_nodes: Vec<u32> = asset
        .model
        .morph_slots
        .iter()
        .map(|s| asset.joint_to_node[s.joint as usize] as u32)
        .collect();
    let mut data = BinWriter {
        bin,
        ..Default::default()
    };
    let mut new_accessors = Vec::new();
    for clip in clips {
        clip.check_targets(asset.model.skeleton.joint_count(), &slot_widths)
            .map_err(|e| ExportError::Clip {
                clip: clip.name.clone(),
                reason: e.to_string(),
            })?;
        let animation = data.animation(
            clip,
            &nodes,
            &slot_nodes,
            &mut new_accessors,
            accessors.len() as u32,
            views.len() as u32,
        )?;
        animations.push(serde_json::to_value(&animation).map_err(json_error)?);
    }
    for a in &new_accessors {
        accessors.push(serde_json::to_value(a).map_err(json_error)?);
    }
    for v in std::mem::take(&mut data.views) {
        views.push(serde_json::to_value(&v).map_err(json_error)?);
    }
    let bin = data.finish();
    let mut put = |key: &str, list: Vec<serde_json::Value>| {
        if !list.is_empty() {
            obj.insert(key.into(), serde_json::Value::Array(list));
        }
    };
    put("bufferViews", views);
    put("images", images);
    put("accessors", accessors);
    put("animations", animations);
    obj.remove("buffers");
    if !bin.is_empty() {
        obj.insert(
            "buffers".into(),
            serde_json::json!([{ "byteLength": bin.len() }]),
        );
    }
    let text = serde_json::to_vec(&value).map_err(|e| GltfError::Json(e.to_string()))?;
    let mut warnings = Vec::new();
    if renormalized > 0 {
        warnings.push(format!(
            "{renormalized} vertices had skin weights that do not sum to 1; renormalized (as on import)"
        ));
    }
    Ok(Glb {
        bytes: glb_bytes(&text, &bin)?,
        warnings,
    })
}

/// Where one FLOAT VEC4 accessor's elements lie in the binary chunk: (start, stride, count).
fn float_vec4_layout(
    accessors: &[serde_json::Value],
    views: &[serde_json::Value],
    index: usize,
    bin_len: usize,
) -> Option<(usize, usize, usize)> {
    let a = accessors.get(index)?;
    if a.get("componentType")?.as_u64()? != 5126
        || a.get("type")?.as_str()? != "VEC4"
        || a.get("sparse").is_some()
    {
        return None;
    }
    let view = views.get(a.get("bufferView")?.as_u64()? as usize)?;
    let start = view.get("byteOffset").and_then(|x| x.as_u64()).unwrap_or(0)
        + a.get("byteOffset").and_then(|x| x.as_u64()).unwrap_or(0);
    let stride = view
        .get("byteStride")
        .and_then(|x| x.as_u64())
        .unwrap_or(16);
    let count = a.get("count")?.as_u64()?;
    let end = start + stride * count.checked_sub(1)? + 16;
    (stride >= 16 && end <= bin_len as u64).then_some((
        start as usize,
        stride as usize,
        count as usize,
    ))
}

/// Renormalizes FLOAT skin weights in place so every vertex's weights (over all
/// `WEIGHTS_n` sets of its primitive) sum to 1, as the importer does; a vertex whose
/// weights are all zero gets weight 1 on its first influence. glTF requires normalized
/// weights; some files (RobotExpressive) are off by up to 75 %. Returns the vertices changed.
fn normalize_skin_weights(
    obj: &serde_json::Map<String, serde_json::Value>,
    accessors: &[serde_json::Value],
    views: &[serde_json::Value],
    bin: &mut [u8],
) -> usize {
    let mut done = std::collections::HashSet::new();
    let mut changed = 0;
    let meshes = obj.get("meshes").and_then(|m| m.as_array());
    let primitives = meshes
        .into_iter()
        .flatten()
        .filter_map(|m| m.get("primitives").and_then(|p| p.as_array()))
        .flatten();
    for prim in primitives {
        let Some(attributes) = prim.get("attributes").and_then(|a| a.as_object()) else {
            continue;
        };
        let mut sets: Vec<usize> = Vec::new();
        for n in 0.. {
            match attributes
                .get(&format!("WEIGHTS_{n}"))
                .and_then(|x| x.as_u64())
            {
                Some(i) => sets.push(i as usize),
                None => break,
            }
        }
        if sets.is_empty() || !done.insert(sets.clone()) {
            continue;
        }
        let layouts: Option<Vec<_>> = sets
            .iter()
            .map(|&i| float_vec4_layout(accessors, views, i, bin.len()))
            .collect();
        let Some(layouts) = layouts else { continue };
        let count = layouts.iter().map(|l| l.2).min().unwrap_or(0);
        let read = |bin: &[u8], at: usize| f32::from_le_bytes(bin[at..at + 4].try_into().unwrap());
        for v in 0..count {
            let mut sum = 0.0f64;
            for &(start, stride, _) in &layouts {
                for c in 0..4 {
                    sum += f64::from(read(bin, start + v * stride + 4 * c));
                }
            }
            if (sum - 1.0).abs() <= 2e-7 {
                continue;
            }
            changed += 1;
            for (s, &(start, stride, _)) in layouts.iter().enumerate() {
                for c in 0..4 {
                    let at = start + v * stride + 4 * c;
                    let w = if sum > 0.0 {
                        (f64::from(read(bin, at)) / sum) as f32
                    } else if s == 0 && c == 0 {
                        1.0
                    } else {
                        0.0
                    };
                    bin[at..at + 4].copy_from_slice(&w.to_le_bytes());
                }
            }
        }
    }
    changed
}

fn asset() -> json::Asset {
    json::Asset {
        generator: Some(GENERATOR.into()),
        version: "2.0".into(),
        copyright: None,
        extensions: None,
        extras: Default::default(),
        min_version: None,
    }
}

fn take_array(
    obj: &mut serde_json::Map<String, serde_json::Value>,
    key: &str,
) -> Vec<serde_json::Value> {
    match obj.remove(key) {
        Some(serde_json::Value::Array(a)) => a,
        _ => Vec::new(),
    }
}

fn json_error(e: serde_json::Error) -> ExportError {
    ExportError::Source(GltfError::Json(e.to_string()))
}

fn mime_from_uri(uri: &str) -> &'static str {
    let lower = uri.to_ascii_lowercase();
    if lower.ends_with(".jpg") || lower.ends_with(".jpeg") {
        "image/jpeg"
    } else if lower.ends_with(".webp") {
        "image/webp"
    } else if lower.ends_with(".ktx2") {
        "image/ktx2"
    } else {
        "image/png"
    }
}

fn align(bin: &mut Vec<u8>, to: usize) {
    bin.resize(bin.len().next_multiple_of(to), 0);
}

/// The GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded, omitted
/// when empty).
fn glb_bytes(json_text: &[u8], bin: &[u8]) -> Result<Vec<u8>, ExportError> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let json_len = json_text.len() + pad(json_text.len());
    let bin_len = bin.len() + pad(bin.len());
    let total = 12
        + 8
        + json_len as u64
        + if bin.is_empty() {
            0
        } else {
            8 + bin_len as u64
        };
    if total > u32::MAX as u64 {
        return Err(ExportError::TooLarge { bytes: total });
    }
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_len as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(json_text);
    out.resize(out.len() + pad(json_text.len()), b' ');
    if !bin.is_empty() {
        out.extend_from_slice(&(bin_len as u32).to_le_bytes());
        out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
        out.extend_from_slice(bin);
        out.resize(out.len() + pad(bin.len()), 0);
    }
    Ok(out)
}

/// Accumulates the binary chunk and its buffer views.
#[derive(Default)]
struct BinWriter {
    bin: Vec<u8>,
    views: Vec<json::buffer::View>,
}

impl BinWriter {
    /// The binary chunk, padded to 4 bytes.
    fn finish(mut self) -> Vec<u8> {
        align(&mut self.bin, 4);
        self.bin
    }

    /// Appends `floats` as one buffer view and a FLOAT accessor of `kind` over it; returns
    /// the accessor's index (offset by `accessor_base`). `bounds` adds min/max (required on
    /// animation inputs).
    #[allow(clippy::too_many_arguments)]
    fn floats(
        &mut self,
        floats: &[f32],
        kind: json::accessor::Type,
        components: usize,
        bounds: bool,
        accessors: &mut Vec<json::Accessor>,
        accessor_base: u32,
        view_base: u32,
    ) -> Index<json::Accessor> {
        align(&mut self.bin, 4);
        let start = self.bin.len();
        for f in floats {
            self.bin.extend_from_slice(&f.to_le_bytes());
        }
        let view = view_base + self.views.len() as u32;
        self.views.push(json::buffer::View {
            buffer: Index::new(0),
            byte_length: USize64((floats.len() * 4) as u64),
            byte_offset: Some(USize64(start as u64)),
            byte_stride: None,
            name: None,
            target: None,
            extensions: None,
            extras: Default::default(),
        });
        let (min, max) = if bounds {
            let mut lo = vec![f32::INFINITY; components];
            let mut hi = vec![f32::NEG_INFINITY; components];
            for chunk in floats.chunks(components) {
                for (c, &v) in chunk.iter().enumerate() {
                    lo[c] = lo[c].min(v);
                    hi[c] = hi[c].max(v);
                }
            }
            (Some(lo.into()), Some(hi.into()))
        } else {
            (None, None)
        };
        let index = accessor_base + accessors.len() as u32;
        accessors.push(json::Accessor {
            buffer_view: Some(Index::new(view)),
            byte_offset: None,
            count: USize64((floats.len() / components) as u64),
            component_type: Checked::Valid(json::accessor::GenericComponentType(
                json::accessor::ComponentType::F32,
            )),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        });
        Index::new(index)
    }

    /// One animation for `clip`: a sampler and a channel per track. `nodes[j]` is the node
    /// of joint `j`; `slot_nodes[s]` the node of morph slot `s`.
    fn animation(
        &mut self,
        clip: &Clip,
        nodes: &[u32],
        slot_nodes: &[u32],
        accessors: &mut Vec<json::Accessor>,
        accessor_base: u32,
        view_base: u32,
    ) -> Result<json::Animation, ExportError> {
        use json::accessor::Type;
        use json::animation::Property;
        let mut animation = json::Animation {
            name: (!clip.name.is_empty()).then(|| clip.name.clone()),
            channels: Vec::new(),
            samplers: Vec::new(),
            extensions: None,
            extras: Default::default(),
        };
        let node_of = |target: u32, list: &[u32], what: &str| {
            list.get(target as usize)
                .copied()
                .ok_or_else(|| ExportError::Clip {
                    clip: clip.name.clone(),
                    reason: format!(
                        "a track targets {what} {target}, but there are {}",
                        list.len()
                    ),
                })
        };
        let mut push = |this: &mut Self,
                        times: &[f32],
                        values: Vec<f32>,
                        kind: Type,
                        components: usize,
                        interpolation: Interpolation,
                        node: u32,
                        path: Property| {
            let times = strictly_increasing(times);
            let input = this.floats(
                &times,
                Type::Scalar,
                1,
                true,
                accessors,
                accessor_base,
                view_base,
            );
            let output = this.floats(
                &values,
                kind,
                components,
                false,
                accessors,
                accessor_base,
                view_base,
            );
            let sampler = animation.samplers.len() as u32;
            animation.samplers.push(json::animation::Sampler {
                input,
                output,
                interpolation: Checked::Valid(match interpolation {
                    Interpolation::Step => json::animation::Interpolation::Step,
                    Interpolation::Linear => json::animation::Interpolation::Linear,
                    Interpolation::CubicSpline => json::animation::Interpolation::CubicSpline,
                }),
                extensions: None,
                extras: Default::default(),
            });
            animation.channels.push(json::animation::Channel {
                sampler: Index::new(sampler),
                target: json::animation::Target {
                    node: Index::new(node),
                    path: Checked::Valid(path),
                    extensions: None,
                    extras: Default::default(),
                },
                extensions: None,
                extras: Default::default(),
            });
        };
        let vec3s = |t: &Track<glam::Vec3>| t.values.iter().flat_map(|v| v.to_array()).collect();
        for t in &clip.translations {
            let node = node_of(t.target, nodes, "joint")?;
            push(
                self,
                &t.times,
                vec3s(t),
                Type::Vec3,
                3,
                t.interpolation,
                node,
                Property::Translation,
            );
        }
        for t in &clip.rotations {
            let node = node_of(t.target, nodes, "joint")?;
            let values = t.values.iter().flat_map(|q| q.to_array()).collect();
            push(
                self,
                &t.times,
                values,
                Type::Vec4,
                4,
                t.interpolation,
                node,
                Property::Rotation,
            );
        }
        for t in &clip.scales {
            let node = node_of(t.target, nodes, "joint")?;
            push(
                self,
                &t.times,
                vec3s(t),
                Type::Vec3,
                3,
                t.interpolation,
                node,
                Property::Scale,
            );
        }
        if !slot_nodes.is_empty() {
            for t in &clip.weights {
                let node = node_of(t.target, slot_nodes, "morph slot")?;
                push(
                    self,
                    &t.times,
                    t.values.clone(),
                    Type::Scalar,
                    1,
                    t.interpolation,
                    node,
                    Property::MorphTargetWeights,
                );
            }
        }
        Ok(animation)
    }
}

/// Key times made strictly increasing: a time not above its predecessor becomes the next
/// representable `f32` after it (times are finite and non-negative on entry).
fn strictly_increasing(times: &[f32]) -> Vec<f32> {
    let mut out = times.to_vec();
    for k in 1..out.len() {
        if out[k] <= out[k - 1] {
            out[k] = next_after(out[k - 1]);
        }
    }
    out
}

fn next_after(t: f32) -> f32 {
    if t == 0.0 {
        f32::from_bits(1)
    } else {
        f32::from_bits(t.to_bits() + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_times_become_strictly_increasing() {
        let t = strictly_increasing(&[0.0, 0.0, 0.5, 0.5, 0.5, 1.0]);
        assert!(t.windows(2).all(|w| w[0] < w[1]), "{t:?}");
        assert_eq!(t[2], 0.5);
        assert_eq!(t[5], 1.0);
    }

    #[test]
    fn glb_chunks_are_padded_and_length_is_total() {
        let bytes = glb_bytes(b"{}", &[1, 2, 3, 4, 5]).unwrap();
        assert_eq!(bytes.len() % 4, 0);
        assert_eq!(
            u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
            bytes.len()
        );
        assert_eq!(&bytes[20..24], b"{}  ");
    }
}
