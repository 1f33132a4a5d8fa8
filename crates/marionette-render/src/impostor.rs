//! Impostors: a model rendered from several view directions on a transparent background
//! (the cells of a baked sprite sheet), and the image I/O that sprite playback needs
//! (PNG atlases in, GIFs with per-frame delays out and back in).
//!
//! ## Views
//! [`render_views`] evaluates each pose once and renders it from every yaw in `yaws_deg`
//! (degrees about +Y, the [`Camera`] convention: yaw 0 looks down −Z from +Z, so yaw `a`
//! puts the camera `a` counter-clockwise, seen from above, of the model's +Z). Every view
//! uses the **same framing**: the camera orbits the centre of `bounds` at the distance that
//! fits the cylinder they sweep about the vertical axis ([`turntable_distance`]), so a model that turns in place never leaves the cell and
//! cells from different directions line up. The background is transparent; the 4× MSAA
//! edges come back with partial alpha and their colour un-premultiplied (straight alpha,
//! as PNG expects).
//!
//! [`ImpostorFraming`] says where a cell sits in the world: `units_per_px` at the orbit
//! centre's depth and the pixel onto which the ground point below the centre projects (the
//! same pixel for every yaw), so a billboard can stand the sprite on the ground.

use crate::camera::{Aabb, Camera};
use crate::error::RenderError;
use crate::gpu::Gpu;
use crate::overlay::Overlay;
use crate::renderer::{Frame, Renderer, View};
use crate::scene::GpuModel;
use glam::Vec3;
use marionette_core::{Model, PoseBuffers};
use marionette_gltf::Materials;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

/// How the views are framed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewsOptions {
    /// Cell width, pixels.
    pub width: u32,
    /// Cell height, pixels.
    pub height: u32,
    /// Camera pitch above the horizon, degrees (the same for every view).
    pub pitch_deg: f32,
    /// Camera distance; `None` fits the cylinder `bounds` sweeps about the vertical axis
    /// through its centre ([`turntable_distance`]), so the model fills the cell from every
    /// yaw.
    pub distance: Option<f32>,
    /// Draw bones and joints (for models without meshes).
    pub skeleton: bool,
}

/// Where the pixels of a cell are in the world (model units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImpostorFraming {
    /// Model units per pixel at the depth of the orbit centre.
    pub units_per_px: f32,
    /// Pixel (x right, y down, from the cell's top-left) of the ground point: the orbit
    /// centre moved down to the bottom of the bounds.
    pub pivot_px: [f32; 2],
    /// The orbit centre (model space).
    pub center: Vec3,
    /// Eye to orbit centre, model units.
    pub camera_distance: f32,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
}

/// The camera distance at which the cylinder that `bounds` sweeps turning about the
/// vertical axis through its centre fits a `width × height` view at `pitch_deg`, from any
/// yaw (with a 5 % margin).
#[must_use]
pub fn turntable_distance(bounds: &Aabb, pitch_deg: f32, width: u32, height: u32) -> f32 {
    if bounds.is_empty() {
        return 3.0;
    }
    let fov_y_deg = Camera::framing(bounds, 0.0, 0.0, None).fov_y_deg;
    let tan_y = (fov_y_deg.to_radians() * 0.5).tan();
    let tan_x = tan_y * width.max(1) as f32 / height.max(1) as f32;
    let half = (bounds.max - bounds.min) * 0.5;
    let radius = half.x.hypot(half.z).max(1e-4);
    let (sin_p, cos_p) = pitch_deg.to_radians().abs().sin_cos();
    let vertical = half.y * cos_p + radius * sin_p;
    // The near side of the cylinder is `radius` closer to the camera than its axis.
    let fit = (vertical / tan_y).max(radius / tan_x) + radius;
    fit * 1.05
}

/// The camera [`render_views`] uses for `bounds` at `yaw_deg`.
fn view_camera(bounds: &Aabb, options: &ViewsOptions, yaw_deg: f32) -> Camera {
    let distance = options.distance.unwrap_or_else(|| {
        turntable_distance(bounds, options.pitch_deg, options.width, options.height)
    });
    Camera::framing(bounds, yaw_deg, options.pitch_deg, Some(distance))
}

/// The framing [`render_views`] uses for `bounds` (yaw does not change it).
#[must_use]
pub fn impostor_framing(bounds: &Aabb, options: &ViewsOptions) -> ImpostorFraming {
    let camera = view_camera(bounds, options, 0.0);
    let (w, h) = (options.width.max(1) as f32, options.height.max(1) as f32);
    let units_per_px = 2.0 * camera.distance * (camera.fov_y_deg.to_radians() * 0.5).tan() / h;
    let ground = if bounds.is_empty() {
        camera.target
    } else {
        Vec3::new(camera.target.x, bounds.min.y, camera.target.z)
    };
    let clip = camera.view_proj(w / h) * ground.extend(1.0);
    let pivot_px = if clip.w.abs() > 1e-12 {
        [
            (clip.x / clip.w * 0.5 + 0.5) * w,
            (0.5 - clip.y / clip.w * 0.5) * h,
        ]
    } else {
        [w * 0.5, h]
    };
    ImpostorFraming {
        units_per_px,
        pivot_px,
        center: camera.target,
        camera_distance: camera.distance,
        fov_y_deg: camera.fov_y_deg,
    }
}

/// Renders `count` poses (from `pose(i, buffers)`, which must leave them complete, as for
/// [`crate::render_poses`]) from every yaw in `yaws_deg`. Returns `frames[view][pose]`
/// (transparent background, straight alpha) and the model's rendering warnings.
#[allow(clippy::too_many_arguments)]
pub fn render_views(
    gpu: &Gpu,
    model: &Model,
    materials: Option<&Materials>,
    bounds: &Aabb,
    options: &ViewsOptions,
    yaws_deg: &[f32],
    count: usize,
    mut pose: impl FnMut(usize, &mut PoseBuffers) -> Result<(), RenderError>,
) -> Result<(Vec<Vec<Frame>>, Vec<String>), RenderError> {
    if let Some(y) = yaws_deg.iter().find(|y| !y.is_finite()) {
        return Err(RenderError::input("view yaw", format!("{y} is not finite")));
    }
    let mut scene = GpuModel::new(gpu, model, materials)?;
    let renderer = Renderer::new(gpu, options.width, options.height)?;
    let mut buffers = model.pose_buffers();
    let mut out: Vec<Vec<Frame>> = yaws_deg.iter().map(|_| Vec::with_capacity(count)).collect();
    for i in 0..count {
        pose(i, &mut buffers)?;
        scene.update(gpu, model, &buffers)?;
        let mut overlay = Overlay::default();
        if options.skeleton {
            overlay.add_skeleton(model, &buffers, bounds.diagonal() * 0.006);
        }
        for (v, &yaw) in yaws_deg.iter().enumerate() {
            let camera = view_camera(bounds, options, yaw);
            let view = View {
                background: [0.0; 4],
                ..View::new(camera)
            };
            let mut frame = renderer.render(
                gpu,
                &scene,
                &view,
                (!overlay.is_empty()).then_some(&overlay),
            )?;
            unpremultiply(&mut frame);
            out[v].push(frame);
        }
    }
    Ok((out, scene.warnings))
}

/// MSAA resolves edges against the transparent black clear colour: colour × coverage.
/// Divide it out so the PNG holds straight alpha.
fn unpremultiply(frame: &mut Frame) {
    for px in frame.rgba.chunks_exact_mut(4) {
        let a = u32::from(px[3]);
        if a > 0 && a < 255 {
            for c in &mut px[..3] {
                *c = ((u32::from(*c) * 255 + a / 2) / a).min(255) as u8;
            }
        }
    }
}

/// Reads a PNG (any colour type) as RGBA8. The header's size is checked against
/// [`marionette_gltf::MAX_IMAGE_SIDE`] and [`marionette_gltf::MAX_IMAGE_PIXELS`] before
/// anything is decoded (a decompression bomb is a few hundred bytes).
pub fn read_png(path: &Path) -> Result<Frame, RenderError> {
    let bad = |reason: String| RenderError::input(path.display().to_string(), reason);
    let mut reader = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| bad(format!("cannot read the image: {e}")))?;
    reader.limits(decode_limits());
    let img = reader
        .decode()
        .map_err(|e| bad(format!("cannot read the image: {e}")))?;
    let rgba = img.to_rgba8();
    Ok(Frame {
        width: rgba.width(),
        height: rgba.height(),
        rgba: rgba.into_raw(),
    })
}

/// The decoder limits of every image this crate reads: the importers' size limits, and at
/// most their RGBA8 size in allocations.
pub(crate) fn decode_limits() -> image::Limits {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(marionette_gltf::MAX_IMAGE_SIDE);
    limits.max_image_height = Some(marionette_gltf::MAX_IMAGE_SIDE);
    limits.max_alloc = Some(marionette_gltf::MAX_IMAGE_PIXELS * 4);
    limits
}

/// Most RGBA bytes [`read_gif`] decodes, all frames together (1 GiB).
pub const MAX_GIF_DECODED_BYTES: u64 = 1 << 30;

/// Writes an animated GIF with one delay per frame, in hundredths of a second (GIF's unit),
/// looping forever or playing once. Fully transparent pixels stay transparent.
pub fn write_gif_delays(
    path: &Path,
    frames: &[Frame],
    delays_cs: &[u16],
    looping: bool,
) -> Result<(), RenderError> {
    let enc = |reason: String| RenderError::Encode {
        path: path.to_path_buf(),
        reason,
    };
    let first = frames.first().ok_or_else(|| enc("no frames".into()))?;
    if frames.len() != delays_cs.len() {
        return Err(enc(format!(
            "{} frames but {} delays",
            frames.len(),
            delays_cs.len()
        )));
    }
    let mut gif = crate::output::GifWriter::create(path, first.width, first.height, looping)?
        .replacing_frames();
    for (f, &delay) in frames.iter().zip(delays_cs) {
        gif.push(f.clone(), delay)?;
    }
    gif.finish()
}

/// A decoded GIF: full-size RGBA frames (each sub-image composited at its position onto a
/// transparent canvas), their delays in hundredths of a second, and whether it loops.
#[derive(Clone, Debug)]
pub struct GifAnimation {
    /// The frames, full-size RGBA, in display order.
    pub frames: Vec<Frame>,
    /// Delay of each frame, hundredths of a second.
    pub delays_cs: Vec<u16>,
    /// `Some(n)`: repeats n more times (0 = plays once); `None`: forever.
    pub repeat: Option<u16>,
}

/// Reads an animated GIF (for tests and tools).
pub fn read_gif(path: &Path) -> Result<GifAnimation, RenderError> {
    let bad = |reason: String| {
        RenderError::input(
            path.display().to_string(),
            format!("not a readable GIF: {reason}"),
        )
    };
    let file = File::open(path).map_err(|e| RenderError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts
        .read_info(BufReader::new(file))
        .map_err(|e| bad(e.to_string()))?;
    let (w, h) = (u32::from(dec.width()), u32::from(dec.height()));
    let frame_bytes = u64::from(w) * u64::from(h) * 4;
    if w > marionette_gltf::MAX_IMAGE_SIDE
        || h > marionette_gltf::MAX_IMAGE_SIDE
        || frame_bytes > marionette_gltf::MAX_IMAGE_PIXELS * 4
    {
        return Err(bad(format!(
            "{w}x{h} px, over the limit of {} px a side",
            marionette_gltf::MAX_IMAGE_SIDE
        )));
    }
    let mut frames = Vec::new();
    let mut delays_cs = Vec::new();
    let mut decoded_bytes = 0u64;
    while let Some(f) = dec.read_next_frame().map_err(|e| bad(e.to_string()))? {
        decoded_bytes += frame_bytes;
        if decoded_bytes > MAX_GIF_DECODED_BYTES {
            return Err(bad(format!(
                "{} frames of {w}x{h} px decode to more than {MAX_GIF_DECODED_BYTES} bytes",
                frames.len() + 1
            )));
        }
        let mut rgba = vec![0u8; frame_bytes as usize];
        let (fw, fh) = (u32::from(f.width), u32::from(f.height));
        for y in 0..fh {
            for x in 0..fw {
                let (cx, cy) = (u32::from(f.left) + x, u32::from(f.top) + y);
                if cx < w && cy < h {
                    let s = ((y * fw + x) * 4) as usize;
                    let d = ((cy * w + cx) * 4) as usize;
                    rgba[d..d + 4].copy_from_slice(&f.buffer[s..s + 4]);
                }
            }
        }
        frames.push(Frame {
            width: w,
            height: h,
            rgba,
        });
        delays_cs.push(f.delay);
    }
    let repeat = match dec.repeat() {
        gif::Repeat::Infinite => None,
        gif::Repeat::Finite(n) => Some(n),
    };
    Ok(GifAnimation {
        frames,
        delays_cs,
        repeat,
    })
}
