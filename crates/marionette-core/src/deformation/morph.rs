//! Morph targets (blend shapes): `v = base + Σ wᵢ·Δᵢ`, the LERP between extreme poses.

use crate::local_to_model::{check_len, JobError};
use crate::mesh::MorphTarget;
use glam::Vec3;

/// Applies morph targets to positions and (optionally) normals.
///
/// Writes `out_positions[v] = base[v] + Σ weights[i]·Δᵢ[v]`; zero weights cost nothing.
/// Normals are morphed the same way and left unnormalized (skinning normalizes them).
pub fn apply_morph_targets(
    base_positions: &[Vec3],
    base_normals: Option<&[Vec3]>,
    targets: &[MorphTarget],
    weights: &[f32],
    out_positions: &mut [Vec3],
    out_normals: Option<&mut [Vec3]>,
) -> Result<(), JobError> {
    let n = base_positions.len();
    check_len("morph output positions", n, out_positions.len())?;
    if weights.len() != targets.len() {
        return Err(JobError::Invalid {
            what: "morph weights",
            reason: format!("{} weights for {} targets", weights.len(), targets.len()),
        });
    }
    for (i, t) in targets.iter().enumerate() {
        for (what, deltas) in [
            ("position", &t.position_deltas),
            ("normal", &t.normal_deltas),
        ] {
            if let Some(d) = deltas {
                if d.len() != n {
                    return Err(JobError::Invalid {
                        what: "morph target",
                        reason: format!(
                            "target {i} has {} {what} deltas for {n} vertices",
                            d.len()
                        ),
                    });
                }
            }
        }
    }
    out_positions[..n].copy_from_slice(base_positions);
    for (t, &w) in targets.iter().zip(weights) {
        if w == 0.0 {
            continue;
        }
        if let Some(d) = &t.position_deltas {
            for (o, &d) in out_positions[..n].iter_mut().zip(d) {
                *o += d * w;
            }
        }
    }
    if let (Some(base), Some(out)) = (base_normals, out_normals) {
        check_len("morph output normals", base.len(), out.len())?;
        out[..base.len()].copy_from_slice(base);
        for (t, &w) in targets.iter().zip(weights) {
            if w == 0.0 {
                continue;
            }
            if let Some(d) = &t.normal_deltas {
                for (o, &d) in out.iter_mut().zip(d) {
                    *o += d * w;
                }
            }
        }
    }
    Ok(())
}
