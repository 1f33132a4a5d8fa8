//! Rendering a clip to a sequence of frames: the loop the CLI and the demos share.

use crate::camera::{clip_bounds, Aabb, Camera};
use crate::error::RenderError;
use crate::gpu::Gpu;
use crate::overlay::Overlay;
use crate::renderer::{Frame, Renderer, View};
use crate::scene::GpuModel;
use marionette_core::{Model, PoseBuffers, SamplingContext};
use marionette_gltf::Materials;

/// How to frame and decorate a clip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOptions {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Orbit yaw about +Y, degrees (see [`Camera`]).
    pub yaw_deg: f32,
    /// Orbit pitch above the horizon, degrees (see [`Camera`]).
    pub pitch_deg: f32,
    /// Camera distance, in the model's units; `None` frames the animated bounds of the whole
    /// clip.
    pub distance: Option<f32>,
    /// Draw bones as lines and joints as dots, on top.
    pub skeleton: bool,
    /// Draw a ground grid under the animated bounds.
    pub grid: bool,
}

impl Default for FrameOptions {
    fn default() -> Self {
        FrameOptions {
            width: 640,
            height: 480,
            yaw_deg: 30.0,
            pitch_deg: 15.0,
            distance: None,
            skeleton: false,
            grid: true,
        }
    }
}

/// Renders `clip` (or the rest pose) at clip-local `times` (seconds).
///
/// `pose_hook(frame, time, pose)` runs after sampling, before upload: change weights or
/// local poses there (e.g. drive facial morph targets on top of a skeletal clip) — after
/// changing `pose.local`, call `Model::finish_pose`. `progress(frame)` runs after each
/// frame. Returns the frames and the model's rendering warnings.
#[allow(clippy::too_many_arguments)]
pub fn render_clip(
    gpu: &Gpu,
    model: &Model,
    materials: Option<&Materials>,
    clip: Option<usize>,
    times: &[f32],
    options: &FrameOptions,
    mut pose_hook: impl FnMut(usize, f32, &mut PoseBuffers),
    progress: impl FnMut(usize),
) -> Result<(Vec<Frame>, Vec<String>), RenderError> {
    if let Some(c) = clip {
        if c >= model.clips.len() {
            return Err(RenderError::input(
                "clip",
                format!("index {c} out of range ({} clips)", model.clips.len()),
            ));
        }
    }
    if let Some(t) = times.iter().find(|t| !t.is_finite()) {
        return Err(RenderError::input(
            "frame times",
            format!("{t} is not finite"),
        ));
    }
    let bounds = clip_bounds(model, clip, 24);
    let mut ctx = clip
        .map(|c| SamplingContext::new(&model.clips[c]))
        .unwrap_or_default();
    render_poses(
        gpu,
        model,
        materials,
        times.len(),
        &bounds,
        options,
        |i, pose| {
            let t = times[i];
            match clip {
                Some(c) => model.evaluate_clip(c, &mut ctx, t, pose),
                None => model
                    .reset_to_rest(pose)
                    .and_then(|_| model.finish_pose(pose)),
            }
            .map_err(|e| RenderError::input(format!("pose at {t} s"), e.to_string()))?;
            pose_hook(i, t, pose);
            Ok(())
        },
        progress,
    )
}

/// Renders `count` frames whose poses come from `pose(frame, buffers)`, with the camera
/// framed on `bounds` (e.g. [`crate::pose_bounds`] over the poses to be shown).
///
/// `pose` must leave `buffers` complete: local poses, morph weights, model matrices and
/// palettes (`Model::finish_pose`). This is the general form of [`render_clip`], for poses
/// that come from blends, cross-fades or timelines. `progress(frame)` runs after each frame.
/// Returns the frames and the model's rendering warnings.
#[allow(clippy::too_many_arguments)]
pub fn render_poses(
    gpu: &Gpu,
    model: &Model,
    materials: Option<&Materials>,
    count: usize,
    bounds: &Aabb,
    options: &FrameOptions,
    pose: impl FnMut(usize, &mut PoseBuffers) -> Result<(), RenderError>,
    mut progress: impl FnMut(usize),
) -> Result<(Vec<Frame>, Vec<String>), RenderError> {
    let mut frames = Vec::with_capacity(count);
    let warnings = render_poses_each(
        gpu,
        model,
        materials,
        count,
        bounds,
        options,
        pose,
        |i, f| {
            frames.push(f);
            progress(i);
            Ok(())
        },
    )?;
    Ok((frames, warnings))
}

/// As [`render_poses`], but each frame goes to `frame(index, frame)` as soon as it is
/// rendered (e.g. into a [`crate::GifWriter`]) instead of being kept; an error from it stops
/// the rendering. Returns the model's rendering warnings.
#[allow(clippy::too_many_arguments)]
pub fn render_poses_each(
    gpu: &Gpu,
    model: &Model,
    materials: Option<&Materials>,
    count: usize,
    bounds: &Aabb,
    options: &FrameOptions,
    mut pose: impl FnMut(usize, &mut PoseBuffers) -> Result<(), RenderError>,
    mut frame: impl FnMut(usize, Frame) -> Result<(), RenderError>,
) -> Result<Vec<String>, RenderError> {
    let mut scene = GpuModel::new(gpu, model, materials)?;
    let renderer = Renderer::new(gpu, options.width, options.height)?;
    let camera = Camera::framing(bounds, options.yaw_deg, options.pitch_deg, options.distance);
    let view = View::new(camera);
    let mut buffers = model.pose_buffers();
    for i in 0..count {
        pose(i, &mut buffers)?;
        scene.update(gpu, model, &buffers)?;
        let mut overlay = Overlay::default();
        if options.grid {
            overlay.add_grid(bounds, 10);
        }
        if options.skeleton {
            overlay.add_skeleton(model, &buffers, bounds.diagonal() * 0.006);
        }
        let f = renderer.render(
            gpu,
            &scene,
            &view,
            (!overlay.is_empty()).then_some(&overlay),
        )?;
        frame(i, f)?;
    }
    Ok(scene.warnings)
}
