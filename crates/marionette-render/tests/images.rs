//! Rendered pictures: silhouette against a CPU projection, motion, coverage, determinism,
//! and bad input that must give a picture or a clear error, never a panic.

mod common;

use common::{asset, gpu};
use glam::{Vec3, Vec4Swizzles};
use marionette_core::{Mesh, MeshInstance, Model, Primitive, SamplingContext};
use marionette_gltf::{EncodedImage, Materials, PrimitiveMaterial};
use marionette_render::{
    clip_bounds, shapes, write_png, Camera, Frame, Gpu, GpuModel, Overlay, RenderError, Renderer,
    View,
};

const W: u32 = 128;
const H: u32 = 96;

/// Pixels that differ from the background (taken from the top-left corner).
fn mask(f: &Frame) -> Vec<bool> {
    let bg = f.pixel(0, 0);
    f.rgba
        .chunks_exact(4)
        .map(|p| (0..3).any(|c| (p[c] as i32 - bg[c] as i32).abs() > 6))
        .collect()
}

fn coverage(f: &Frame) -> f32 {
    let m = mask(f);
    m.iter().filter(|&&x| x).count() as f32 / m.len() as f32
}

fn render_at(
    gpu: &Gpu,
    model: &Model,
    scene: &mut GpuModel,
    clip: usize,
    times: &[f32],
) -> Vec<Frame> {
    let camera = Camera::framing(&clip_bounds(model, Some(clip), 12), 30.0, 15.0, None);
    let renderer = Renderer::new(gpu, W, H).unwrap();
    let mut pose = model.pose_buffers();
    let mut ctx = SamplingContext::new(&model.clips[clip]);
    times
        .iter()
        .map(|&t| {
            model.evaluate_clip(clip, &mut ctx, t, &mut pose).unwrap();
            scene.update(gpu, model, &pose).unwrap();
            renderer
                .render(gpu, scene, &View::new(camera), None)
                .unwrap()
        })
        .collect()
}

/// CPU rasterization of the rest-pose triangles at pixel centres with the same matrix.
fn cpu_silhouette(model: &Model, camera: &Camera) -> Vec<bool> {
    let vp = camera.view_proj(W as f32 / H as f32);
    let pose = model.pose_buffers();
    let mut out = vec![false; (W * H) as usize];
    for (i, inst) in model.instances.iter().enumerate() {
        for (p, prim) in model.meshes[inst.mesh].primitives.iter().enumerate() {
            let mut pos = Vec::new();
            model
                .deform_primitive(i, p, &pose, &mut Default::default(), &mut pos, None)
                .unwrap();
            let screen: Vec<Vec3> = pos
                .iter()
                .map(|&v| {
                    let c = vp * v.extend(1.0);
                    let ndc = c.xyz() / c.w;
                    Vec3::new(
                        (ndc.x + 1.0) * 0.5 * W as f32,
                        (1.0 - ndc.y) * 0.5 * H as f32,
                        ndc.z,
                    )
                })
                .collect();
            for t in prim.indices.as_ref().unwrap().chunks_exact(3) {
                let [a, b, c] = [
                    screen[t[0] as usize],
                    screen[t[1] as usize],
                    screen[t[2] as usize],
                ];
                let edge = |p: Vec3, q: Vec3, x: f32, y: f32| {
                    (q.x - p.x) * (y - p.y) - (q.y - p.y) * (x - p.x)
                };
                let area = edge(a, b, c.x, c.y);
                if area == 0.0 {
                    continue;
                }
                let (x0, x1) = (
                    a.x.min(b.x).min(c.x).floor().max(0.0) as u32,
                    a.x.max(b.x).max(c.x).ceil().min(W as f32) as u32,
                );
                let (y0, y1) = (
                    a.y.min(b.y).min(c.y).floor().max(0.0) as u32,
                    a.y.max(b.y).max(c.y).ceil().min(H as f32) as u32,
                );
                for y in y0..y1 {
                    for x in x0..x1 {
                        let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                        let w0 = edge(b, c, px, py) / area;
                        let w1 = edge(c, a, px, py) / area;
                        let w2 = edge(a, b, px, py) / area;
                        if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                            out[(y * W + x) as usize] = true;
                        }
                    }
                }
            }
        }
    }
    out
}

#[test]
fn static_silhouette_matches_cpu_projection() {
    let Some(gpu) = gpu() else { return };
    let model = shapes::torus_morph_model(48, 24);
    let mut scene = GpuModel::new(&gpu, &model, None).unwrap();
    let pose = model.pose_buffers();
    scene.update(&gpu, &model, &pose).unwrap();
    let camera = Camera::framing(&clip_bounds(&model, None, 1), 20.0, 35.0, None);
    let frame = Renderer::new(&gpu, W, H)
        .unwrap()
        .render(&gpu, &scene, &View::new(camera), None)
        .unwrap();
    let gpu_mask = mask(&frame);
    let cpu_mask = cpu_silhouette(&model, &camera);
    let inter = gpu_mask
        .iter()
        .zip(&cpu_mask)
        .filter(|(a, b)| **a && **b)
        .count();
    let union = gpu_mask
        .iter()
        .zip(&cpu_mask)
        .filter(|(a, b)| **a || **b)
        .count();
    let iou = inter as f32 / union as f32;
    eprintln!("silhouette IoU {iou:.4} ({inter} / {union} pixels)");
    assert!(union > 500, "silhouette too small: {union}");
    assert!(iou > 0.95, "IoU {iou}");
}

#[test]
fn animated_clips_change_over_time_with_partial_coverage() {
    let Some(gpu) = gpu() else { return };
    for file in [
        "CesiumMan.glb",
        "Fox.glb",
        "BoxAnimated.glb",
        "AnimatedMorphCube.glb",
    ] {
        let a = asset(file);
        let model = &a.model;
        let mut scene = GpuModel::new(&gpu, model, None).unwrap();
        let d = model.clips[0].duration;
        let frames = render_at(&gpu, model, &mut scene, 0, &[0.0, d * 0.3, d * 0.6]);
        let changed: Vec<usize> = frames
            .windows(2)
            .map(|w| {
                w[0].rgba
                    .chunks(4)
                    .zip(w[1].rgba.chunks(4))
                    .filter(|(a, b)| a != b)
                    .count()
            })
            .collect();
        let cov: Vec<f32> = frames.iter().map(coverage).collect();
        eprintln!("{file}: changed pixels {changed:?}, coverage {cov:?}");
        assert!(
            changed.iter().all(|&c| c > 20),
            "{file}: frames do not change: {changed:?}"
        );
        assert!(
            cov.iter().all(|&c| c > 0.01 && c < 0.95),
            "{file}: coverage {cov:?}"
        );
    }
}

#[test]
fn same_pose_renders_identically() {
    let Some(gpu) = gpu() else { return };
    let a = asset("RobotExpressive.glb");
    let materials =
        marionette_gltf::load_materials(format!("{}/RobotExpressive.glb", common::ASSETS)).unwrap();
    let mut scene = GpuModel::new(&gpu, &a.model, Some(&materials)).unwrap();
    let f1 = render_at(&gpu, &a.model, &mut scene, 1, &[0.4]);
    let f2 = render_at(&gpu, &a.model, &mut scene, 1, &[0.4]);
    assert_eq!(f1, f2);
}

#[test]
fn textures_and_skeleton_overlay_show() {
    let Some(gpu) = gpu() else { return };
    let path = format!("{}/CesiumMan.glb", common::ASSETS);
    let a = asset("CesiumMan.glb");
    let materials = marionette_gltf::load_materials(&path).unwrap();
    let mut scene = GpuModel::new(&gpu, &a.model, Some(&materials)).unwrap();
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    let mut plain = GpuModel::new(&gpu, &a.model, None).unwrap();
    let textured = render_at(&gpu, &a.model, &mut scene, 0, &[0.5]).remove(0);
    let untextured = render_at(&gpu, &a.model, &mut plain, 0, &[0.5]).remove(0);
    assert_eq!(
        mask(&textured),
        mask(&untextured),
        "texture must not change the silhouette"
    );
    assert_ne!(textured.rgba, untextured.rgba);
    // The skeleton overlay draws on top in its own colours.
    let model = &a.model;
    let bounds = clip_bounds(model, Some(0), 4);
    let camera = Camera::framing(&bounds, 30.0, 15.0, None);
    let mut pose = model.pose_buffers();
    let mut ctx = SamplingContext::new(&model.clips[0]);
    model.evaluate_clip(0, &mut ctx, 0.5, &mut pose).unwrap();
    let mut overlay = Overlay::default();
    overlay.add_grid(&bounds, 8);
    overlay.add_skeleton(model, &pose, bounds.diagonal() * 0.01);
    scene.update(&gpu, model, &pose).unwrap();
    let with = Renderer::new(&gpu, W, H)
        .unwrap()
        .render(&gpu, &scene, &View::new(camera), Some(&overlay))
        .unwrap();
    assert_ne!(with.rgba, textured.rgba);
}

#[test]
fn mesh_without_normals_gets_computed_ones() {
    let Some(gpu) = gpu() else { return };
    let a = asset("Fox.glb");
    assert!(a.model.meshes[0].primitives[0].normals.is_none());
    let scene = GpuModel::new(&gpu, &a.model, None).unwrap();
    assert!(
        scene.warnings.iter().any(|w| w.contains("no normals")),
        "{:?}",
        scene.warnings
    );
}

#[test]
fn missing_or_broken_texture_falls_back_to_the_factor() {
    let Some(gpu) = gpu() else { return };
    let a = asset("Fox.glb");
    let materials = Materials {
        primitives: vec![vec![PrimitiveMaterial {
            base_color_factor: [0.2, 0.8, 0.2, 1.0],
            base_color_image: Some(EncodedImage {
                mime_type: "image/png".into(),
                bytes: b"not a png".to_vec(),
            }),
            image_index: Some(0),
            ..Default::default()
        }]],
        warnings: vec![],
    };
    let mut scene = GpuModel::new(&gpu, &a.model, Some(&materials)).unwrap();
    assert!(
        scene.warnings.iter().any(|w| w.contains("cannot decode")),
        "{:?}",
        scene.warnings
    );
    let f = render_at(&gpu, &a.model, &mut scene, 0, &[0.1]).remove(0);
    assert!(coverage(&f) > 0.01);
}

#[test]
fn zero_area_triangles_and_zero_length_clips_render() {
    let Some(gpu) = gpu() else { return };
    let mut model = shapes::torus_morph_model(12, 8);
    // Append a primitive of degenerate triangles (all three corners equal or collinear).
    let degenerate = Primitive {
        positions: vec![
            Vec3::ZERO,
            Vec3::ZERO,
            Vec3::ZERO,
            Vec3::X,
            Vec3::X * 2.0,
            Vec3::X * 3.0,
        ],
        normals: None,
        indices: Some(vec![0, 1, 2, 3, 4, 5]),
        mode: 4,
        influences: None,
        morph_targets: vec![],
    };
    model = Model::new(
        model.skeleton.clone(),
        vec![],
        vec![
            model.meshes[0].clone(),
            Mesh {
                name: "flat".into(),
                primitives: vec![degenerate],
                default_weights: vec![],
            },
        ],
        vec![
            model.instances[0].clone(),
            MeshInstance {
                joint: 0,
                mesh: 1,
                skin: None,
                morph_slot: None,
            },
        ],
        model.morph_slots.clone(),
        model.rest_weights().to_vec(),
        vec![],
    )
    .unwrap();
    let mut scene = GpuModel::new(&gpu, &model, None).unwrap();
    let pose = model.pose_buffers();
    scene.update(&gpu, &model, &pose).unwrap();
    let camera = Camera::framing(&clip_bounds(&model, None, 1), 0.0, 20.0, None);
    let f = Renderer::new(&gpu, W, H)
        .unwrap()
        .render(&gpu, &scene, &View::new(camera), None)
        .unwrap();
    assert!(coverage(&f) > 0.01);
    // A clip of duration 0 (one key): bounds and frames still work.
    let a = asset("AnimatedTriangle.gltf");
    let mut model0 = a.model.clone();
    for c in &mut model0.clips {
        for t in &mut c.rotations {
            t.times.truncate(1);
            let keep = t.values[0];
            t.values = vec![keep];
        }
        c.duration = 0.0;
    }
    let b = clip_bounds(&model0, Some(0), 8);
    assert!(!b.is_empty());
    let mut scene0 = GpuModel::new(&gpu, &model0, None).unwrap();
    let frames = render_at(&gpu, &model0, &mut scene0, 0, &[0.0, 0.0]);
    assert_eq!(frames[0], frames[1]);
}

#[test]
fn bad_sizes_and_unwritable_paths_are_errors() {
    let Some(gpu) = gpu() else { return };
    assert!(matches!(
        Renderer::new(&gpu, 0, 10),
        Err(RenderError::Input { .. })
    ));
    assert!(matches!(
        Renderer::new(&gpu, 1 << 20, 10),
        Err(RenderError::Input { .. })
    ));
    let frame = Frame {
        width: 2,
        height: 2,
        rgba: vec![0; 16],
    };
    let err = write_png("/nonexistent-dir/x.png".as_ref(), &frame).unwrap_err();
    assert!(matches!(err, RenderError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent-dir/x.png"), "{err}");
}
