//! Generated demo and test meshes: a torus with a cylinder as its morph target.

use glam::{Quat, Vec3};
use marionette_core::clip::Track;
use marionette_core::{
    Clip, Interpolation, JointDef, Mesh, MeshInstance, Model, MorphSlot, MorphTarget, Primitive,
    Skeleton, Transform,
};

/// A torus (major radius 1 m, tube radius 0.35 m, around +Y) on a `(rings + 1) × (sides + 1)`
/// vertex grid, and a morph target that turns it into an open cylinder (radius 0.8 m,
/// height 1.6 m) with the same vertices. The tube's seam runs along the torus's inner
/// equator, where the cylinder opens at its top and bottom rims.
#[must_use]
pub fn torus_with_cylinder_target(rings: u32, sides: u32) -> Primitive {
    let (rings, sides) = (rings.max(3), sides.max(3));
    let (big_r, small_r) = (1.0f32, 0.35f32);
    let (cyl_r, cyl_h) = (0.8f32, 1.6f32);
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut d_pos = Vec::new();
    let mut d_nrm = Vec::new();
    for i in 0..=rings {
        let u = std::f32::consts::TAU * i as f32 / rings as f32;
        let (su, cu) = u.sin_cos();
        for j in 0..=sides {
            let s = j as f32 / sides as f32;
            // Start at the inner equator (v = π) so the seam is hidden inside the hole.
            let v = std::f32::consts::PI + std::f32::consts::TAU * s;
            let (sv, cv) = v.sin_cos();
            let p = Vec3::new(
                (big_r + small_r * cv) * cu,
                small_r * sv,
                (big_r + small_r * cv) * su,
            );
            let n = Vec3::new(cv * cu, sv, cv * su);
            // Cylinder: the tube's angle becomes the height, bottom rim to top rim.
            let cp = Vec3::new(cyl_r * cu, cyl_h * (s - 0.5), cyl_r * su);
            let cn = Vec3::new(cu, 0.0, su);
            positions.push(p);
            normals.push(n);
            d_pos.push(cp - p);
            d_nrm.push(cn - n);
        }
    }
    let mut indices = Vec::new();
    let row = sides + 1;
    for i in 0..rings {
        for j in 0..sides {
            let a = i * row + j;
            let b = (i + 1) * row + j;
            indices.extend_from_slice(&[a, a + 1, b, b, a + 1, b + 1]);
        }
    }
    Primitive {
        positions,
        normals: Some(normals),
        indices: Some(indices),
        mode: 4,
        influences: None,
        morph_targets: vec![MorphTarget {
            position_deltas: Some(d_pos),
            normal_deltas: Some(d_nrm),
        }],
    }
}

/// A one-joint model showing [`torus_with_cylinder_target`] and a 4-second clip "morph":
/// the weight goes 0 → 1 → 0 while the root spins once about +Y, tilted 25° about +X.
#[must_use]
pub fn torus_morph_model(rings: u32, sides: u32) -> Model {
    let (skeleton, _) = Skeleton::new(&[JointDef {
        name: "root".into(),
        parent: None,
        rest: Transform::IDENTITY,
    }])
    .expect("one root joint is a valid skeleton");
    let mesh = Mesh {
        name: "torus".into(),
        primitives: vec![torus_with_cylinder_target(rings, sides)],
        default_weights: vec![0.0],
    };
    let times = vec![0.0, 1.0, 2.0, 3.0, 4.0];
    let tilt = Quat::from_rotation_x(25f32.to_radians());
    let spins: Vec<Quat> = (0..5)
        .map(|k| Quat::from_rotation_y(std::f32::consts::FRAC_PI_2 * k as f32) * tilt)
        .collect();
    let rotation =
        Track::new_rotation("torus spin", 0, Interpolation::Linear, times.clone(), spins)
            .expect("unit quaternions at increasing times");
    let weights = Track::new(
        "torus morph",
        0,
        Interpolation::Linear,
        times,
        vec![0.0, 0.5, 1.0, 0.5, 0.0],
        1,
    )
    .expect("finite weights at increasing times");
    let clip = Clip::new("morph", vec![], vec![rotation], vec![], vec![weights]);
    Model::new(
        skeleton,
        vec![],
        vec![mesh],
        vec![MeshInstance {
            joint: 0,
            mesh: 0,
            skin: None,
            morph_slot: Some(0),
        }],
        vec![MorphSlot {
            joint: 0,
            offset: 0,
            count: 1,
        }],
        vec![0.0],
        vec![clip],
    )
    .expect("the generated model is consistent")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_target_has_the_torus_vertex_count() {
        let p = torus_with_cylinder_target(8, 6);
        assert_eq!(p.positions.len(), 9 * 7);
        let d = p.morph_targets[0].position_deltas.as_ref().unwrap();
        assert_eq!(d.len(), p.positions.len());
        let m = torus_morph_model(8, 6);
        assert_eq!(m.clips[0].duration, 4.0);
    }
}
