//! Applying corrections to a pose and refreshing the model matrices below them.

use glam::{Affine3A, Mat4, Quat};

use super::math::affine;
use crate::skeleton::{JointIndex, Skeleton, NO_PARENT};
use crate::soa::{SoaTransform, LANES};
use crate::transform::Transform;

/// `local[joint].rotation = local[joint].rotation * correction` (renormalized); an
/// identity correction leaves the pose bit for bit as it was.
///
/// # Panics
/// If `joint` is not in `local`.
pub fn apply_correction(local: &mut [Transform], joint: JointIndex, correction: Quat) {
    if correction == Quat::IDENTITY {
        return;
    }
    let t = &mut local[joint as usize];
    t.rotation = (t.rotation * correction).normalize();
}

/// [`apply_correction`] on an SoA pose (joint `j` is lane `j % 4` of group `j / 4`).
pub fn apply_correction_soa(local: &mut [SoaTransform], joint: JointIndex, correction: Quat) {
    if correction == Quat::IDENTITY {
        return;
    }
    let j = joint as usize;
    let r = &mut local[j / LANES].rotation;
    let q = r.lane(j % LANES);
    r.set_lane(j % LANES, (q * correction).normalize());
}

/// `joint` and every joint below it, parents first (what [`update_model`] walks); built
/// once, when a job is set up.
#[must_use]
pub fn descendants(skeleton: &Skeleton, joint: JointIndex) -> Vec<JointIndex> {
    let parents = skeleton.parents();
    let mut below = vec![false; parents.len()];
    let mut out = Vec::new();
    for j in joint as usize..parents.len() {
        let p = parents[j];
        if j == joint as usize || (p != NO_PARENT && below[p as usize]) {
            below[j] = true;
            out.push(j as JointIndex);
        }
    }
    out
}

/// Recomputes `model[j] = model[parent(j)] · local(j)` for each joint of `joints` (a list
/// from [`descendants`]: parents first), reading local transforms through `local_of`.
/// Roots in the list are taken relative to the identity.
pub fn update_model(
    parents: &[JointIndex],
    joints: &[JointIndex],
    local_of: impl Fn(usize) -> Transform,
    model: &mut [Mat4],
) {
    for &j in joints {
        let j = j as usize;
        let t = local_of(j);
        let m = Affine3A::from_scale_rotation_translation(t.scale, t.rotation, t.translation);
        let p = parents[j];
        model[j] = if p == NO_PARENT {
            Mat4::from(m)
        } else {
            Mat4::from(affine(&model[p as usize]) * m)
        };
    }
}

/// Reading and writing one joint of a pose, AoS or SoA.
pub(crate) trait PoseAccess {
    /// Joint `joint`'s local transform.
    fn get(&self, joint: usize) -> Transform;
    /// Sets joint `joint`'s local transform.
    fn set(&mut self, joint: usize, t: &Transform);
    /// `rotation = rotation * correction` (identity leaves the joint untouched).
    fn rotate(&mut self, joint: usize, correction: glam::Quat) {
        if correction == glam::Quat::IDENTITY {
            return;
        }
        let mut t = self.get(joint);
        t.rotation = (t.rotation * correction).normalize();
        self.set(joint, &t);
    }
}

impl PoseAccess for [Transform] {
    fn get(&self, joint: usize) -> Transform {
        self[joint]
    }
    fn set(&mut self, joint: usize, t: &Transform) {
        self[joint] = *t;
    }
}

impl PoseAccess for [SoaTransform] {
    fn get(&self, joint: usize) -> Transform {
        self[joint / LANES].lane(joint % LANES)
    }
    fn set(&mut self, joint: usize, t: &Transform) {
        self[joint / LANES].set_lane(joint % LANES, t);
    }
}
