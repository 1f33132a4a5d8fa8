//! The WGSL skin + morph kernel (compute path, the same code the vertex shader runs)
//! against the CPU reference `Model::deform_primitive`, on real assets and a synthetic
//! mesh with 8 influences per vertex. Tolerance: 1e-5 of the bounding-box diagonal.

mod common;

use common::{asset, compare, gpu, Errors, Rng};
use glam::{Mat4, Quat, Vec3};
use marionette_core::{
    Influences, JointDef, Mesh, MeshInstance, Model, MorphSlot, MorphTarget, Primitive,
    SamplingContext, Skeleton, Skin, Transform,
};
use marionette_render::GpuModel;

const TOLERANCE_REL: f32 = 1e-5;
/// Normals: max angle, radians.
const TOLERANCE_NORMAL: f32 = 1e-3;

fn check(name: &str, e: Errors) {
    eprintln!(
        "{name}: {} vertices, max position error {:.3e} m = {:.3e} of the diagonal, max normal error {:.3e} rad",
        e.vertices, e.position_abs, e.position_rel, e.normal_rad
    );
    assert!(e.vertices > 0, "{name}: nothing compared");
    assert!(
        e.position_rel <= TOLERANCE_REL,
        "{name}: position error {e:?}"
    );
    assert!(
        e.normal_rad <= TOLERANCE_NORMAL,
        "{name}: normal error {e:?}"
    );
}

/// Every clip at several times; with `random_weights`, morph weights are also overwritten
/// with values in [-0.25, 1.25) (facial morphs on top of the skeletal clip).
fn asset_matches(file: &str, random_weights: bool) {
    let Some(gpu) = gpu() else { return };
    let a = asset(file);
    let model = &a.model;
    let mut scene = GpuModel::new(&gpu, model, None).unwrap();
    let mut pose = model.pose_buffers();
    let mut worst = compare(&gpu, model, &mut scene, &pose);
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for (c, clip) in model.clips.iter().enumerate().take(3) {
        let mut ctx = SamplingContext::new(clip);
        for f in [0.0, 0.37, 0.81, 1.0] {
            model
                .evaluate_clip(c, &mut ctx, clip.duration * f, &mut pose)
                .unwrap();
            if random_weights {
                for w in &mut pose.weights {
                    *w = rng.next_f32() * 1.5 - 0.25;
                }
            }
            let e = compare(&gpu, model, &mut scene, &pose);
            worst.position_abs = worst.position_abs.max(e.position_abs);
            worst.position_rel = worst.position_rel.max(e.position_rel);
            worst.normal_rad = worst.normal_rad.max(e.normal_rad);
        }
    }
    check(file, worst);
}

#[test]
fn cesium_man() {
    asset_matches("CesiumMan.glb", false);
}

#[test]
fn fox() {
    asset_matches("Fox.glb", false);
}

#[test]
fn rigged_simple() {
    asset_matches("RiggedSimple.glb", false);
}

#[test]
fn animated_morph_cube() {
    asset_matches("AnimatedMorphCube.glb", true);
}

#[test]
fn simple_morph() {
    asset_matches("SimpleMorph.gltf", true);
}

#[test]
fn robot_expressive_with_facial_morphs() {
    asset_matches("RobotExpressive.glb", true);
}

#[test]
fn box_animated_rigid_hierarchy() {
    asset_matches("BoxAnimated.glb", false);
}

/// 9 joints, 300 vertices with 8 influences each (two JOINTS/WEIGHTS sets), two morph
/// targets, non-uniform scale in the chain.
fn synthetic_model(rng: &mut Rng) -> Model {
    let mut defs = vec![JointDef {
        name: "root".into(),
        parent: None,
        rest: Transform::IDENTITY,
    }];
    for j in 1..9 {
        defs.push(JointDef {
            name: format!("j{j}"),
            parent: Some(j - 1),
            rest: Transform {
                translation: Vec3::new(0.0, 0.3, 0.0),
                ..Transform::IDENTITY
            },
        });
    }
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let mut pose = Vec::new();
    let mut m = Mat4::IDENTITY;
    for def in &defs {
        m *= def.rest.to_mat4();
        pose.push(m.inverse());
    }
    let skin = Skin::new("skin".into(), (0..9).collect(), Some(pose), 9).unwrap();
    let n = 300;
    let mut v3 = |s: f32| {
        Vec3::new(
            rng.next_f32() - 0.5,
            rng.next_f32() * 2.4,
            rng.next_f32() - 0.5,
        ) * s
    };
    let positions: Vec<Vec3> = (0..n).map(|_| v3(1.0)).collect();
    let normals: Vec<Vec3> = (0..n)
        .map(|_| (v3(1.0) + Vec3::Y * 0.01).normalize())
        .collect();
    let targets = (0..2)
        .map(|_| MorphTarget {
            position_deltas: Some((0..n).map(|_| v3(0.2)).collect()),
            normal_deltas: Some((0..n).map(|_| v3(0.1)).collect()),
        })
        .collect();
    let mut joints = Vec::new();
    let mut weights = Vec::new();
    for v in 0..n {
        for i in 0..8u16 {
            joints.push((v as u16 + i * 3) % 9);
            // One vertex in ten has a zero weight among its eight.
            weights.push(if v % 10 == 0 && i == 5 {
                0.0
            } else {
                rng.next_f32() + 0.01
            });
        }
    }
    let influences = Influences::new(8, joints, weights, 9).unwrap();
    let indices: Vec<u32> = (0..n as u32 / 3 * 3).collect();
    let mesh = Mesh {
        name: "blob".into(),
        primitives: vec![Primitive {
            positions,
            normals: Some(normals),
            indices: Some(indices),
            mode: 4,
            influences: Some(influences),
            morph_targets: targets,
        }],
        default_weights: vec![0.0, 0.0],
    };
    Model::new(
        skeleton,
        vec![skin],
        vec![mesh],
        vec![MeshInstance {
            joint: 0,
            mesh: 0,
            skin: Some(0),
            morph_slot: Some(0),
        }],
        vec![MorphSlot {
            joint: 0,
            offset: 0,
            count: 2,
        }],
        vec![0.0, 0.0],
        vec![],
    )
    .unwrap()
}

#[test]
fn synthetic_eight_influences_per_vertex() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(12345);
    let model = synthetic_model(&mut rng);
    assert_eq!(
        model.meshes[0].primitives[0]
            .influences
            .as_ref()
            .unwrap()
            .per_vertex,
        8
    );
    let mut scene = GpuModel::new(&gpu, &model, None).unwrap();
    let mut pose = model.pose_buffers();
    let mut worst = Errors::default();
    for _ in 0..4 {
        for (j, t) in pose.local.iter_mut().enumerate() {
            let axis = Vec3::new(
                rng.next_f32() - 0.5,
                rng.next_f32() - 0.5,
                rng.next_f32() - 0.5,
            );
            t.rotation = Quat::from_axis_angle(axis.normalize_or(Vec3::Y), rng.next_f32() * 2.0);
            if j == 4 {
                t.scale = Vec3::new(1.5, 0.7, 1.1);
            }
        }
        pose.weights = vec![rng.next_f32(), rng.next_f32() - 0.5];
        model.finish_pose(&mut pose).unwrap();
        let e = common::compare(&gpu, &model, &mut scene, &pose);
        worst.position_abs = worst.position_abs.max(e.position_abs);
        worst.position_rel = worst.position_rel.max(e.position_rel);
        worst.normal_rad = worst.normal_rad.max(e.normal_rad);
        worst.vertices = e.vertices;
    }
    check("synthetic 8 influences", worst);
}
