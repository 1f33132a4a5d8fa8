//! Rendering a clip to a sequence of frames: the loop the CLI and the demos share.

use crate::camera::{clip_bounds, Camera};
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
    /// Frame size, pixels.
    pub width: u32,
    pub height: u32,
    /// Orbit angles, degrees (see [`Camera`]).
    pub yaw_deg: f32,
    pub pitch_deg: f32,
    /// Camera distance, metres; `None` frames the animated bounds of the whole clip.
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
    mut progress: impl FnMut(usize),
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
    let mut scene = GpuModel::new(gpu, model, materials)?;
    let renderer = Renderer::new(gpu, options.width, options.height)?;
    let bounds = clip_bounds(model, clip, 24);
    let camera = Camera::framing(
        &bounds,
        options.yaw_deg,
        options.pitch_deg,
        options.distance,
    );
    let view = View::new(camera);
    let mut pose = model.pose_buffers();
    let mut ctx = clip
        .map(|c| SamplingContext::new(&model.clips[c]))
        .unwrap_or_default();
    let mut frames = Vec::with_capacity(times.len());
    for (i, &t) in times.iter().enumerate() {
        match clip {
            Some(c) => model.evaluate_clip(c, &mut ctx, t, &mut pose),
            None => model
                .reset_to_rest(&mut pose)
                .and_then(|_| model.finish_pose(&mut pose)),
        }
        .map_err(|e| RenderError::input(format!("pose at {t} s"), e.to_string()))?;
        pose_hook(i, t, &mut pose);
        scene.update(gpu, model, &pose)?;
        let mut overlay = Overlay::default();
        if options.grid {
            overlay.add_grid(&bounds, 10);
        }
        if options.skeleton {
            overlay.add_skeleton(model, &pose, bounds.diagonal() * 0.006);
        }
        frames.push(renderer.render(
            gpu,
            &scene,
            &view,
            (!overlay.is_empty()).then_some(&overlay),
        )?);
        progress(i);
    }
    Ok((frames, scene.warnings))
}
