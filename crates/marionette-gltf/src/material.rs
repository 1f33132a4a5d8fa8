//! What a renderer needs to colour a primitive: the base colour factor, `TEXCOORD_0` and
//! the still-encoded base colour image (PNG/JPEG bytes; decoding is the renderer's job).
//!
//! This reads the file a second time, independently of [`crate::load`]: geometry and
//! motion never depend on materials. A texture that cannot be found (missing image, broken
//! `uri`, unsupported source) is not an error: `base_color_image` is `None` and a warning
//! says why, so a renderer falls back to the factor.

use crate::accessor::{self, Expect, FLOAT_OR_NORMALIZED};
use crate::container;
use crate::error::GltfError;
use base64::Engine;
use gltf::json::accessor::Type;
use gltf::json::mesh::Semantic;
use gltf::json::validation::Checked;
use gltf::json::Root;
use std::path::Path;

/// An encoded image as stored in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct EncodedImage {
    /// The `mimeType` of the image, or one guessed from the `uri` extension (may be empty).
    pub mime_type: String,
    /// The encoded bytes (PNG, JPEG, …).
    pub bytes: Vec<u8>,
}

/// Material inputs of one primitive.
#[derive(Clone, Debug, PartialEq)]
pub struct PrimitiveMaterial {
    /// glTF material index (`None`: the glTF default material).
    pub material: Option<usize>,
    /// `pbrMetallicRoughness.baseColorFactor`, linear RGBA (default `[1, 1, 1, 1]`).
    pub base_color_factor: [f32; 4],
    /// `TEXCOORD_0`, one `[u, v]` per vertex (glTF convention: origin top-left, v down).
    pub texcoords: Option<Vec<[f32; 2]>>,
    /// The base colour texture's image, if the material has one and it could be read.
    pub base_color_image: Option<EncodedImage>,
    /// Index of the image in the file's `images` array (identifies shared images).
    pub image_index: Option<usize>,
    /// `doubleSided`.
    pub double_sided: bool,
}

impl Default for PrimitiveMaterial {
    fn default() -> Self {
        PrimitiveMaterial {
            material: None,
            base_color_factor: [1.0; 4],
            texcoords: None,
            base_color_image: None,
            image_index: None,
            double_sided: false,
        }
    }
}

/// The materials of every primitive, indexed `[mesh][primitive]` like `Model::meshes`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Materials {
    /// One material per primitive, indexed `[mesh][primitive]`.
    pub primitives: Vec<Vec<PrimitiveMaterial>>,
    /// Textures or coordinates that could not be used, and why.
    pub warnings: Vec<String>,
}

impl Materials {
    /// The material of `mesh`'s `primitive`, or the default material where out of range.
    #[must_use]
    pub fn get(&self, mesh: usize, primitive: usize) -> PrimitiveMaterial {
        self.primitives
            .get(mesh)
            .and_then(|m| m.get(primitive))
            .cloned()
            .unwrap_or_default()
    }
}

/// Reads the materials of a `.glb` or `.gltf` file (external files relative to its folder).
pub fn load_materials(path: impl AsRef<Path>) -> Result<Materials, GltfError> {
    load_materials_with_root(path, None)
}

/// Like [`load_materials`], with the folder external files must lie in (`None`: the
/// file's folder).
pub fn load_materials_with_root(
    path: impl AsRef<Path>,
    asset_root: Option<&Path>,
) -> Result<Materials, GltfError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| GltfError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let base = path.parent().map(|p| {
        if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        }
    });
    load_materials_slice_with_root(&bytes, base, asset_root)
}

/// Widest or tallest image accepted (pixels), read from its header before any decoding.
pub const MAX_IMAGE_SIDE: u32 = 16_384;
/// Most pixels an image may have: 64 Mi (256 MiB as RGBA8), e.g. 8192 x 8192.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 26;

/// Width and height from a PNG (IHDR) or JPEG (SOFn) header, without decoding;
/// `None` for other formats or a header that cannot be read.
#[must_use]
pub fn image_dimensions(bytes: &[u8]) -> Option<(u32, u32)> {
    const PNG: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    if bytes.starts_with(&PNG) {
        if bytes.len() < 24 || &bytes[12..16] != b"IHDR" {
            return None;
        }
        let be =
            |o: usize| u32::from_be_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        return Some((be(16), be(20)));
    }
    if bytes.starts_with(&[0xFF, 0xD8]) {
        let mut at = 2usize;
        while at + 4 <= bytes.len() {
            if bytes[at] != 0xFF {
                return None;
            }
            let marker = bytes[at + 1];
            if marker == 0xFF {
                at += 1; // fill byte
                continue;
            }
            if marker == 0xD8 || marker == 0x01 || (0xD0..=0xD7).contains(&marker) {
                at += 2;
                continue;
            }
            let len = u16::from_be_bytes([bytes[at + 2], bytes[at + 3]]) as usize;
            let is_sof = matches!(marker, 0xC0..=0xCF) && !matches!(marker, 0xC4 | 0xC8 | 0xCC);
            if is_sof {
                let b = bytes.get(at + 4..at + 9)?;
                let h = u16::from_be_bytes([b[1], b[2]]) as u32;
                let w = u16::from_be_bytes([b[3], b[4]]) as u32;
                return Some((w, h));
            }
            if len < 2 {
                return None;
            }
            at += 2 + len;
        }
        return None;
    }
    None
}

/// Refuses an image whose header declares more than [`MAX_IMAGE_SIDE`] or
/// [`MAX_IMAGE_PIXELS`] (a decompression bomb is a few hundred bytes).
fn check_image_size(bytes: &[u8]) -> Result<(), ImageProblem> {
    let Some((w, h)) = image_dimensions(bytes) else {
        return Err(ImageProblem::Warn(
            "not a PNG or JPEG with a readable header".into(),
        ));
    };
    if w == 0 || h == 0 {
        return Err(ImageProblem::Warn(format!("header says {w}x{h} px")));
    }
    if w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE || u64::from(w) * u64::from(h) > MAX_IMAGE_PIXELS {
        return Err(ImageProblem::Refuse(format!(
            "header declares {w}x{h} px, over the limit of {MAX_IMAGE_SIDE} px a side and {MAX_IMAGE_PIXELS} pixels"
        )));
    }
    Ok(())
}

/// Why an image is not used: a warning (missing, unsupported: the factor is used) or a
/// refusal (a hostile file: the whole load fails).
enum ImageProblem {
    Warn(String),
    Refuse(String),
}

impl From<String> for ImageProblem {
    fn from(s: String) -> Self {
        ImageProblem::Warn(s)
    }
}

impl From<&str> for ImageProblem {
    fn from(s: &str) -> Self {
        ImageProblem::Warn(s.to_string())
    }
}

/// Reads materials from glTF in memory; `base_dir` resolves external URIs (none if `None`).
pub fn load_materials_slice(bytes: &[u8], base_dir: Option<&Path>) -> Result<Materials, GltfError> {
    load_materials_slice_with_root(bytes, base_dir, None)
}

/// Like [`load_materials_slice`], with the folder external files must lie in (`None`:
/// `base_dir`).
pub fn load_materials_slice_with_root(
    bytes: &[u8],
    base_dir: Option<&Path>,
    asset_root: Option<&Path>,
) -> Result<Materials, GltfError> {
    let c = container::split(bytes)?;
    let mut value = container::parse_value(c.json)?;
    // Animations are irrelevant here; dropping them avoids channels the schema rejects.
    if let Some(obj) = value.as_object_mut() {
        obj.remove("animations");
    } else {
        return Err(GltfError::Json("the top level is not an object".into()));
    }
    let root: Root = serde_json::from_value(value).map_err(|e| GltfError::Json(e.to_string()))?;
    let buffers = container::load_buffers(&root, c.bin, base_dir, asset_root)?;
    let root_dir = asset_root.or(base_dir);
    let mut decoded = 0u64;
    let mut out = Materials::default();
    let mut image_cache: Vec<Option<Option<EncodedImage>>> = vec![None; root.images.len()];
    for (m, mesh) in root.meshes.iter().enumerate() {
        let mut prims = Vec::with_capacity(mesh.primitives.len());
        for (p, prim) in mesh.primitives.iter().enumerate() {
            prims.push(primitive_material(
                &Ctx {
                    root: &root,
                    buffers: &buffers,
                    base_dir,
                    root_dir,
                },
                m,
                p,
                prim,
                &mut image_cache,
                &mut out.warnings,
                &mut decoded,
            )?);
        }
        out.primitives.push(prims);
    }
    Ok(out)
}

struct Ctx<'a> {
    root: &'a Root,
    buffers: &'a [Vec<u8>],
    base_dir: Option<&'a Path>,
    root_dir: Option<&'a Path>,
}

fn primitive_material(
    ctx: &Ctx,
    m: usize,
    p: usize,
    prim: &gltf::json::mesh::Primitive,
    image_cache: &mut [Option<Option<EncodedImage>>],
    warnings: &mut Vec<String>,
    decoded: &mut u64,
) -> Result<PrimitiveMaterial, GltfError> {
    let (root, buffers) = (ctx.root, ctx.buffers);
    let mut out = PrimitiveMaterial::default();
    let here = format!("mesh {m} primitive {p}");
    if let Some(uv) = prim
        .attributes
        .get(&Checked::Valid(Semantic::TexCoords(0)))
        .map(|i| i.value())
    {
        let usage = format!("{here} TEXCOORD_0");
        let expect = Expect {
            usage: &usage,
            types: &[Type::Vec2],
            components: FLOAT_OR_NORMALIZED,
        };
        let read = accessor::check(root, uv, &expect).and_then(|(count, dims)| {
            *decoded = decoded.saturating_add(count as u64 * dims as u64 * 4);
            if *decoded > crate::import::MAX_MATERIALIZED_BYTES {
                return Err(GltfError::TooLarge(format!(
                    "{usage}: texture coordinates over the limit of {} bytes",
                    crate::import::MAX_MATERIALIZED_BYTES
                )));
            }
            accessor::read_f32(root, buffers, uv, &expect)
        });
        if let Err(e @ GltfError::TooLarge(_)) = read {
            return Err(e);
        }
        match read {
            Ok(data) => {
                out.texcoords = Some(data.values.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
            }
            Err(e) => warnings.push(format!("{here}: TEXCOORD_0 ignored: {e}")),
        }
    }
    let Some(mi) = prim.material.map(|i| i.value()) else {
        return Ok(out);
    };
    let Some(material) = root.materials.get(mi) else {
        warnings.push(format!(
            "{here}: material {mi} does not exist; default used"
        ));
        return Ok(out);
    };
    out.material = Some(mi);
    out.double_sided = material.double_sided;
    let pbr = &material.pbr_metallic_roughness;
    let f = pbr.base_color_factor.0;
    if f.iter().all(|c| c.is_finite()) {
        out.base_color_factor = f;
    } else {
        warnings.push(format!(
            "{here}: material {mi} base colour factor is not finite; white used"
        ));
    }
    let Some(info) = &pbr.base_color_texture else {
        return Ok(out);
    };
    if info.tex_coord != 0 {
        warnings.push(format!(
            "{here}: material {mi} base colour texture uses TEXCOORD_{}, only TEXCOORD_0 is read; factor used",
            info.tex_coord
        ));
        return Ok(out);
    }
    let ti = info.index.value();
    let Some(texture) = root.textures.get(ti) else {
        warnings.push(format!("{here}: texture {ti} does not exist; factor used"));
        return Ok(out);
    };
    let ii = texture.source.value();
    if ii >= root.images.len() {
        warnings.push(format!(
            "{here}: texture {ti}: image {ii} does not exist; factor used"
        ));
        return Ok(out);
    }
    if image_cache[ii].is_none() {
        let read = read_image(ctx, ii).and_then(|img| {
            check_image_size(&img.bytes)?;
            Ok(img)
        });
        image_cache[ii] = Some(match read {
            Ok(img) => Some(img),
            Err(ImageProblem::Warn(reason)) => {
                warnings.push(format!("image {ii}: {reason}; base colour factor used"));
                None
            }
            Err(ImageProblem::Refuse(reason)) => {
                return Err(GltfError::Image { index: ii, reason })
            }
        });
    }
    out.base_color_image = image_cache[ii].clone().flatten();
    out.image_index = out.base_color_image.as_ref().map(|_| ii);
    Ok(out)
}

fn read_image(ctx: &Ctx, index: usize) -> Result<EncodedImage, ImageProblem> {
    let (root, buffers, base_dir) = (ctx.root, ctx.buffers, ctx.base_dir);
    let image = &root.images[index];
    let mut mime = image
        .mime_type
        .as_ref()
        .map(|m| m.0.clone())
        .unwrap_or_default();
    let bytes = if let Some(view) = image.buffer_view.map(|v| v.value()) {
        let view = root
            .buffer_views
            .get(view)
            .ok_or_else(|| format!("buffer view {view} does not exist"))?;
        let buffer = buffers
            .get(view.buffer.value())
            .ok_or_else(|| format!("buffer {} does not exist", view.buffer.value()))?;
        let start = view.byte_offset.map_or(0, |o| o.0) as usize;
        let end = start.saturating_add(view.byte_length.0 as usize);
        buffer
            .get(start..end)
            .ok_or_else(|| {
                format!(
                    "bytes {start}..{end} run past its buffer ({} bytes)",
                    buffer.len()
                )
            })?
            .to_vec()
    } else if let Some(uri) = image.uri.as_deref() {
        if let Some(rest) = uri.strip_prefix("data:") {
            let comma = rest.find(',').ok_or("data URI without a comma")?;
            let header = &rest[..comma];
            if !header.ends_with(";base64") {
                return Err("data URI is not base64".into());
            }
            if mime.is_empty() {
                mime = header.trim_end_matches(";base64").to_string();
            }
            base64::engine::general_purpose::STANDARD
                .decode(&rest[comma + 1..])
                .map_err(|e| format!("data URI: {e}"))?
        } else {
            let base = base_dir
                .ok_or_else(|| format!("external file '{uri}' but no base folder is known"))?;
            let path = base.join(uri);
            if mime.is_empty() {
                let ext = path
                    .extension()
                    .and_then(|e| e.to_str())
                    .unwrap_or_default()
                    .to_ascii_lowercase();
                mime = match ext.as_str() {
                    "png" => "image/png".into(),
                    "jpg" | "jpeg" => "image/jpeg".into(),
                    _ => String::new(),
                };
            }
            let refused = |e: container::ExternalError| {
                let missing = !path.exists() && !path.is_symlink();
                if missing && !e.0.contains("refused") {
                    ImageProblem::Warn(e.0)
                } else {
                    ImageProblem::Refuse(e.0)
                }
            };
            container::read_external(
                base,
                ctx.root_dir.unwrap_or(base),
                uri,
                container::MAX_EXTERNAL_IMAGE_BYTES,
                false,
            )
            .map_err(refused)?
        }
    } else {
        return Err(ImageProblem::Warn(
            "has neither a bufferView nor a uri".into(),
        ));
    };
    Ok(EncodedImage {
        mime_type: mime,
        bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/gltf");

    #[test]
    fn reads_textures_and_factors() {
        let fox = load_materials(format!("{ASSETS}/Fox.glb")).unwrap();
        let m = fox.get(0, 0);
        assert!(m.texcoords.is_some());
        let img = m.base_color_image.expect("fox has a texture");
        assert_eq!(img.mime_type, "image/png");
        assert!(img.bytes.starts_with(b"\x89PNG"));
        let boxes = load_materials(format!("{ASSETS}/BoxAnimated.glb")).unwrap();
        assert!(boxes.get(0, 0).base_color_image.is_none());
        assert!((boxes.get(0, 0).base_color_factor[0] - 0.8).abs() < 1e-6);
    }

    #[test]
    fn missing_external_image_is_a_warning() {
        let json = br#"{"asset":{"version":"2.0"},
            "images":[{"uri":"nowhere.png"}],"textures":[{"source":0}],
            "materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0},"baseColorFactor":[0.5,0.5,0.5,1]}}],
            "meshes":[{"primitives":[{"attributes":{},"material":0}]}]}"#;
        let m = load_materials_slice(json, Some(Path::new("/nonexistent"))).unwrap();
        let p = m.get(0, 0);
        assert!(p.base_color_image.is_none());
        assert_eq!(p.base_color_factor, [0.5, 0.5, 0.5, 1.0]);
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    }
}
