//! CPU helpers for geometry the GPU path needs: triangle lists and missing normals.

use glam::Vec3;
use marionette_core::Primitive;

/// Triangle-list indices of a primitive (strips and fans converted; `None` for points and
/// lines, which are not drawn). Indices past the vertex count are an error.
pub fn triangle_list(prim: &Primitive) -> Result<Option<Vec<u32>>, String> {
    let n = prim.positions.len() as u32;
    let idx: Vec<u32> = match &prim.indices {
        Some(i) => i.clone(),
        None => (0..n).collect(),
    };
    if let Some(&bad) = idx.iter().find(|&&i| i >= n) {
        return Err(format!("index {bad} is past the {n} vertices"));
    }
    let tris = match prim.mode {
        4 => idx[..idx.len() / 3 * 3].to_vec(),
        5 => (2..idx.len())
            .flat_map(|i| {
                if i % 2 == 0 {
                    [idx[i - 2], idx[i - 1], idx[i]]
                } else {
                    [idx[i - 1], idx[i - 2], idx[i]]
                }
            })
            .collect(),
        6 => (2..idx.len())
            .flat_map(|i| [idx[0], idx[i - 1], idx[i]])
            .collect(),
        _ => return Ok(None),
    };
    Ok(Some(tris))
}

/// Area-weighted vertex normals from triangles (zero-area triangles add nothing; a vertex
/// that no triangle with area touches gets the zero vector, which shades as ambient only).
#[must_use]
pub fn compute_normals(positions: &[Vec3], triangles: &[u32]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles.chunks_exact(3) {
        let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
        // Unnormalized: its length is twice the triangle's area.
        let face = (positions[b] - positions[a]).cross(positions[c] - positions[a]);
        if !face.is_finite() {
            continue;
        }
        for v in [a, b, c] {
            normals[v] += face;
        }
    }
    for n in &mut normals {
        *n = n.normalize_or_zero();
    }
    normals
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_fans_and_degenerate_triangles() {
        let prim = Primitive {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::ONE],
            mode: 5,
            ..Default::default()
        };
        assert_eq!(
            triangle_list(&prim).unwrap().unwrap(),
            vec![0, 1, 2, 2, 1, 3]
        );
        let fan = Primitive {
            mode: 6,
            ..prim.clone()
        };
        assert_eq!(
            triangle_list(&fan).unwrap().unwrap(),
            vec![0, 1, 2, 0, 2, 3]
        );
        let points = Primitive {
            mode: 0,
            ..prim.clone()
        };
        assert!(triangle_list(&points).unwrap().is_none());
        let n = compute_normals(
            &[Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::X],
            &[0, 1, 2, 0, 1, 3],
        );
        assert!(n[0].abs_diff_eq(Vec3::Z, 1e-6));
        assert_eq!(n[3], Vec3::ZERO);
    }
}
