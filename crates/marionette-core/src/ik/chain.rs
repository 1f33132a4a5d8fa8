//! Chains of any length: FABRIK (forward and backward reaching) and CCD (cyclic
//! coordinate descent), within per-joint limits (a swing cone and a twist range relative
//! to the rest pose), stopping at an iteration count or a distance tolerance.
//!
//! Limits are enforced on rotations, as the last step of every joint update, so no
//! iteration ever leaves a joint outside its limits: FABRIK's reaching passes move
//! positions, each joint is then turned towards its new child position, clamped, and the
//! chain is re-read from the clamped rotations before the next pass.

use glam::{Affine3A, Mat4, Quat, Vec3, Vec3A};

use super::error::{check_finite, check_joint, IkError};
use super::math::{affine, arc, inverse3};
use super::pose::PoseAccess;
use crate::skeleton::{JointIndex, Skeleton, NO_PARENT};
use crate::soa::SoaTransform;
use crate::transform::Transform;

/// Most joints a [`ChainIk`] may hold (its solve works in fixed-size stack buffers).
pub const MAX_CHAIN_JOINTS: usize = 32;

/// Which algorithm a chain uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChainSolver {
    /// Forward And Backward Reaching Inverse Kinematics (Aristidou & Lasenby, 2011).
    Fabrik,
    /// Cyclic Coordinate Descent: each joint from the tip to the root turns the end
    /// towards the target.
    Ccd,
}

/// Iteration and tolerance limits of a chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainSettings {
    /// The algorithm.
    pub solver: ChainSolver,
    /// Most passes per solve (at least 1).
    pub max_iterations: u32,
    /// Distance from the target under which it counts as reached, model units (> 0).
    pub tolerance_m: f32,
}

impl Default for ChainSettings {
    /// FABRIK, 16 iterations, 1e-4 units.
    fn default() -> Self {
        ChainSettings {
            solver: ChainSolver::Fabrik,
            max_iterations: 16,
            tolerance_m: 1e-4,
        }
    }
}

/// Limits of one chain joint, relative to its rest local rotation: the swing moves the
/// bone (the direction to the next chain joint) within a cone about its rest direction,
/// the twist turns the joint about the bone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// Half-angle of the swing cone, radians in [0, π].
    pub swing_max_rad: f32,
    /// Least twist about the bone, radians in [−π, 0].
    pub twist_min_rad: f32,
    /// Most twist about the bone, radians in [0, π].
    pub twist_max_rad: f32,
}

impl JointLimit {
    /// No limit.
    pub const FREE: JointLimit = JointLimit {
        swing_max_rad: std::f32::consts::PI,
        twist_min_rad: -std::f32::consts::PI,
        twist_max_rad: std::f32::consts::PI,
    };

    fn validate(&self) -> Result<(), IkError> {
        use std::f32::consts::PI;
        check_finite("joint limit swing_max_rad", self.swing_max_rad)?;
        check_finite("joint limit twist_min_rad", self.twist_min_rad)?;
        check_finite("joint limit twist_max_rad", self.twist_max_rad)?;
        let ok = (0.0..=PI).contains(&self.swing_max_rad)
            && (-PI..=0.0).contains(&self.twist_min_rad)
            && (0.0..=PI).contains(&self.twist_max_rad);
        if ok {
            Ok(())
        } else {
            Err(IkError::Invalid {
                what: "joint limit",
                reason: format!(
                    "swing {} must be in [0, π], twist [{}, {}] must contain 0 within [−π, π]",
                    self.swing_max_rad, self.twist_min_rad, self.twist_max_rad
                ),
            })
        }
    }

    /// Whether a rotation relative to the rest pose, with the bone along unit `axis`
    /// (joint space), is within the limit, allowing `tolerance_rad`.
    #[must_use]
    pub fn contains(&self, relative: Quat, axis: Vec3, tolerance_rad: f32) -> bool {
        let (swing, twist) = swing_twist(relative, axis);
        let swing_angle = 2.0 * swing.w.abs().min(1.0).acos();
        let twist_angle = twist_angle(twist, Vec3A::from(axis));
        swing_angle <= self.swing_max_rad + tolerance_rad
            && twist_angle >= self.twist_min_rad - tolerance_rad
            && twist_angle <= self.twist_max_rad + tolerance_rad
    }

    /// `relative` moved to the nearest rotation within the limit (swing and twist clamped
    /// separately).
    fn clamp(&self, relative: Quat, axis: Vec3A) -> Quat {
        let (swing, twist) = swing_twist(relative, Vec3::from(axis));
        let t = twist_angle(twist, axis);
        let twist = if t < self.twist_min_rad || t > self.twist_max_rad {
            Quat::from_axis_angle(
                Vec3::from(axis),
                t.clamp(self.twist_min_rad, self.twist_max_rad),
            )
        } else {
            twist
        };
        let swing = if swing.w < 0.0 { -swing } else { swing };
        let half = swing.w.min(1.0).acos();
        let swing = if 2.0 * half > self.swing_max_rad {
            let v = Vec3::new(swing.x, swing.y, swing.z);
            let l = v.length();
            if l > 0.0 {
                Quat::from_axis_angle(v / l, self.swing_max_rad)
            } else {
                Quat::IDENTITY
            }
        } else {
            swing
        };
        swing * twist
    }
}

/// Splits `q` into `swing * twist`, `twist` a rotation about unit `axis` and `swing` a
/// rotation about an axis perpendicular to it. A half-turn swing has no defined twist:
/// identity then.
#[must_use]
pub fn swing_twist(q: Quat, axis: Vec3) -> (Quat, Quat) {
    let along = axis * axis.dot(Vec3::new(q.x, q.y, q.z));
    let t = Quat::from_xyzw(along.x, along.y, along.z, q.w);
    let l2 = t.length_squared();
    let twist = if l2 > 1e-12 {
        t * (1.0 / l2.sqrt())
    } else {
        Quat::IDENTITY
    };
    (q * twist.conjugate(), twist)
}

/// Signed angle of a twist about `axis`, in (−π, π].
fn twist_angle(twist: Quat, axis: Vec3A) -> f32 {
    let s = axis.dot(Vec3A::new(twist.x, twist.y, twist.z));
    let (s, w) = if twist.w < 0.0 {
        (-s, -twist.w)
    } else {
        (s, twist.w)
    };
    2.0 * s.atan2(w)
}

/// The outcome of a chain solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainResult {
    /// Whether the end is within the tolerance of the target.
    pub reached: bool,
    /// Passes run.
    pub iterations: u32,
    /// Distance from the end to the target after the solve, model units.
    pub error_m: f32,
}

/// A chain of a skeleton, checked once: each joint the child of the one before, root
/// first; the last joint is the end that reaches (it does not turn).
#[derive(Clone, Debug, PartialEq)]
pub struct ChainIk {
    joints: Vec<JointIndex>,
    parent: JointIndex,
    limits: Vec<JointLimit>,
    rest: Vec<Quat>,
    axes: Vec<Vec3A>,
    settings: ChainSettings,
}

impl ChainIk {
    /// Sets up `joints` (root first, 2 to [`MAX_CHAIN_JOINTS`]) with one limit per turning
    /// joint (`joints.len() − 1` of them, or none for a free chain).
    pub fn new(
        skeleton: &Skeleton,
        joints: &[JointIndex],
        limits: &[JointLimit],
        settings: ChainSettings,
    ) -> Result<Self, IkError> {
        let n = joints.len();
        if !(2..=MAX_CHAIN_JOINTS).contains(&n) {
            return Err(IkError::Invalid {
                what: "chain joints",
                reason: format!("{n} joints; a chain has 2 to {MAX_CHAIN_JOINTS}"),
            });
        }
        for &j in joints {
            check_joint("chain joint", j, skeleton.joint_count())?;
        }
        let parents = skeleton.parents();
        for w in joints.windows(2) {
            if parents[w[1] as usize] != w[0] {
                return Err(IkError::NotInChain {
                    what: "chain",
                    parent: w[0],
                    child: w[1],
                    relation: "a child",
                });
            }
        }
        let limits = if limits.is_empty() {
            vec![JointLimit::FREE; n - 1]
        } else if limits.len() == n - 1 {
            limits.to_vec()
        } else {
            return Err(IkError::Invalid {
                what: "chain limits",
                reason: format!("{} limits for {} turning joints", limits.len(), n - 1),
            });
        };
        for l in &limits {
            l.validate()?;
        }
        if settings.max_iterations == 0 {
            return Err(IkError::Invalid {
                what: "chain max_iterations",
                reason: "must be at least 1".into(),
            });
        }
        check_finite("chain tolerance_m", settings.tolerance_m)?;
        if settings.tolerance_m <= 0.0 {
            return Err(IkError::Invalid {
                what: "chain tolerance_m",
                reason: format!("{} must be > 0", settings.tolerance_m),
            });
        }
        let rest_pose = skeleton.rest_pose();
        let mut axes = Vec::with_capacity(n - 1);
        for (i, w) in joints.windows(2).enumerate() {
            let bone = rest_pose[w[1] as usize].translation;
            if bone.length_squared() == 0.0 {
                return Err(IkError::Invalid {
                    what: "chain",
                    reason: format!(
                        "bone {i} (joint {} → {}) has zero length at rest",
                        w[0], w[1]
                    ),
                });
            }
            axes.push(Vec3A::from(bone.normalize()));
        }
        Ok(ChainIk {
            parent: parents[joints[0] as usize],
            rest: joints[..n - 1]
                .iter()
                .map(|&j| rest_pose[j as usize].rotation)
                .collect(),
            joints: joints.to_vec(),
            limits,
            axes,
            settings,
        })
    }

    /// The chain's joints, root first.
    #[must_use]
    pub fn joints(&self) -> &[JointIndex] {
        &self.joints
    }

    /// Turning joint `i`'s limit.
    #[must_use]
    pub fn limits(&self) -> &[JointLimit] {
        &self.limits
    }

    /// The bone axis of turning joint `i` (joint space, unit): the rest direction to the
    /// next chain joint, about which twist is measured.
    #[must_use]
    pub fn bone_axis(&self, i: usize) -> Vec3 {
        Vec3::from(self.axes[i])
    }

    /// Rest local rotation of turning joint `i`, which the limits are relative to.
    #[must_use]
    pub fn rest_rotation(&self, i: usize) -> Quat {
        self.rest[i]
    }

    /// The settings given at construction.
    #[must_use]
    pub fn settings(&self) -> &ChainSettings {
        &self.settings
    }

    /// Solves on `local` (the pose, AoS), with `model` its model matrices (only the chain
    /// root's parent is read): the chain's local rotations are replaced, blended from the
    /// input by `weight`. Refresh the model matrices below the root afterwards.
    ///
    /// # Panics
    /// If `model` or `local` is shorter than the skeleton it was set up on.
    pub fn solve(
        &self,
        model: &[Mat4],
        local: &mut [Transform],
        target: Vec3,
        weight: f32,
    ) -> ChainResult {
        self.solve_pose(model, local, target, weight)
    }

    /// [`ChainIk::solve`] on an SoA pose.
    pub fn solve_soa(
        &self,
        model: &[Mat4],
        local: &mut [SoaTransform],
        target: Vec3,
        weight: f32,
    ) -> ChainResult {
        self.solve_pose(model, local, target, weight)
    }

    pub(crate) fn solve_pose<P: PoseAccess + ?Sized>(
        &self,
        model: &[Mat4],
        local: &mut P,
        target: Vec3,
        weight: f32,
    ) -> ChainResult {
        let mut chain = [Transform::IDENTITY; MAX_CHAIN_JOINTS];
        let n = self.joints.len();
        for (c, &j) in chain.iter_mut().zip(&self.joints) {
            *c = local.get(j as usize);
        }
        let r = self.solve_chain(self.parent_model(model), &mut chain[..n], target, weight);
        for (c, &j) in chain.iter().zip(&self.joints[..n - 1]) {
            let mut t = local.get(j as usize);
            if t.rotation != c.rotation {
                t.rotation = c.rotation;
                local.set(j as usize, &t);
            }
        }
        r
    }

    fn parent_model(&self, model: &[Mat4]) -> Affine3A {
        if self.parent == NO_PARENT {
            Affine3A::IDENTITY
        } else {
            affine(&model[self.parent as usize])
        }
    }

    /// The solve on the chain's own local transforms.
    fn solve_chain(
        &self,
        parent: Affine3A,
        chain: &mut [Transform],
        target: Vec3,
        weight: f32,
    ) -> ChainResult {
        let n = chain.len();
        let mut world = [Affine3A::IDENTITY; MAX_CHAIN_JOINTS];
        forward_kinematics(parent, chain, &mut world, 0);
        let end_error =
            |world: &[Affine3A]| (world[n - 1].translation - Vec3A::from(target)).length();
        let error = end_error(&world);
        if !target.is_finite() || weight.is_nan() || weight <= 0.0 {
            return ChainResult {
                reached: error <= self.settings.tolerance_m,
                iterations: 0,
                error_m: error,
            };
        }
        let mut original = [Quat::IDENTITY; MAX_CHAIN_JOINTS];
        for (o, c) in original.iter_mut().zip(chain.iter()) {
            *o = c.rotation;
        }
        let target_a = Vec3A::from(target);
        let mut iterations = 0;
        let mut error = error;
        let mut positions = [Vec3A::ZERO; MAX_CHAIN_JOINTS];
        let mut lengths = [0.0f32; MAX_CHAIN_JOINTS];
        while iterations < self.settings.max_iterations && error > self.settings.tolerance_m {
            iterations += 1;
            match self.settings.solver {
                ChainSolver::Ccd => {
                    for i in (0..n - 1).rev() {
                        let p = world[i].translation;
                        let end = world[n - 1].translation;
                        self.turn_towards(i, chain, &world, end - p, target_a - p);
                        forward_kinematics(parent, chain, &mut world, i);
                    }
                }
                ChainSolver::Fabrik => {
                    for i in 0..n {
                        positions[i] = world[i].translation;
                    }
                    for i in 0..n - 1 {
                        lengths[i] = (positions[i + 1] - positions[i]).length();
                    }
                    let root = positions[0];
                    positions[n - 1] = target_a;
                    for i in (0..n - 1).rev() {
                        let d = (positions[i] - positions[i + 1]).normalize_or_zero();
                        positions[i] = positions[i + 1] + d * lengths[i];
                    }
                    positions[0] = root;
                    for i in 0..n - 1 {
                        let d = (positions[i + 1] - positions[i]).normalize_or_zero();
                        positions[i + 1] = positions[i] + d * lengths[i];
                    }
                    // Rotations from the new positions, root first, clamped as they go.
                    for i in 0..n - 1 {
                        let p = world[i].translation;
                        let child = world[i + 1].translation;
                        self.turn_towards(i, chain, &world, child - p, positions[i + 1] - p);
                        forward_kinematics(parent, chain, &mut world, i);
                    }
                }
            }
            error = end_error(&world);
        }
        if weight < 1.0 {
            for (c, &o) in chain.iter_mut().zip(&original[..n - 1]) {
                c.rotation = o.slerp(c.rotation, weight);
            }
            forward_kinematics(parent, chain, &mut world, 0);
            error = end_error(&world);
        }
        ChainResult {
            reached: error <= self.settings.tolerance_m,
            iterations,
            error_m: error,
        }
    }

    /// Turns chain joint `i` so that model-space direction `from` (from the joint) points
    /// along `to`, then clamps it to its limit.
    fn turn_towards(
        &self,
        i: usize,
        chain: &mut [Transform],
        world: &[Affine3A],
        from: Vec3A,
        to: Vec3A,
    ) {
        let Some(inv) = inverse3(&world[i].matrix3) else {
            return;
        };
        let correction = arc(inv * from, inv * to, self.axes[i]);
        let q = (chain[i].rotation * correction).normalize();
        if self.limits[i] == JointLimit::FREE {
            chain[i].rotation = q;
            return;
        }
        let rest = self.rest[i];
        let relative = rest.conjugate() * q;
        chain[i].rotation = (rest * self.limits[i].clamp(relative, self.axes[i])).normalize();
    }
}

/// `world[i] = world[i − 1] · local(i)` from chain joint `from` on (`world[0]` from
/// `parent`).
fn forward_kinematics(parent: Affine3A, chain: &[Transform], world: &mut [Affine3A], from: usize) {
    for i in from..chain.len() {
        let t = &chain[i];
        let m = Affine3A::from_scale_rotation_translation(t.scale, t.rotation, t.translation);
        world[i] = if i == 0 { parent * m } else { world[i - 1] * m };
    }
}
