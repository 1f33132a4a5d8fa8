//! Deformation: meshes and their influences, skinning (scalar reference and the fast
//! 8-vertex streams), morph targets, vertex caches.

pub mod mesh;
pub mod morph;
pub mod skin;
pub mod skin_simd;
pub mod vertex_cache;
