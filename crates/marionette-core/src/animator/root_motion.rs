//! Root motion: the part of a clip's movement that belongs to the character, not the pose.
//!
//! A root joint and the components to extract are chosen once ([`RootMotionSettings`]).
//! At clip-local time `t` the joint's model-space transform `R(t)` (through its ancestors,
//! which must have uniform scale) gives the extracted components `E(t)`: horizontal (XZ)
//! or full translation, yaw (twist about +Y) or full rotation. The motion of the clip up to
//! `t`, relative to its first frame and in character space, is `D(t) = E(t) · E(0)⁻¹`, and
//! the pose keeps `D(t)⁻¹ · R(t)`, so a character placed at `C` shows `C · D(t) · D(t)⁻¹ ·
//! R(t) = C · R(t)`: extracted + remaining = original.
//!
//! Across loops the motion accumulates: with `L = D(duration)` (one pass), progress `p`
//! of a repeating clip played forward has moved `Lᵏ · D(local)` on pass `k`; played in
//! reverse `L⁻ᵏ · D(local)`; ping-pong and once do not accumulate. Each update reports
//! `Δ = A(p₀)⁻¹ · A(p₁)`, the motion between the two progresses in the character's frame at
//! the start of the update (apply it as `C ← C · Δ`), so reverse play negates it and `k`
//! loops give `Lᵏ`. Deltas of blended clips, layers and cross-fades are blended with the
//! same weights as the poses (translation lerp, rotation nlerp: ozz's `MotionBlendingJob`);
//! an inertialized transition reports the target's motion only; additive layers add none.

use crate::skeleton::{JointIndex, Skeleton, NO_PARENT};
use crate::soa::{SoaTransform, LANES};
use crate::transform::Transform;
use glam::{DQuat, DVec3, Quat, Vec3};

use super::error::AnimatorError;

/// Which translation components of the root joint become character motion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TranslationMotion {
    /// None: the root keeps its translation.
    None,
    /// X and Z (the ground plane, Y up); the root keeps its height.
    #[default]
    Horizontal,
    /// All three components.
    Full,
}

/// Which part of the root joint's rotation becomes character motion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum RotationMotion {
    /// None.
    None,
    /// The twist about +Y (heading); pitch and roll stay in the pose.
    #[default]
    Yaw,
    /// The whole rotation.
    Full,
}

/// Root-motion extraction settings of a [`super::Rig`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RootMotionSettings {
    /// The joint whose motion is extracted (usually the hips or a dedicated root).
    pub joint: JointIndex,
    /// Which part of the joint's translation is extracted.
    pub translation: TranslationMotion,
    /// Which part of the joint's rotation is extracted.
    pub rotation: RotationMotion,
}

impl RootMotionSettings {
    /// Horizontal translation + yaw of `joint` (the usual choice for locomotion).
    #[must_use]
    pub fn new(joint: JointIndex) -> Self {
        RootMotionSettings {
            joint,
            translation: TranslationMotion::Horizontal,
            rotation: RotationMotion::Yaw,
        }
    }
}

/// A rigid motion: rotation then translation, `x ↦ rotation · x + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootMotion {
    /// Translation, applied after the rotation (model units).
    pub translation: Vec3,
    /// Rotation, a unit quaternion.
    pub rotation: Quat,
}

impl Default for RootMotion {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl RootMotion {
    /// No motion.
    pub const IDENTITY: RootMotion = RootMotion {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
    };

    /// `self` then `next` in `self`'s frame: `x ↦ self(next(x))`.
    #[must_use]
    pub fn then(&self, next: &RootMotion) -> RootMotion {
        RootMotion {
            translation: self.translation + self.rotation * next.translation,
            rotation: (self.rotation * next.rotation).normalize(),
        }
    }

    /// The inverse motion.
    #[must_use]
    pub fn inverse(&self) -> RootMotion {
        let r = self.rotation.conjugate();
        RootMotion {
            translation: -(r * self.translation),
            rotation: r,
        }
    }

    /// `self` applied `n` times (negative: the inverse), by repeated squaring.
    #[must_use]
    pub fn pow(&self, n: i64) -> RootMotion {
        let (mut base, mut e) = if n < 0 {
            (self.inverse(), n.unsigned_abs())
        } else {
            (*self, n as u64)
        };
        let mut acc = RootMotion::IDENTITY;
        while e > 0 {
            if e & 1 == 1 {
                acc = acc.then(&base);
            }
            base = base.then(&base);
            e >>= 1;
        }
        acc
    }
}

/// Accumulated character motion in f64 (long sessions: an hour of walking stays exact to
/// well below a millimetre).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootMotionAccum {
    /// Accumulated translation (model units).
    pub translation: DVec3,
    /// Accumulated rotation, a unit quaternion.
    pub rotation: DQuat,
}

impl Default for RootMotionAccum {
    fn default() -> Self {
        RootMotionAccum {
            translation: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
        }
    }
}

impl RootMotionAccum {
    /// `self ← self · delta`.
    pub fn apply(&mut self, delta: &RootMotion) {
        let q = DQuat::from_xyzw(
            f64::from(delta.rotation.x),
            f64::from(delta.rotation.y),
            f64::from(delta.rotation.z),
            f64::from(delta.rotation.w),
        );
        self.translation += self.rotation * delta.translation.as_dvec3();
        self.rotation = (self.rotation * q).normalize();
    }
}

/// Weighted sum of motions (translation lerp, rotation nlerp in the first one's hemisphere).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct MotionSum {
    translation: Vec3,
    rotation: glam::Vec4,
    weight: f32,
}

impl MotionSum {
    pub(crate) fn add(&mut self, m: &RootMotion, w: f32) {
        if w <= 0.0 {
            return;
        }
        let q = glam::Vec4::from(m.rotation);
        let sign = if self.weight > 0.0 && self.rotation.dot(q) < 0.0 {
            -1.0
        } else {
            1.0
        };
        self.translation += m.translation * w;
        self.rotation += q * (w * sign);
        self.weight += w;
    }

    /// The blend, or `None` when nothing was added.
    pub(crate) fn finish_weighted(&self) -> Option<RootMotion> {
        (self.weight > 0.0).then(|| self.finish())
    }

    pub(crate) fn finish(&self) -> RootMotion {
        if self.weight <= 0.0 {
            return RootMotion::IDENTITY;
        }
        let len = self.rotation.length();
        RootMotion {
            translation: self.translation / self.weight,
            rotation: if len > 1e-12 {
                Quat::from_vec4(self.rotation / len)
            } else {
                Quat::IDENTITY
            },
        }
    }
}

/// `lerp(a, b, w)` of two motions.
pub(crate) fn lerp_motion(a: &RootMotion, b: &RootMotion, w: f32) -> RootMotion {
    let mut s = MotionSum::default();
    s.add(a, 1.0 - w);
    s.add(b, w);
    if w >= 1.0 {
        *b
    } else if w <= 0.0 {
        *a
    } else {
        s.finish()
    }
}

/// The extraction set up for one skeleton: the joint, its ancestors, the components.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Extractor {
    pub settings: RootMotionSettings,
    /// Ancestors of the joint, root first.
    ancestors: Vec<JointIndex>,
}

/// A joint's transform read from a SoA pose.
#[inline]
fn lane(pose: &[SoaTransform], j: JointIndex) -> Transform {
    pose[j as usize / LANES].lane(j as usize % LANES)
}

/// Similarity `(translation, rotation, uniform scale)`.
#[derive(Clone, Copy)]
struct Similarity {
    t: Vec3,
    q: Quat,
    s: f32,
}

impl Extractor {
    pub(crate) fn new(
        skeleton: &Skeleton,
        settings: RootMotionSettings,
    ) -> Result<Self, AnimatorError> {
        let n = skeleton.joint_count();
        if settings.joint as usize >= n {
            return Err(AnimatorError::RootMotion(format!(
                "joint {} is past the skeleton's {n} joints",
                settings.joint
            )));
        }
        let parents = skeleton.parents();
        let mut ancestors = Vec::new();
        let mut p = parents[settings.joint as usize];
        while p != NO_PARENT {
            ancestors.push(p);
            p = parents[p as usize];
        }
        ancestors.reverse();
        for &a in &ancestors {
            let s = skeleton.rest_pose()[a as usize].scale;
            if (s.x - s.y).abs() > 1e-5 * s.x.abs() || (s.x - s.z).abs() > 1e-5 * s.x.abs() {
                return Err(AnimatorError::RootMotion(format!(
                    "ancestor '{}' of the root joint has non-uniform scale {s}",
                    skeleton.names()[a as usize]
                )));
            }
        }
        Ok(Extractor {
            settings,
            ancestors,
        })
    }

    /// The parent's model-space similarity in `pose`.
    fn parent(&self, pose: &[SoaTransform]) -> Similarity {
        let mut acc = Similarity {
            t: Vec3::ZERO,
            q: Quat::IDENTITY,
            s: 1.0,
        };
        for &a in &self.ancestors {
            let l = lane(pose, a);
            acc = Similarity {
                t: acc.t + acc.q * (l.translation * acc.s),
                q: (acc.q * l.rotation).normalize(),
                s: acc.s * l.scale.x,
            };
        }
        acc
    }

    /// Extracted components `E` of the joint's model transform in `pose`.
    pub(crate) fn extract(&self, pose: &[SoaTransform]) -> RootMotion {
        let p = self.parent(pose);
        let l = lane(pose, self.settings.joint);
        let t = p.t + p.q * (l.translation * p.s);
        let q = (p.q * l.rotation).normalize();
        let translation = match self.settings.translation {
            TranslationMotion::None => Vec3::ZERO,
            TranslationMotion::Horizontal => Vec3::new(t.x, 0.0, t.z),
            TranslationMotion::Full => t,
        };
        let rotation = match self.settings.rotation {
            RotationMotion::None => Quat::IDENTITY,
            RotationMotion::Yaw => yaw(q),
            RotationMotion::Full => q,
        };
        RootMotion {
            translation,
            rotation,
        }
    }

    /// Rewrites the joint in `pose` so its model transform becomes `D⁻¹ · R`.
    pub(crate) fn remove(&self, pose: &mut [SoaTransform], d: &RootMotion) {
        let p = self.parent(pose);
        let j = self.settings.joint as usize;
        let mut l = pose[j / LANES].lane(j % LANES);
        // K = P⁻¹ · D⁻¹ · P (rigid when P is a similarity).
        let (pq_inv, dq_inv) = (p.q.conjugate(), d.rotation.conjugate());
        let kq = (pq_inv * dq_inv * p.q).normalize();
        let kt = pq_inv * (dq_inv * (p.t - d.translation) - p.t) / p.s;
        l.translation = kq * l.translation + kt;
        l.rotation = (kq * l.rotation).normalize();
        pose[j / LANES].set_lane(j % LANES, &l);
    }
}

/// The twist of `q` about +Y (unit; identity when `q` is a pure 180° swing).
#[must_use]
pub fn yaw(q: Quat) -> Quat {
    let v = glam::Vec4::new(0.0, q.y, 0.0, q.w);
    let len = v.length();
    if len > 1e-9 {
        let v = v / len;
        let v = if v.w < 0.0 { -v } else { v };
        Quat::from_vec4(v)
    } else {
        Quat::IDENTITY
    }
}
