//! Bounds over a clip and an orbit camera framed on them.

use glam::{Mat4, Vec3};
use marionette_core::model::DeformScratch;
use marionette_core::{Model, PoseBuffers, SamplingContext};

/// Axis-aligned bounds in model space (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest x, y, z of any point added.
    pub min: Vec3,
    /// Largest x, y, z of any point added.
    pub max: Vec3,
}

impl Aabb {
    /// The empty box (grows with [`Aabb::add`]).
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Grows the box to hold `p` (non-finite points are ignored).
    pub fn add(&mut self, p: Vec3) {
        if p.is_finite() {
            self.min = self.min.min(p);
            self.max = self.max.max(p);
        }
    }

    /// True when no point was added.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }

    /// Midpoint of `min` and `max` (not finite when empty).
    #[must_use]
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Length of the diagonal (0 when empty).
    #[must_use]
    pub fn diagonal(&self) -> f32 {
        if self.is_empty() {
            0.0
        } else {
            (self.max - self.min).length()
        }
    }
}

/// Bounds of the deformed meshes (CPU reference deformation) in one pose; joint positions
/// count too, so a model without meshes still has bounds.
pub fn pose_bounds(model: &Model, pose: &PoseBuffers, aabb: &mut Aabb) {
    let mut scratch = DeformScratch::default();
    let mut positions = Vec::new();
    for (i, inst) in model.instances.iter().enumerate() {
        for p in 0..model.meshes[inst.mesh].primitives.len() {
            if model
                .deform_primitive(i, p, pose, &mut scratch, &mut positions, None)
                .is_ok()
            {
                positions.iter().for_each(|&v| aabb.add(v));
            }
        }
    }
    if model.instances.is_empty() {
        for m in &pose.model {
            aabb.add(m.w_axis.truncate());
        }
    }
}

/// Bounds over `samples` evenly spaced times of `clip` (or the rest pose without a clip).
pub fn clip_bounds(model: &Model, clip: Option<usize>, samples: usize) -> Aabb {
    let mut aabb = Aabb::EMPTY;
    let mut pose = model.pose_buffers();
    match clip.filter(|&c| c < model.clips.len()) {
        Some(c) => {
            let mut ctx = SamplingContext::new(&model.clips[c]);
            let duration = model.clips[c].duration;
            let samples = samples.max(1);
            for s in 0..samples {
                let t = if samples == 1 {
                    0.0
                } else {
                    duration * s as f32 / (samples - 1) as f32
                };
                if model.evaluate_clip(c, &mut ctx, t, &mut pose).is_ok() {
                    pose_bounds(model, &pose, &mut aabb);
                }
            }
        }
        None => pose_bounds(model, &pose, &mut aabb),
    }
    aabb
}

/// An orbit camera around `target`: yaw about +Y (0 looks down −Z from +Z), pitch up
/// from the horizon (positive looks down on the model), both in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The point orbited and looked at (model space).
    pub target: Vec3,
    /// Yaw about +Y, degrees (0 looks down −Z from +Z).
    pub yaw_deg: f32,
    /// Pitch up from the horizon, degrees (positive looks down on the model).
    pub pitch_deg: f32,
    /// Eye to target, metres.
    pub distance: f32,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
}

impl Camera {
    /// Frames `bounds` so that its bounding sphere fits the view, from the given angles;
    /// `distance` overrides the computed distance.
    #[must_use]
    pub fn framing(bounds: &Aabb, yaw_deg: f32, pitch_deg: f32, distance: Option<f32>) -> Camera {
        let fov_y_deg = 35.0f32;
        let (target, radius) = if bounds.is_empty() {
            (Vec3::ZERO, 1.0)
        } else {
            (bounds.center(), (bounds.diagonal() * 0.5).max(1e-4))
        };
        // The bounding sphere of the box is loose for most shapes: 0.85 of its fit distance.
        let fit = radius / (fov_y_deg.to_radians() * 0.5).sin() * 0.85;
        Camera {
            target,
            yaw_deg,
            pitch_deg,
            distance: distance
                .filter(|d| d.is_finite() && *d > 0.0)
                .unwrap_or(fit),
            fov_y_deg,
        }
    }

    /// Eye position (model space).
    #[must_use]
    pub fn eye(&self) -> Vec3 {
        let (yaw, pitch) = (self.yaw_deg.to_radians(), self.pitch_deg.to_radians());
        let dir = Vec3::new(
            yaw.sin() * pitch.cos(),
            pitch.sin(),
            yaw.cos() * pitch.cos(),
        );
        self.target + dir * self.distance
    }

    /// Projection × view for a viewport of `aspect` = width / height (depth 0..1, wgpu).
    #[must_use]
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let eye = self.eye();
        let up = if self.pitch_deg.abs() > 89.0 {
            Vec3::Z
        } else {
            Vec3::Y
        };
        let view = Mat4::look_at_rh(eye, self.target, up);
        let near = (self.distance * 0.01).max(1e-4);
        let far = self.distance * 10.0 + 1.0;
        Mat4::perspective_rh(self.fov_y_deg.to_radians(), aspect, near, far) * view
    }

    /// Unit direction towards the light: from above, over the camera's right shoulder.
    #[must_use]
    pub fn light_direction(&self) -> Vec3 {
        let to_eye = (self.eye() - self.target).normalize_or(Vec3::Z);
        let right = Vec3::Y.cross(to_eye).normalize_or(Vec3::X);
        (to_eye + Vec3::Y * 1.2 + right * 0.5).normalize()
    }
}
