//! Foot placement: feet onto uneven ground. The pelvis is lowered so that the lower foot
//! can reach, each leg is solved with [`TwoBoneIk`] (the knee keeps the side it had), and
//! each ankle turns from flat ground to the ground's normal, all blended by one weight.

use std::sync::Arc;

use glam::{Mat4, Vec3, Vec3A};

use super::error::{check_finite, check_joint, IkError};
use super::math::{affine, arc, inverse3, weighted};

use super::pose::{descendants, update_model, PoseAccess};
use super::two_bone::{TwoBoneGoal, TwoBoneIk};
use crate::skeleton::{JointIndex, Skeleton, NO_PARENT};
use crate::soa::SoaTransform;
use crate::transform::Transform;

/// The ground under the character, model space.
#[derive(Clone)]
pub enum Ground {
    /// A plane through `point` with unit `normal` (not horizontal-facing: `normal.y > 0`).
    Plane {
        /// A point of the plane.
        point: Vec3,
        /// Its unit normal, pointing up.
        normal: Vec3,
    },
    /// A height field: `(x, z) → (height y, unit normal)`.
    Height(Arc<dyn Fn(f32, f32) -> (f32, Vec3) + Send + Sync>),
}

impl std::fmt::Debug for Ground {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Ground::Plane { point, normal } => f
                .debug_struct("Plane")
                .field("point", point)
                .field("normal", normal)
                .finish(),
            Ground::Height(_) => f.write_str("Height(..)"),
        }
    }
}

impl Ground {
    /// The flat ground `y = 0`.
    pub const FLAT: Ground = Ground::Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
    };

    /// Height and normal of the ground at `(x, z)` (a plane facing sideways counts as flat
    /// at its point's height).
    #[must_use]
    pub fn at(&self, x: f32, z: f32) -> (f32, Vec3) {
        match self {
            Ground::Plane { point, normal } => {
                if normal.y > 1e-6 {
                    let y =
                        point.y - (normal.x * (x - point.x) + normal.z * (z - point.z)) / normal.y;
                    (y, *normal)
                } else {
                    (point.y, Vec3::Y)
                }
            }
            Ground::Height(f) => f(x, z),
        }
    }
}

/// One leg of a [`FootPlacement`].
#[derive(Clone, Debug, PartialEq)]
pub struct Leg {
    /// Hip → knee → ankle.
    pub ik: TwoBoneIk,
    /// Model-space direction the knee points to where the leg is straight in the animation
    /// (usually the character's forward); otherwise the knee keeps its animated side.
    pub knee_forward: Vec3,
}

/// The outcome of a foot-placement solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootResult {
    /// How far the pelvis moved along model Y (≤ 0), model units, after the weight.
    pub pelvis_offset_m: f32,
    /// Whether each leg's ankle reached its target.
    pub reached: [bool; 2],
    /// The larger distance of an ankle from its target after the solve, model units.
    pub error_m: f32,
}

/// Foot placement for a two-legged character, checked once.
#[derive(Clone, Debug)]
pub struct FootPlacement {
    pelvis: JointIndex,
    legs: [Leg; 2],
    /// The animation's own ground height (model Y): ankles keep their height above it,
    /// measured along the new ground's normal.
    pub animation_ground_y: f32,
    parents: Vec<JointIndex>,
    below_pelvis: Vec<JointIndex>,
    below_hips: [Vec<JointIndex>; 2],
    below_ankles: [Vec<JointIndex>; 2],
}

impl FootPlacement {
    /// Sets up `pelvis` (an ancestor of both hips) and two legs of `skeleton`.
    pub fn new(skeleton: &Skeleton, pelvis: JointIndex, legs: [Leg; 2]) -> Result<Self, IkError> {
        check_joint("foot placement pelvis", pelvis, skeleton.joint_count())?;
        for leg in &legs {
            if !super::is_ancestor(skeleton, pelvis, leg.ik.start) {
                return Err(IkError::NotInChain {
                    what: "foot placement pelvis → hip",
                    parent: pelvis,
                    child: leg.ik.start,
                    relation: "a descendant",
                });
            }
            for c in leg.knee_forward.to_array() {
                check_finite("foot placement knee_forward", c)?;
            }
        }
        Ok(FootPlacement {
            pelvis,
            below_pelvis: descendants(skeleton, pelvis),
            below_hips: [
                descendants(skeleton, legs[0].ik.start),
                descendants(skeleton, legs[1].ik.start),
            ],
            below_ankles: [
                descendants(skeleton, legs[0].ik.end),
                descendants(skeleton, legs[1].ik.end),
            ],
            legs,
            animation_ground_y: 0.0,
            parents: skeleton.parents().to_vec(),
        })
    }

    /// The legs.
    #[must_use]
    pub fn legs(&self) -> &[Leg; 2] {
        &self.legs
    }

    /// The pelvis joint.
    #[must_use]
    pub fn pelvis(&self) -> JointIndex {
        self.pelvis
    }

    /// Places the feet of `local` (AoS) on `ground`; `model` holds its model matrices and
    /// is kept up to date.
    ///
    /// # Panics
    /// If `local` or `model` is shorter than the skeleton it was set up on.
    pub fn solve(
        &self,
        local: &mut [Transform],
        model: &mut [Mat4],
        ground: &Ground,
        weight: f32,
    ) -> FootResult {
        self.solve_pose(local, model, ground, weight)
    }

    /// [`FootPlacement::solve`] on an SoA pose.
    pub fn solve_soa(
        &self,
        local: &mut [SoaTransform],
        model: &mut [Mat4],
        ground: &Ground,
        weight: f32,
    ) -> FootResult {
        self.solve_pose(local, model, ground, weight)
    }

    pub(crate) fn solve_pose<P: PoseAccess + ?Sized>(
        &self,
        local: &mut P,
        model: &mut [Mat4],
        ground: &Ground,
        weight: f32,
    ) -> FootResult {
        let mut result = FootResult {
            pelvis_offset_m: 0.0,
            reached: [false; 2],
            error_m: 0.0,
        };
        if weight.is_nan() || weight <= 0.0 {
            return result;
        }
        let w = weight.min(1.0);
        // Targets from the animated ankles.
        let mut targets = [Vec3::ZERO; 2];
        let mut normals = [Vec3::Y; 2];
        let mut drop = 0.0f32;
        for (i, leg) in self.legs.iter().enumerate() {
            let p = model[leg.ik.end as usize].w_axis.truncate();
            let (h, n) = ground.at(p.x, p.z);
            let (h, n) = if h.is_finite() && n.is_finite() && n.y > 0.0 {
                (h, n.normalize())
            } else {
                (self.animation_ground_y, Vec3::Y)
            };
            let target = Vec3::new(p.x, h, p.z) + n * (p.y - self.animation_ground_y);
            targets[i] = p.lerp(target, w);
            normals[i] = n;
            drop = drop.min(targets[i].y - p.y);
        }
        // Lower the pelvis so the lower foot's leg keeps its length.
        if drop < 0.0 {
            let p = self.pelvis as usize;
            let parent = self.parents[p];
            let delta = if parent == NO_PARENT {
                Some(Vec3A::new(0.0, drop, 0.0))
            } else {
                inverse3(&affine(&model[parent as usize]).matrix3)
                    .map(|inv| inv * Vec3A::new(0.0, drop, 0.0))
            };
            if let Some(d) = delta {
                let mut t = local.get(p);
                t.translation += Vec3::from(d);
                local.set(p, &t);
                update_model(&self.parents, &self.below_pelvis, |j| local.get(j), model);
                result.pelvis_offset_m = drop;
            }
        }
        for (i, leg) in self.legs.iter().enumerate() {
            let ik = &leg.ik;
            let animated = rotation_of(&model[ik.end as usize]);
            let pos = |j: JointIndex| model[j as usize].w_axis.truncate();
            let (s, m, e) = (pos(ik.start), pos(ik.mid), pos(ik.end));
            let axis = e - s;
            let knee = (m - s) - axis * ((m - s).dot(axis) / axis.length_squared().max(1e-30));
            let pole = if knee.length_squared() > 1e-8 * axis.length_squared() {
                knee
            } else {
                leg.knee_forward
            };
            let c = ik.solve(model, &TwoBoneGoal::new(targets[i], pole));
            result.reached[i] = c.reached;
            local.rotate(ik.start as usize, c.start);
            local.rotate(ik.mid as usize, c.mid);
            update_model(&self.parents, &self.below_hips[i], |j| local.get(j), model);
            let reached_at = model[ik.end as usize].w_axis.truncate();
            result.error_m = result.error_m.max((reached_at - targets[i]).length());
            // The ankle keeps its animated orientation, turned from flat ground to the
            // ground's slope: model rotation `slope · animated`.
            let a = ik.end as usize;
            let slope = weighted(arc(Vec3A::Y, Vec3A::from(normals[i]), Vec3A::X), w);
            let now = rotation_of(&model[a]);
            let turn = now.conjugate() * slope * animated;
            if turn.is_finite() {
                local.rotate(a, turn.normalize());
                update_model(
                    &self.parents,
                    &self.below_ankles[i],
                    |j| local.get(j),
                    model,
                );
            }
        }
        result
    }
}

/// The rotation of a model matrix (its scale divided out).
fn rotation_of(m: &Mat4) -> glam::Quat {
    let (_, r, _) = affine(m).to_scale_rotation_translation();
    r
}
