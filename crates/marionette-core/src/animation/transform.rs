//! Joint poses as scale, rotation, translation (SRT).

use glam::{Mat4, Quat, Vec3};

/// A joint pose: `M = T * R * S` (scale first, then rotation, then translation), as glTF.
///
/// `rotation` is a unit quaternion (x, y, z, w); `scale` is per axis (non-uniform allowed;
/// uniform scale is the common case and costs the same).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Translation, in the model's units.
    pub translation: Vec3,
    /// Rotation, a unit quaternion.
    pub rotation: Quat,
    /// Scale per axis (1 = unscaled).
    pub scale: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// No translation, no rotation, unit scale.
    pub const IDENTITY: Transform = Transform {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
        scale: Vec3::ONE,
    };

    /// Builds `T * R * S` as a column-major matrix.
    #[inline]
    #[must_use]
    pub fn to_mat4(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite() && self.scale.is_finite()
    }

    /// Decomposes an affine matrix into SRT. Shear, if any, is lost; a negative
    /// determinant becomes a negative x scale.
    #[must_use]
    pub fn from_mat4(m: &Mat4) -> Self {
        let (scale, rotation, translation) = m.to_scale_rotation_translation();
        Transform {
            translation,
            rotation: rotation.normalize(),
            scale,
        }
    }
}
