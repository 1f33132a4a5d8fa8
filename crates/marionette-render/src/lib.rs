//! # marionette-render
//!
//! A `wgpu` renderer for marionette models: linear-blend skinning and morph targets run in
//! a WGSL **vertex shader**, the same code in a **compute shader** writes deformed vertices
//! back so tests can compare the GPU with the CPU reference (`Model::deform_primitive`).
//! Rendering is offscreen (no window): frames come back as RGBA8 and are written as
//! looping GIFs, PNG sequences or contact sheets.
//!
//! ## Conventions
//! - Those of `marionette-core`: metres, seconds, right-handed Y-up, column vectors,
//!   column-major `Mat4` (also in WGSL), quaternions (x, y, z, w).
//! - Every influence set of a primitive is used (`Influences::per_vertex` = 4 × sets, any
//!   number); morph targets apply before skinning; normals use the cofactor of the
//!   blended matrix.
//! - Colours: materials give linear base colour factors; textures and targets are sRGB.
//!
//! ## Adapters
//! [`Gpu::new`] picks an adapter automatically; `WGPU_BACKEND=vulkan` (or `gl`, `metal`,
//! `dx12`) restricts it. On machines without a GPU, Mesa's lavapipe works:
//! `apt-get install mesa-vulkan-drivers libvulkan1`. Without any adapter the error says so
//! ([`RenderError::NoAdapter`]).
//!
//! ```no_run
//! use marionette_render::{Camera, Gpu, GpuModel, Renderer, View, clip_bounds};
//! let asset = marionette_gltf::load("assets/gltf/Fox.glb")?;
//! let materials = marionette_gltf::load_materials("assets/gltf/Fox.glb")?;
//! let gpu = Gpu::new()?;
//! let mut scene = GpuModel::new(&gpu, &asset.model, Some(&materials))?;
//! let mut pose = asset.model.pose_buffers();
//! let mut ctx = marionette_core::SamplingContext::new(&asset.model.clips[0]);
//! asset.model.evaluate_clip(0, &mut ctx, 0.5, &mut pose)?;
//! scene.update(&gpu, &asset.model, &pose)?;
//! let camera = Camera::framing(&clip_bounds(&asset.model, Some(0), 16), 30.0, 15.0, None);
//! let frame = Renderer::new(&gpu, 320, 240)?.render(&gpu, &scene, &View::new(camera), None)?;
//! marionette_render::write_png("fox.png".as_ref(), &frame)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

mod animation;
mod camera;
mod error;
pub mod geometry;
mod gpu;
pub mod impostor;
mod output;
mod overlay;
mod renderer;
mod scene;
pub mod shapes;

pub use animation::{render_clip, render_poses, render_poses_each, FrameOptions};
pub use camera::{clip_bounds, pose_bounds, Aabb, Camera};
pub use error::{RenderError, DRIVER_HINT};
pub use gpu::{Gpu, OverlayVertex, COLOR_FORMAT, DEPTH_FORMAT, SAMPLE_COUNT};
pub use output::{
    contact_sheet, gif_delays, write_atomically, write_gif, write_gif_frames, write_gif_looping,
    write_png, GifWriter,
};
pub use overlay::{skeleton_bones, Overlay, SkeletonBones};
pub use renderer::{Frame, Renderer, View};
pub use scene::{DeformedPrimitive, GpuModel};
