//! # marionette-gltf
//!
//! glTF 2.0 importer: `.glb` and `.gltf`, embedded (`data:`) and external buffers.
//! Every node of the default scene, mesh primitive, skin and animation channel becomes
//! runtime data of `marionette-core`.
//!
//! The `gltf` crate parses the JSON; this crate then validates every index, count, type and
//! value itself (the `gltf` crate accepts cycles, accessors that run past their buffer view,
//! wrong CUBICSPLINE output counts and VEC3 rotations, and panics on channels that target
//! missing nodes) before building anything. Unsupported features get a clear error when
//! required (Draco, meshopt) or a warning when merely used (`KHR_animation_pointer`
//! channels are skipped, `EXT_mesh_gpu_instancing` draws the base mesh only).

#![warn(missing_docs)]

mod accessor;
mod container;
mod error;
pub mod export;
pub mod external;
mod import;
pub mod material;

pub use container::{MAX_EXTERNAL_IMAGE_BYTES, MAX_JSON_DEPTH};
pub use error::GltfError;
pub use export::{append_clips_glb, skeleton_glb, ExportError, Glb};
pub use import::{ClipSource, GltfAsset};
pub use import::{MAX_DECODED_BYTES, MAX_MATERIALIZED_BYTES};
pub use material::{
    image_dimensions, load_materials, load_materials_with_root, EncodedImage, Materials,
    PrimitiveMaterial, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE,
};

use std::path::Path;

/// Loads a `.glb` or `.gltf` file; external buffers resolve relative to its folder and must
/// be regular files inside it (see `docs/ROBUSTNESS.md`).
pub fn load(path: impl AsRef<Path>) -> Result<GltfAsset, GltfError> {
    load_with_root(path, None)
}

/// Like [`load`], with the folder external files must lie in (`None`: the file's folder).
pub fn load_with_root(
    path: impl AsRef<Path>,
    asset_root: Option<&Path>,
) -> Result<GltfAsset, GltfError> {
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
    load_slice_with_root(&bytes, base, asset_root)
}

/// Loads glTF from memory; `base_dir` resolves external buffer URIs (none if `None`), which
/// must name regular files inside `base_dir`.
pub fn load_slice(bytes: &[u8], base_dir: Option<&Path>) -> Result<GltfAsset, GltfError> {
    load_slice_with_root(bytes, base_dir, None)
}

/// Like [`load_slice`], with the folder external files must lie in (`None`: `base_dir`).
pub fn load_slice_with_root(
    bytes: &[u8],
    base_dir: Option<&Path>,
    asset_root: Option<&Path>,
) -> Result<GltfAsset, GltfError> {
    import::import(bytes, base_dir, asset_root)
}
