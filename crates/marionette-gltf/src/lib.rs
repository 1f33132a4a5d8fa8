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

mod accessor;
mod container;
mod error;
mod import;
pub mod material;

pub use error::GltfError;
pub use import::{ClipSource, GltfAsset};
pub use material::{load_materials, EncodedImage, Materials, PrimitiveMaterial};

use std::path::Path;

/// Loads a `.glb` or `.gltf` file; external buffers resolve relative to its folder.
pub fn load(path: impl AsRef<Path>) -> Result<GltfAsset, GltfError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| GltfError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    load_slice(&bytes, path.parent())
}

/// Loads glTF from memory; `base_dir` resolves external buffer URIs (none if `None`).
pub fn load_slice(bytes: &[u8], base_dir: Option<&Path>) -> Result<GltfAsset, GltfError> {
    import::import(bytes, base_dir)
}
