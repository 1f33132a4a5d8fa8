//! Overlay geometry built on the CPU: ground grid, bones as lines, joints as dots.

use crate::camera::Aabb;
use crate::gpu::OverlayVertex;
use glam::Vec3;
use marionette_core::{Model, PoseBuffers, NO_PARENT};

/// Lines and triangles drawn after the meshes.
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    /// Depth-tested line list (the ground grid).
    pub lines: Vec<OverlayVertex>,
    /// Line list drawn on top of everything (bones).
    pub lines_on_top: Vec<OverlayVertex>,
    /// Triangle list drawn on top of everything (joint dots).
    pub triangles_on_top: Vec<OverlayVertex>,
}

fn vertex(p: Vec3, color: [f32; 4]) -> OverlayVertex {
    OverlayVertex {
        position: p.to_array(),
        color,
    }
}

impl Overlay {
    /// A square grid of `cells × cells` on the plane `y = bounds.min.y`, centred under the
    /// bounds, twice their horizontal size.
    pub fn add_grid(&mut self, bounds: &Aabb, cells: u32) {
        if bounds.is_empty() || cells == 0 {
            return;
        }
        let c = bounds.center();
        let half = ((bounds.max - bounds.min).length() * 0.75).max(1e-3);
        let y = bounds.min.y;
        let color = [0.35, 0.35, 0.38, 1.0];
        for i in 0..=cells {
            let f = -half + 2.0 * half * i as f32 / cells as f32;
            self.lines
                .push(vertex(Vec3::new(c.x + f, y, c.z - half), color));
            self.lines
                .push(vertex(Vec3::new(c.x + f, y, c.z + half), color));
            self.lines
                .push(vertex(Vec3::new(c.x - half, y, c.z + f), color));
            self.lines
                .push(vertex(Vec3::new(c.x + half, y, c.z + f), color));
        }
    }

    /// Bones (joint to parent) and joints (small octahedra of radius `dot_radius`, metres).
    /// Shows the skins' joints, or every node when the model has no skin.
    pub fn add_skeleton(&mut self, model: &Model, pose: &PoseBuffers, dot_radius: f32) {
        let n = model.skeleton.joint_count().min(pose.model.len());
        let mut shown = vec![model.skins.is_empty(); n];
        for s in &model.skins {
            for &j in &s.joints {
                if let Some(x) = shown.get_mut(j as usize) {
                    *x = true;
                }
            }
        }
        let bone = [1.0, 0.85, 0.1, 1.0];
        let dot = [1.0, 0.2, 0.1, 1.0];
        for j in 0..n {
            if !shown[j] {
                continue;
            }
            let p = pose.model[j].w_axis.truncate();
            let parent = model.skeleton.parents()[j];
            if parent != NO_PARENT && shown.get(parent as usize) == Some(&true) {
                let q = pose.model[parent as usize].w_axis.truncate();
                self.lines_on_top.push(vertex(q, bone));
                self.lines_on_top.push(vertex(p, bone));
            }
            let r = dot_radius;
            for sx in [-r, r] {
                for sy in [-r, r] {
                    for sz in [-r, r] {
                        self.triangles_on_top.push(vertex(p + Vec3::X * sx, dot));
                        self.triangles_on_top.push(vertex(p + Vec3::Y * sy, dot));
                        self.triangles_on_top.push(vertex(p + Vec3::Z * sz, dot));
                    }
                }
            }
        }
    }

    /// True when there is nothing to draw.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty() && self.lines_on_top.is_empty() && self.triangles_on_top.is_empty()
    }
}
