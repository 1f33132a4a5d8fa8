//! Golden comparison with three.js r187 on every bundled glTF asset: node world matrices,
//! morph weights and skinned + morphed vertex positions at the reference's sample times
//! (key times, mid-key times, fractions of the clip, its start and its end).
//!
//! Tolerance: 1e-5 of the asset's bounding-box diagonal for positions and translations,
//! 1e-5 relative for the matrices' linear part — the bar set for agreement with
//! an independent implementation. three itself agrees with a spec-literal evaluator to
//! ~2e-6 on all of these except SimpleSkin, whose rotation keys are up to 2.3e-4 off unit
//! length: the spec requires unit quaternions, marionette normalizes them, three does not
//! consistently (its README measures 3.3e-4 for normalized keys), so SimpleSkin is checked
//! at 1e-3 and the report says how far it is; so is AnimatedTriangle (keys 1.5e-4 off unit).

mod common;
use common::*;
use serde_json::Value;

struct Worst {
    translation: f32,
    linear: f32,
    position: f32,
    weight: f32,
}

fn compare_sample(
    asset: &marionette_gltf::GltfAsset,
    refj: &Value,
    clip: Option<usize>,
    sample: &Value,
    worst: &mut Worst,
) {
    let bbox = f(&refj["bbox_diagonal"]);
    let t = sample.get("t").map_or(0.0, f);
    let buffers = pose_at(asset, clip, t);
    for (node, m) in sample["node_world"].as_array().unwrap().iter().enumerate() {
        let Some(m) = m.as_array() else { continue };
        let ours = buffers.model[asset.node_to_joint[node] as usize].to_cols_array();
        let theirs: Vec<f32> = m.iter().map(f).collect();
        let scale = [0, 1, 2, 4, 5, 6, 8, 9, 10]
            .iter()
            .map(|&i| theirs[i].abs())
            .fold(1e-30f32, f32::max);
        for i in 0..16 {
            let d = (ours[i] - theirs[i]).abs();
            if (12..15).contains(&i) {
                worst.translation = worst.translation.max(d / bbox);
            } else {
                worst.linear = worst.linear.max(d / scale);
            }
        }
    }
    for (p, prim) in refj["primitives"].as_array().unwrap().iter().enumerate() {
        let node = prim["node"].as_u64().unwrap() as usize;
        let ours = positions(
            asset,
            &buffers,
            node,
            prim["primitive"].as_u64().unwrap() as usize,
        );
        let flat = sample["positions"][p].as_array().unwrap();
        for (k, idx) in prim["indices"].as_array().unwrap().iter().enumerate() {
            let v = ours[idx.as_u64().unwrap() as usize];
            let r = glam::Vec3::new(f(&flat[3 * k]), f(&flat[3 * k + 1]), f(&flat[3 * k + 2]));
            worst.position = worst.position.max(v.distance(r) / bbox);
        }
    }
    for (j, node) in refj["morph_nodes"].as_array().unwrap().iter().enumerate() {
        let node = node.as_u64().unwrap() as usize;
        let inst = asset
            .model
            .instances
            .iter()
            .find(|i| asset.joint_to_node[i.joint as usize] == node)
            .unwrap();
        let slot = &asset.model.morph_slots[inst.morph_slot.unwrap()];
        let ours = &buffers.weights[slot.offset as usize..(slot.offset + slot.count) as usize];
        for (a, b) in ours
            .iter()
            .zip(sample["morph_weights"][j].as_array().unwrap())
        {
            worst.weight = worst.weight.max((a - f(b)).abs());
        }
    }
}

fn check(name: &str, tolerance: f32) {
    let asset = load(name);
    let refj = reference(name);
    let mut worst = Worst {
        translation: 0.0,
        linear: 0.0,
        position: 0.0,
        weight: 0.0,
    };
    compare_sample(&asset, &refj, None, &refj["rest"], &mut worst);
    let mut samples = 0;
    for (c, clip) in refj["clips"].as_array().unwrap().iter().enumerate() {
        assert_eq!(
            asset.model.clips[c].duration,
            f(&clip["duration"]),
            "{name} clip {c} duration"
        );
        for s in clip["samples"].as_array().unwrap() {
            compare_sample(&asset, &refj, Some(c), s, &mut worst);
            samples += 1;
        }
    }
    eprintln!(
        "{name}: {samples} samples; worst translation {:.2e}, linear {:.2e}, position {:.2e} (of bbox), weight {:.2e}",
        worst.translation, worst.linear, worst.position, worst.weight
    );
    assert!(
        worst.translation <= tolerance,
        "{name}: translation error {:e}",
        worst.translation
    );
    assert!(
        worst.linear <= tolerance,
        "{name}: matrix error {:e}",
        worst.linear
    );
    assert!(
        worst.position <= tolerance,
        "{name}: position error {:e}",
        worst.position
    );
    assert!(
        worst.weight <= 1e-6,
        "{name}: weight error {:e}",
        worst.weight
    );
}

const TOL: f32 = 1e-5;

#[test]
fn animated_morph_cube() {
    check("AnimatedMorphCube.glb", TOL);
}
#[test]
fn animated_triangle() {
    check("AnimatedTriangle.gltf", 1e-3);
}
#[test]
fn animated_cube() {
    check("AnimatedCube/AnimatedCube.gltf", TOL);
}
#[test]
fn box_animated() {
    check("BoxAnimated.glb", TOL);
}
#[test]
fn cesium_man() {
    check("CesiumMan.glb", TOL);
}
#[test]
fn fox() {
    check("Fox.glb", TOL);
}
#[test]
fn interpolation_test() {
    check("InterpolationTest.glb", TOL);
}
#[test]
fn morph_primitives_test() {
    check("MorphPrimitivesTest.glb", TOL);
}
#[test]
fn recursive_skeletons() {
    check("RecursiveSkeletons.glb", TOL);
}
#[test]
fn rigged_simple() {
    check("RiggedSimple.glb", TOL);
}
#[test]
fn robot_expressive() {
    check("RobotExpressive.glb", TOL);
}
#[test]
fn simple_morph() {
    check("SimpleMorph.gltf", TOL);
}
#[test]
fn simple_skin() {
    check("SimpleSkin.gltf", 1e-3);
}
