//! The length unit of an asset whose format does not say (BVH), guessed from the size of
//! its skeleton.

use crate::local_to_model::local_to_model;
use crate::skeleton::Skeleton;
use glam::{Mat4, Vec3};

/// Height of the figure the guess assumes, centimetres (an adult human).
pub const ASSUMED_FIGURE_CM: f32 = 170.0;

/// The units a skeleton may be in, with how many of them make a centimetre.
pub const UNIT_CONVENTIONS: [(&str, f32); 5] = [
    ("metres", 0.01),
    ("CMU units (inch / 0.45)", 0.45 / 2.54),
    ("inches", 1.0 / 2.54),
    ("centimetres", 1.0),
    ("millimetres", 10.0),
];

/// A guessed length unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitGuess {
    /// The convention's name (one of [`UNIT_CONVENTIONS`]).
    pub unit: &'static str,
    /// Asset units per centimetre.
    pub units_per_cm: f32,
    /// The largest side of the rest pose's joint bounding box, asset units.
    pub extent_units: f32,
}

/// Guesses the unit of `skeleton` from its rest pose: the convention under which the
/// largest side of the joints' bounding box is closest (in ratio) to a
/// [`ASSUMED_FIGURE_CM`] figure. Right for human-sized characters (the CMU takes, Mixamo
/// and DAZ exports, mocap in metres); for anything else pass the unit explicitly. A
/// skeleton without extent (one joint) is taken to be in centimetres.
pub fn guess_units(skeleton: &Skeleton) -> UnitGuess {
    let mut model = vec![Mat4::IDENTITY; skeleton.joint_count()];
    local_to_model(
        skeleton.parents(),
        skeleton.rest_pose(),
        Mat4::IDENTITY,
        &mut model,
    );
    let (lo, hi) = model.iter().map(|m| m.w_axis.truncate()).fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(p), hi.max(p)),
    );
    let extent_units = (hi - lo).max_element();
    if !(extent_units.is_finite() && extent_units > 0.0) {
        return UnitGuess {
            unit: "centimetres",
            units_per_cm: 1.0,
            extent_units: 0.0,
        };
    }
    let (unit, units_per_cm) = UNIT_CONVENTIONS
        .iter()
        .copied()
        .min_by(|a, b| {
            let miss = |upc: f32| (extent_units / (ASSUMED_FIGURE_CM * upc)).ln().abs();
            miss(a.1).total_cmp(&miss(b.1))
        })
        .expect("conventions are not empty");
    UnitGuess {
        unit,
        units_per_cm,
        extent_units,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::JointDef;
    use crate::transform::Transform;

    /// A standing figure `height` units tall: hips, spine up, a leg down.
    fn figure(height: f32) -> Skeleton {
        let joint = |name: &str, parent: Option<usize>, y: f32| JointDef {
            name: name.into(),
            parent,
            rest: Transform {
                translation: Vec3::new(0.0, y, 0.0),
                ..Transform::IDENTITY
            },
        };
        let defs = [
            joint("hips", None, height * 0.5),
            joint("head", Some(0), height * 0.5),
            joint("foot", Some(0), -height * 0.5),
        ];
        Skeleton::new(&defs).unwrap().0
    }

    #[test]
    fn human_sized_figures_get_their_unit() {
        for (height, unit) in [
            (1.8, "metres"),
            (1.2, "metres"),
            (30.0, "CMU units (inch / 0.45)"),
            (70.0, "inches"),
            (175.0, "centimetres"),
            (1750.0, "millimetres"),
        ] {
            let g = guess_units(&figure(height));
            assert_eq!(g.unit, unit, "{height}");
            assert!((g.extent_units - height).abs() < 1e-3 * height);
        }
    }

    #[test]
    fn a_point_is_centimetres() {
        let g = guess_units(&figure(0.0));
        assert_eq!((g.unit, g.units_per_cm), ("centimetres", 1.0));
    }
}
