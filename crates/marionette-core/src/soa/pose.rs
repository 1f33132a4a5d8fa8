//! Structure-of-arrays joint poses: four joints per [`SoaTransform`], one SIMD lane each.
//!
//! Lane `i` of group `g` is joint `4g + i`. The last group is padded with identity joints,
//! so every kernel runs whole groups. `glam::Vec4` is an SSE2 register on x86_64 (NEON on
//! aarch64, four scalars elsewhere), which makes every `Vec4` operation below one
//! instruction on four joints.

use crate::transform::Transform;
use glam::{Quat, Vec3, Vec4};

/// Joints per SoA group (lanes of a `Vec4`).
pub const LANES: usize = 4;

/// Number of SoA groups holding `joints` joints.
#[inline]
#[must_use]
pub const fn group_count(joints: usize) -> usize {
    joints.div_ceil(LANES)
}

/// Three coordinates of four joints: `x[i], y[i], z[i]` is lane `i`'s vector.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct SoaVec3 {
    /// X coordinate of each lane.
    pub x: Vec4,
    /// Y coordinate of each lane.
    pub y: Vec4,
    /// Z coordinate of each lane.
    pub z: Vec4,
}

/// Four quaternions, (x, y, z, w) per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct SoaQuat {
    /// X component of each lane's quaternion.
    pub x: Vec4,
    /// Y component of each lane's quaternion.
    pub y: Vec4,
    /// Z component of each lane's quaternion.
    pub z: Vec4,
    /// W (scalar) component of each lane's quaternion.
    pub w: Vec4,
}

/// Scale, rotation and translation of four joints (`M = T * R * S` per lane).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct SoaTransform {
    /// Translation of each lane.
    pub translation: SoaVec3,
    /// Rotation of each lane (unit quaternions).
    pub rotation: SoaQuat,
    /// Scale of each lane.
    pub scale: SoaVec3,
}

impl SoaVec3 {
    /// All four lanes `v`.
    #[must_use]
    pub fn splat(v: Vec3) -> Self {
        SoaVec3 {
            x: Vec4::splat(v.x),
            y: Vec4::splat(v.y),
            z: Vec4::splat(v.z),
        }
    }

    /// Lane `i` (`< 4`).
    #[inline]
    #[must_use]
    pub fn lane(&self, i: usize) -> Vec3 {
        Vec3::new(self.x[i], self.y[i], self.z[i])
    }

    /// Sets lane `i` (`< 4`).
    #[inline]
    pub fn set_lane(&mut self, i: usize, v: Vec3) {
        self.x[i] = v.x;
        self.y[i] = v.y;
        self.z[i] = v.z;
    }

    /// `self + (other − self)·alpha` per lane.
    #[inline(always)]
    #[must_use]
    pub fn lerp(&self, other: &SoaVec3, alpha: Vec4) -> SoaVec3 {
        SoaVec3 {
            x: self.x + (other.x - self.x) * alpha,
            y: self.y + (other.y - self.y) * alpha,
            z: self.z + (other.z - self.z) * alpha,
        }
    }
}

impl SoaQuat {
    /// Lane `i` (`< 4`).
    #[inline]
    #[must_use]
    pub fn lane(&self, i: usize) -> Quat {
        Quat::from_xyzw(self.x[i], self.y[i], self.z[i], self.w[i])
    }

    /// Sets lane `i` (`< 4`).
    #[inline]
    pub fn set_lane(&mut self, i: usize, q: Quat) {
        self.x[i] = q.x;
        self.y[i] = q.y;
        self.z[i] = q.z;
        self.w[i] = q.w;
    }

    /// Per-lane 4D dot product, summed as glam's SSE2 `Quat::dot` sums it —
    /// `(x·x′ + z·z′) + (y·y′ + w·w′)` — so lengths and hemisphere tests round alike.
    #[inline(always)]
    #[must_use]
    pub fn dot(&self, o: &SoaQuat) -> Vec4 {
        (self.x * o.x + self.z * o.z) + (self.y * o.y + self.w * o.w)
    }

    /// `self·a + o·b` per lane.
    #[inline(always)]
    #[must_use]
    pub fn weighted_sum(&self, a: Vec4, o: &SoaQuat, b: Vec4) -> SoaQuat {
        SoaQuat {
            x: self.x * a + o.x * b,
            y: self.y * a + o.y * b,
            z: self.z * a + o.z * b,
            w: self.w * a + o.w * b,
        }
    }

    /// Every lane multiplied by `s` (per lane).
    #[inline(always)]
    #[must_use]
    pub fn scaled(&self, s: Vec4) -> SoaQuat {
        SoaQuat {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
            w: self.w * s,
        }
    }
}

impl SoaTransform {
    /// Four identity joints.
    pub const IDENTITY: SoaTransform = SoaTransform {
        translation: SoaVec3 {
            x: Vec4::ZERO,
            y: Vec4::ZERO,
            z: Vec4::ZERO,
        },
        rotation: SoaQuat {
            x: Vec4::ZERO,
            y: Vec4::ZERO,
            z: Vec4::ZERO,
            w: Vec4::ONE,
        },
        scale: SoaVec3 {
            x: Vec4::ONE,
            y: Vec4::ONE,
            z: Vec4::ONE,
        },
    };

    /// Lane `i` (`< 4`) as an AoS transform.
    #[inline]
    #[must_use]
    pub fn lane(&self, i: usize) -> Transform {
        Transform {
            translation: self.translation.lane(i),
            rotation: self.rotation.lane(i),
            scale: self.scale.lane(i),
        }
    }

    /// Sets lane `i` (`< 4`).
    #[inline]
    pub fn set_lane(&mut self, i: usize, t: &Transform) {
        self.translation.set_lane(i, t.translation);
        self.rotation.set_lane(i, t.rotation);
        self.scale.set_lane(i, t.scale);
    }
}

impl Default for SoaTransform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Packs an AoS pose into SoA groups; lanes past `aos.len()` become identity.
/// `soa` must hold at least [`group_count`]`(aos.len())` groups.
pub fn to_soa(aos: &[Transform], soa: &mut [SoaTransform]) {
    for (g, group) in soa.iter_mut().enumerate().take(group_count(aos.len())) {
        *group = SoaTransform::IDENTITY;
        for (i, t) in aos.iter().skip(g * LANES).take(LANES).enumerate() {
            group.set_lane(i, t);
        }
    }
}

/// Unpacks SoA groups into an AoS pose (`aos.len()` joints; padding lanes dropped).
pub fn from_soa(soa: &[SoaTransform], aos: &mut [Transform]) {
    for (j, t) in aos.iter_mut().enumerate() {
        *t = soa[j / LANES].lane(j % LANES);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_pads_with_identity() {
        let aos: Vec<Transform> = (0..6)
            .map(|i| Transform {
                translation: Vec3::splat(i as f32),
                rotation: Quat::from_rotation_y(i as f32 * 0.1),
                scale: Vec3::new(1.0, 2.0, i as f32),
            })
            .collect();
        let mut soa = vec![SoaTransform::default(); group_count(aos.len())];
        to_soa(&aos, &mut soa);
        assert_eq!(soa.len(), 2);
        assert_eq!(soa[1].lane(2), Transform::IDENTITY);
        assert_eq!(soa[1].lane(3), Transform::IDENTITY);
        let mut back = vec![Transform::IDENTITY; aos.len()];
        from_soa(&soa, &mut back);
        assert_eq!(back, aos);
    }
}
