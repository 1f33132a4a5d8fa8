//! Skins and linear-blend skinning.
//!
//! The skinning matrix of skin joint `k` is `model[joints[k]] * inverse_bind[k]` (glTF: the
//! skinned mesh node's own transform does not apply). A vertex is
//! `v' = Σ wᵢ · palette[jᵢ] · v`; its normal uses the cofactor (inverse transpose up to
//! scale) of the blended matrix, so non-uniform scale keeps normals perpendicular.

use crate::local_to_model::{check_len, JobError};
use crate::mesh::Influences;
use crate::skeleton::JointIndex;
use glam::{Mat3, Mat4, Vec3, Vec3A, Vec4};

/// A skin: a view of some skeleton joints with their inverse bind matrices.
#[derive(Clone, Debug, PartialEq)]
pub struct Skin {
    /// The skin's name (may be empty), used in errors.
    pub name: String,
    /// Skeleton joint of each skin joint.
    pub joints: Vec<JointIndex>,
    /// Bind-space → joint-space, one per skin joint.
    pub inverse_bind: Vec<Mat4>,
}

/// Why a skin was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkinError {
    #[error(
        "skin '{skin}': joint {index} refers to skeleton joint {joint}, but there are only {count}"
    )]
    /// A skin joint refers to a joint that is not in the skeleton.
    JointOutOfRange {
        /// The skin's name.
        skin: String,
        /// Skin joint index.
        index: usize,
        /// The skeleton joint it refers to.
        joint: JointIndex,
        /// Joints in the skeleton.
        count: usize,
    },
    #[error("skin '{skin}': {matrices} inverse bind matrices for {joints} joints")]
    /// The number of inverse bind matrices differs from the number of skin joints.
    MatrixCount {
        /// The skin's name.
        skin: String,
        /// Matrices given.
        matrices: usize,
        /// Skin joints.
        joints: usize,
    },
    #[error("skin '{skin}': inverse bind matrix {index} is not finite")]
    /// An inverse bind matrix has a NaN or infinite element.
    NonFinite {
        /// The skin's name.
        skin: String,
        /// Skin joint index.
        index: usize,
    },
    #[error("skin '{skin}': has no joints")]
    /// The skin lists no joints.
    Empty {
        /// The skin's name.
        skin: String,
    },
}

impl Skin {
    /// Validates joints against the skeleton size; missing matrices (`None`) mean identity.
    pub fn new(
        name: String,
        joints: Vec<JointIndex>,
        inverse_bind: Option<Vec<Mat4>>,
        joint_count: usize,
    ) -> Result<Skin, SkinError> {
        if joints.is_empty() {
            return Err(SkinError::Empty { skin: name });
        }
        if let Some((index, &joint)) = joints
            .iter()
            .enumerate()
            .find(|(_, &j)| j as usize >= joint_count)
        {
            return Err(SkinError::JointOutOfRange {
                skin: name,
                index,
                joint,
                count: joint_count,
            });
        }
        let inverse_bind = inverse_bind.unwrap_or_else(|| vec![Mat4::IDENTITY; joints.len()]);
        if inverse_bind.len() != joints.len() {
            return Err(SkinError::MatrixCount {
                skin: name,
                matrices: inverse_bind.len(),
                joints: joints.len(),
            });
        }
        if let Some(index) = inverse_bind.iter().position(|m| !m.is_finite()) {
            return Err(SkinError::NonFinite { skin: name, index });
        }
        Ok(Skin {
            name,
            joints,
            inverse_bind,
        })
    }

    /// Writes the matrix palette: `palette[k] = model[joints[k]] * inverse_bind[k]`.
    pub fn skinning_matrices(&self, model: &[Mat4], palette: &mut [Mat4]) -> Result<(), JobError> {
        check_len("skinning palette", self.joints.len(), palette.len())?;
        if let Some(&max) = self.joints.iter().max() {
            check_len("skinning model matrices", max as usize + 1, model.len())?;
        }
        for ((out, &j), ibm) in palette.iter_mut().zip(&self.joints).zip(&self.inverse_bind) {
            *out = model[j as usize] * *ibm;
        }
        Ok(())
    }
}

/// Linear-blend skinning of positions and (optionally) normals.
///
/// Inputs are bind-space; outputs are in the palette's space (model space). Normals are
/// normalized. Every influence set is used. Nothing is allocated.
pub fn skin_vertices(
    palette: &[Mat4],
    influences: &Influences,
    positions: &[Vec3],
    normals: Option<&[Vec3]>,
    out_positions: &mut [Vec3],
    out_normals: Option<&mut [Vec3]>,
) -> Result<(), JobError> {
    let n = positions.len();
    if influences.vertex_count() != n {
        return Err(JobError::Invalid {
            what: "skinning influences",
            reason: format!(
                "{} influence vertices for {n} positions",
                influences.vertex_count()
            ),
        });
    }
    check_len("skinned positions", n, out_positions.len())?;
    let palette_len = palette.len();
    if palette_len == 0 {
        return Err(JobError::Invalid {
            what: "skinning palette",
            reason: "is empty".into(),
        });
    }
    // Influences with weight 0 are skipped, so only weighted joints must be in the palette.
    if let Some(j) = influences
        .max_weighted_joint
        .filter(|&j| j as usize >= palette_len)
    {
        return Err(JobError::Invalid {
            what: "skinning influences",
            reason: format!("joint {j} is past the palette of {palette_len}"),
        });
    }
    let k = influences.per_vertex;
    let vertices = influences
        .joints
        .chunks_exact(k)
        .zip(influences.weights.chunks_exact(k));
    match (normals, out_normals) {
        (Some(normals), Some(out_normals)) => {
            check_len("skinned normals", n, out_normals.len())?;
            check_len("normals", n, normals.len())?;
            for ((((js, ws), &p), &nrm), (op, on)) in vertices
                .zip(positions)
                .zip(normals)
                .zip(out_positions.iter_mut().zip(out_normals.iter_mut()))
            {
                let [c0, c1, c2, c3] = blend_columns(palette, js, ws);
                *op = (c0 * p.x + c1 * p.y + c2 * p.z + c3).truncate();
                *on = cofactor_normal(c0, c1, c2, nrm);
            }
        }
        _ => {
            for (((js, ws), &p), op) in vertices.zip(positions).zip(out_positions.iter_mut()) {
                let [c0, c1, c2, c3] = blend_columns(palette, js, ws);
                *op = (c0 * p.x + c1 * p.y + c2 * p.z + c3).truncate();
            }
        }
    }
    Ok(())
}

/// The columns of `Σ wᵢ · palette[jᵢ]` over one vertex's influences (sorted by decreasing
/// weight, so the first zero weight ends them).
#[inline(always)]
fn blend_columns(palette: &[Mat4], joints: &[u16], weights: &[f32]) -> [Vec4; 4] {
    let mut cols = [Vec4::ZERO; 4];
    for (&j, &w) in joints.iter().zip(weights) {
        if w == 0.0 {
            break;
        }
        let m = &palette[j as usize];
        cols[0] += m.x_axis * w;
        cols[1] += m.y_axis * w;
        cols[2] += m.z_axis * w;
        cols[3] += m.w_axis * w;
    }
    cols
}

/// `n` through the cofactor of the 3×3 with columns `c0, c1, c2` (SIMD `Vec3A`), normalized.
#[inline(always)]
fn cofactor_normal(c0: Vec4, c1: Vec4, c2: Vec4, n: Vec3) -> Vec3 {
    let (a0, a1, a2) = (
        Vec3A::from_vec4(c0),
        Vec3A::from_vec4(c1),
        Vec3A::from_vec4(c2),
    );
    let (x0, x1, x2) = (a1.cross(a2), a2.cross(a0), a0.cross(a1));
    let r = x0 * n.x + x1 * n.y + x2 * n.z;
    let r = if a0.dot(x0) < 0.0 { -r } else { r };
    Vec3::from(r.normalize_or_zero())
}

/// Transforms a normal by the cofactor matrix of `m`'s upper 3×3 and normalizes it.
#[inline]
#[must_use]
pub fn transform_normal(m: &Mat4, n: Vec3) -> Vec3 {
    let a = Mat3::from_mat4(*m);
    let (c0, c1, c2) = (a.x_axis, a.y_axis, a.z_axis);
    // Cofactor matrix = det · inverse-transpose; its columns are cross products.
    let cof = Mat3::from_cols(c1.cross(c2), c2.cross(c0), c0.cross(c1));
    let r = cof * n;
    let r = if c0.dot(c1.cross(c2)) < 0.0 { -r } else { r };
    r.normalize_or_zero()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_stays_perpendicular_under_non_uniform_scale() {
        let m = Mat4::from_scale(Vec3::new(4.0, 1.0, 1.0)) * Mat4::from_rotation_z(0.3);
        // A plane through the origin spanned by u, w with normal n.
        let (u, w) = (Vec3::new(1.0, 1.0, 0.0), Vec3::Z);
        let n = u.cross(w).normalize();
        let n2 = transform_normal(&m, n);
        assert!(n2.dot(m.transform_vector3(u)).abs() < 1e-5);
        assert!(n2.dot(m.transform_vector3(w)).abs() < 1e-5);
        assert!((n2.length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn skinned_normals_match_the_blended_matrix_inverse_transpose() {
        let palette = [
            Mat4::from_scale_rotation_translation(
                Vec3::new(2.0, 0.5, 1.0),
                glam::Quat::from_rotation_x(0.7),
                Vec3::X,
            ),
            Mat4::from_scale_rotation_translation(
                Vec3::new(-1.0, 1.0, 3.0),
                glam::Quat::from_rotation_z(-1.1),
                Vec3::Y,
            ),
        ];
        let inf = Influences::new(
            4,
            vec![0, 1, 0, 0, 1, 0, 0, 0],
            vec![0.3, 0.7, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            2,
        )
        .unwrap();
        let normals = [Vec3::new(0.3, -0.4, 0.866).normalize(), Vec3::Y];
        let (mut p, mut n) = ([Vec3::ZERO; 2], [Vec3::ZERO; 2]);
        skin_vertices(
            &palette,
            &inf,
            &[Vec3::ONE, Vec3::ZERO],
            Some(&normals),
            &mut p,
            Some(&mut n),
        )
        .unwrap();
        let blended = [palette[0] * 0.3 + palette[1] * 0.7, palette[1]];
        for v in 0..2 {
            let m3 = Mat3::from_mat4(blended[v]);
            let expected = (m3.inverse().transpose() * normals[v]).normalize();
            assert!(
                n[v].abs_diff_eq(expected, 1e-5),
                "{v}: {} vs {expected}",
                n[v]
            );
        }
        assert!(p[0].abs_diff_eq(blended[0].transform_point3(Vec3::ONE), 1e-5));
    }

    #[test]
    fn skins_with_blended_matrices() {
        let palette = [
            Mat4::from_translation(Vec3::X),
            Mat4::from_translation(Vec3::Y),
        ];
        let inf = Influences::new(2, vec![0, 1, 1, 0], vec![0.5, 0.5, 1.0, 0.0], 2).unwrap();
        let mut out = [Vec3::ZERO; 2];
        skin_vertices(&palette, &inf, &[Vec3::ZERO, Vec3::Z], None, &mut out, None).unwrap();
        assert!(out[0].abs_diff_eq(Vec3::new(0.5, 0.5, 0.0), 1e-6));
        assert!(out[1].abs_diff_eq(Vec3::new(0.0, 1.0, 1.0), 1e-6));
    }
}
