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

    /// Bones and joints (small octahedra of radius `dot_radius`, model units) as
    /// [`skeleton_bones`] picks them.
    pub fn add_skeleton(&mut self, model: &Model, pose: &PoseBuffers, dot_radius: f32) {
        let picked = skeleton_bones(model);
        let bone = [1.0, 0.85, 0.1, 1.0];
        let dot = [1.0, 0.2, 0.1, 1.0];
        let at = |j: usize| pose.model.get(j).map(|m| m.w_axis.truncate());
        for &(child, parent) in &picked.bones {
            if let (Some(p), Some(q)) = (at(child), at(parent)) {
                self.lines_on_top.push(vertex(q, bone));
                self.lines_on_top.push(vertex(p, bone));
            }
        }
        for &j in &picked.joints {
            let Some(p) = at(j) else { continue };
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

/// The joints and bones the skeleton overlay draws.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SkeletonBones {
    /// Joints drawn as dots, ascending.
    pub joints: Vec<usize>,
    /// Bones as (joint, drawn ancestor), both in `joints`.
    pub bones: Vec<(usize, usize)>,
}

/// What `--skeleton` draws: the skins' joints and the nodes that carry a mesh of their own
/// (rigid parts), each joined to its nearest drawn ancestor. Helper nodes outside the skins
/// (IK targets and poles, scene roots, cameras) are left out, and so are bones to them.
/// A model without skins or meshes (BVH, `.mcc`) shows every joint.
#[must_use]
pub fn skeleton_bones(model: &Model) -> SkeletonBones {
    let n = model.skeleton.joint_count();
    let parents = model.skeleton.parents();
    let mut shown = vec![model.skins.is_empty() && model.instances.is_empty(); n];
    let joints_of_skins = model.skins.iter().flat_map(|s| s.joints.iter().copied());
    let rigid = model
        .instances
        .iter()
        .filter(|i| i.skin.is_none())
        .map(|i| i.joint);
    for j in joints_of_skins.chain(rigid) {
        if let Some(x) = shown.get_mut(j as usize) {
            *x = true;
        }
    }
    let mut out = SkeletonBones::default();
    for j in (0..n).filter(|&j| shown[j]) {
        out.joints.push(j);
        let mut p = parents[j];
        while p != NO_PARENT && !shown[p as usize] {
            p = parents[p as usize];
        }
        if p != NO_PARENT {
            out.bones.push((j, p as usize));
        }
    }
    out
}
