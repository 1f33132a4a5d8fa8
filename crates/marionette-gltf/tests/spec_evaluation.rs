//! Sampling checked against values computed here, independently, from the files' raw
//! accessor bytes with f64 math written from the glTF 2.0 specification.

mod common;
use common::*;
use glam::{Mat4, Vec3};
use marionette_core::SamplingContext;

/// glTF sampler evaluation in f64 (spec appendix C): returns the value at `t`.
fn spec_sample(
    times: &[f64],
    values: &[Vec<f64>],
    interp: &str,
    t: f64,
    rotation: bool,
) -> Vec<f64> {
    let n = times.len();
    let cubic = interp == "CUBICSPLINE";
    let vertex = |k: usize| {
        if cubic {
            values[3 * k + 1].clone()
        } else {
            values[k].clone()
        }
    };
    if t <= times[0] {
        return vertex(0);
    }
    if t >= times[n - 1] {
        return vertex(n - 1);
    }
    let k = (0..n - 1)
        .find(|&k| times[k] <= t && t < times[k + 1])
        .unwrap();
    let td = times[k + 1] - times[k];
    let s = (t - times[k]) / td;
    let normalize = |v: Vec<f64>| {
        let l = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.into_iter().map(|x| x / l).collect::<Vec<_>>()
    };
    match interp {
        "STEP" => vertex(k),
        "LINEAR" if rotation => {
            let a = normalize(values[k].clone());
            let mut b = normalize(values[k + 1].clone());
            let mut d: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            if d < 0.0 {
                b.iter_mut().for_each(|x| *x = -*x);
                d = -d;
            }
            let theta = d.min(1.0).acos();
            if theta < 1e-9 {
                return a;
            }
            let (wa, wb) = (
                ((1.0 - s) * theta).sin() / theta.sin(),
                (s * theta).sin() / theta.sin(),
            );
            a.iter().zip(&b).map(|(x, y)| wa * x + wb * y).collect()
        }
        "LINEAR" => values[k]
            .iter()
            .zip(&values[k + 1])
            .map(|(a, b)| a + s * (b - a))
            .collect(),
        "CUBICSPLINE" => {
            let (s2, s3) = (s * s, s * s * s);
            let v0 = &values[3 * k + 1];
            let b0 = &values[3 * k + 2];
            let a1 = &values[3 * (k + 1)];
            let v1 = &values[3 * (k + 1) + 1];
            let r: Vec<f64> = (0..v0.len())
                .map(|i| {
                    (2.0 * s3 - 3.0 * s2 + 1.0) * v0[i]
                        + td * (s3 - 2.0 * s2 + s) * b0[i]
                        + (-2.0 * s3 + 3.0 * s2) * v1[i]
                        + td * (s3 - s2) * a1[i]
                })
                .collect();
            if rotation {
                normalize(r)
            } else {
                r
            }
        }
        other => panic!("{other}"),
    }
}

#[test]
fn interpolation_test_all_nine_clips_match_the_spec() {
    let asset = load("InterpolationTest.glb");
    let raw = RawGltf::open("InterpolationTest.glb");
    let anims = raw.json["animations"].as_array().unwrap();
    assert_eq!(anims.len(), 9);
    let mut checked = 0;
    for (c, anim) in anims.iter().enumerate() {
        let channel = &anim["channels"][0];
        let sampler = &anim["samplers"][channel["sampler"].as_u64().unwrap() as usize];
        let interp = sampler["interpolation"].as_str().unwrap();
        let path = channel["target"]["path"].as_str().unwrap();
        let node = channel["target"]["node"].as_u64().unwrap() as usize;
        let times: Vec<f64> = raw
            .floats(sampler["input"].as_u64().unwrap() as usize)
            .into_iter()
            .map(|v| v[0])
            .collect();
        let values = raw.floats(sampler["output"].as_u64().unwrap() as usize);
        assert_eq!(asset.clip_sources[c].name.as_deref(), anim["name"].as_str());
        // Key times, half-way between keys, and arbitrary times (incl. outside the range).
        let mut probes: Vec<f64> = times.clone();
        probes.extend(times.windows(2).map(|w| 0.5 * (w[0] + w[1])));
        probes.extend([-0.5, 0.0123, 0.377, 0.91, 1.2345, 1.6, 5.0]);
        let joint = asset.node_to_joint[node] as usize;
        let mut ctx = SamplingContext::new(&asset.model.clips[c]);
        let mut buffers = asset.model.pose_buffers();
        for &t in &probes {
            asset
                .model
                .evaluate_clip(c, &mut ctx, t as f32, &mut buffers)
                .unwrap();
            let expected = spec_sample(&times, &values, interp, t, path == "rotation");
            let local = buffers.local[joint];
            let ours: Vec<f64> = match path {
                "translation" => local.translation.to_array().map(f64::from).to_vec(),
                "scale" => local.scale.to_array().map(f64::from).to_vec(),
                "rotation" => {
                    let q = local.rotation.to_array().map(f64::from);
                    // q and -q are the same rotation.
                    let dot: f64 = q.iter().zip(&expected).map(|(a, b)| a * b).sum();
                    q.iter().map(|x| if dot < 0.0 { -x } else { *x }).collect()
                }
                other => panic!("{other}"),
            };
            for (a, b) in ours.iter().zip(&expected) {
                assert!(
                    (a - b).abs() < 2e-6,
                    "clip {c} ({interp} {path}) at t={t}: ours {ours:?}, spec {expected:?}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
}

/// Skinned at the bind pose (each joint's model matrix = inverse(IBM)) every vertex must
/// land on its raw POSITION.
fn bind_pose_reproduces_mesh(name: &str) {
    let asset = load(name);
    let model = &asset.model;
    let mut buffers = model.pose_buffers();
    for (s, skin) in model.skins.iter().enumerate() {
        for (k, &j) in skin.joints.iter().enumerate() {
            buffers.model[j as usize] = skin.inverse_bind[k].inverse();
        }
        skin.skinning_matrices(&buffers.model, &mut buffers.palettes[s])
            .unwrap();
    }
    let mut checked = 0;
    for (i, inst) in model.instances.iter().enumerate() {
        if inst.skin.is_none() {
            continue;
        }
        for (p, prim) in model.meshes[inst.mesh].primitives.iter().enumerate() {
            let mut out = Vec::new();
            model
                .deform_primitive(i, p, &buffers, &mut Default::default(), &mut out, None)
                .unwrap();
            let extent = prim
                .positions
                .iter()
                .fold(0.0f32, |m, v| m.max(v.abs().max_element()));
            for (a, b) in out.iter().zip(&prim.positions) {
                assert!(
                    a.distance(*b) <= 1e-5 * extent.max(1.0),
                    "{name}: {a} vs {b}"
                );
            }
            checked += out.len();
        }
    }
    assert!(checked > 0, "{name}: no skinned vertices");
}

#[test]
fn rigged_simple_bind_pose() {
    bind_pose_reproduces_mesh("RiggedSimple.glb");
}
#[test]
fn cesium_man_bind_pose() {
    bind_pose_reproduces_mesh("CesiumMan.glb");
}
#[test]
fn fox_bind_pose() {
    bind_pose_reproduces_mesh("Fox.glb");
}

/// Morph weights at key times come straight from the output accessor; positions are
/// base + Σ w·Δ from the raw accessors, placed by the node's world matrix.
fn morph_matches_raw(name: &str) {
    let asset = load(name);
    let raw = RawGltf::open(name);
    let anim = &raw.json["animations"][0];
    let sampler = &anim["samplers"][0];
    let times: Vec<f64> = raw
        .floats(sampler["input"].as_u64().unwrap() as usize)
        .into_iter()
        .map(|v| v[0])
        .collect();
    let out = raw.floats(sampler["output"].as_u64().unwrap() as usize);
    let node = anim["channels"][0]["target"]["node"].as_u64().unwrap() as usize;
    let mesh_index = raw.json["nodes"][node]["mesh"].as_u64().unwrap() as usize;
    let prim = &raw.json["meshes"][mesh_index]["primitives"][0];
    let base = raw.floats(prim["attributes"]["POSITION"].as_u64().unwrap() as usize);
    let targets: Vec<Vec<Vec<f64>>> = prim["targets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| raw.floats(t["POSITION"].as_u64().unwrap() as usize))
        .collect();
    let width = targets.len();
    assert_eq!(out.len(), times.len() * width);
    for (k, &t) in times.iter().enumerate() {
        let buffers = pose_at(&asset, Some(0), t as f32);
        let w: Vec<f64> = (0..width).map(|i| out[k * width + i][0]).collect();
        let slot = &asset.model.morph_slots[0];
        for (i, &wi) in w.iter().enumerate() {
            assert!((buffers.weights[slot.offset as usize + i] as f64 - wi).abs() < 1e-6);
        }
        let world = buffers.model[asset.node_to_joint[node] as usize];
        let ours = positions(&asset, &buffers, node, 0);
        for (v, b) in base.iter().enumerate() {
            let mut p = [b[0], b[1], b[2]];
            for (ti, d) in targets.iter().enumerate() {
                for c in 0..3 {
                    p[c] += w[ti] * d[v][c];
                }
            }
            let expected = world.transform_point3(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
            assert!(
                ours[v].distance(expected) < 1e-5,
                "{name} t={t} vertex {v}: {} vs {expected}",
                ours[v]
            );
        }
    }
}

#[test]
fn animated_morph_cube_weights_and_positions() {
    morph_matches_raw("AnimatedMorphCube.glb");
}
#[test]
fn simple_morph_weights_and_positions() {
    // Embedded (data: URI) and external-buffer copies of the same asset.
    morph_matches_raw("SimpleMorph.gltf");
    morph_matches_raw("SimpleMorph/SimpleMorph.gltf");
}

#[test]
fn box_animated_rigid_hierarchy() {
    // BoxAnimated: node 0 (root) → node 1 (inner box, rotating) and node 2 → node 3 (outer box,
    // translating). World = parent world × local, each local from the raw keys.
    let asset = load("BoxAnimated.glb");
    let raw = RawGltf::open("BoxAnimated.glb");
    let anim = &raw.json["animations"][0];
    for t in [0.0, 0.5, 1.25, 2.0, 2.9, 3.7083] {
        let buffers = pose_at(&asset, Some(0), t as f32);
        for ch in anim["channels"].as_array().unwrap() {
            let sampler = &anim["samplers"][ch["sampler"].as_u64().unwrap() as usize];
            let node = ch["target"]["node"].as_u64().unwrap() as usize;
            let path = ch["target"]["path"].as_str().unwrap();
            let times: Vec<f64> = raw
                .floats(sampler["input"].as_u64().unwrap() as usize)
                .into_iter()
                .map(|v| v[0])
                .collect();
            let values = raw.floats(sampler["output"].as_u64().unwrap() as usize);
            let v = spec_sample(
                &times,
                &values,
                sampler["interpolation"].as_str().unwrap(),
                t,
                path == "rotation",
            );
            let n = &raw.json["nodes"][node];
            let arr = |key: &str, d: &[f32]| -> Vec<f32> {
                n.get(key).map_or(d.to_vec(), |a| {
                    a.as_array().unwrap().iter().map(f).collect()
                })
            };
            let (mut tr, mut ro, sc) = (
                arr("translation", &[0.0; 3]),
                arr("rotation", &[0.0, 0.0, 0.0, 1.0]),
                arr("scale", &[1.0; 3]),
            );
            match path {
                "translation" => tr = v.iter().map(|&x| x as f32).collect(),
                "rotation" => ro = v.iter().map(|&x| x as f32).collect(),
                _ => {}
            }
            let local = Mat4::from_scale_rotation_translation(
                Vec3::from_slice(&sc),
                glam::Quat::from_slice(&ro).normalize(),
                Vec3::from_slice(&tr),
            );
            // Parent world from the raw node graph.
            let parent = raw.json["nodes"].as_array().unwrap().iter().position(|p| {
                p["children"]
                    .as_array()
                    .is_some_and(|c| c.iter().any(|c| c.as_u64() == Some(node as u64)))
            });
            let parent_world = parent.map_or(Mat4::IDENTITY, |p| {
                buffers.model[asset.node_to_joint[p] as usize]
            });
            let expected = parent_world * local;
            let ours = buffers.model[asset.node_to_joint[node] as usize];
            assert!(
                ours.abs_diff_eq(expected, 1e-5),
                "node {node} at t={t}: {ours} vs {expected}"
            );
        }
    }
}

#[test]
fn robot_expressive_weights_are_renormalized() {
    let asset = load("RobotExpressive.glb");
    let mut renormalized = 0;
    let mut skinned = 0;
    for mesh in &asset.model.meshes {
        for prim in &mesh.primitives {
            let Some(inf) = &prim.influences else {
                continue;
            };
            skinned += inf.vertex_count();
            renormalized += inf.renormalized_vertices;
            for w in inf.weights.chunks_exact(inf.per_vertex) {
                let sum: f32 = w.iter().sum();
                assert!((sum - 1.0).abs() < 1e-5, "sum {sum}");
            }
        }
    }
    // The file's own sums run from 1.002 to 1.755 on 752 of its 1108 skinned vertices.
    assert_eq!(skinned, 1108);
    assert_eq!(renormalized, 752);
    assert!(asset.warnings.iter().any(|w| w.contains("renormalized")));
}

#[test]
fn frames_and_samples_of_real_clips() {
    // Fox Walk: 24 Hz keys, 0.7083 s = 17 frames; it loops, so its 18th key repeats the
    // first and it has 17 samples.
    let fox = load("Fox.glb");
    let walk = fox.model.clips[fox.model.find_clip("Walk").unwrap()]
        .frame_timing()
        .unwrap();
    assert_eq!(
        (
            walk.frame_rate_hz,
            walk.frame_count(),
            walk.looping,
            walk.sample_count()
        ),
        (24.0, 17, true, 17)
    );
    assert_eq!(fox.model.clips[1].rotations[0].key_count(), 18);
    // RobotExpressive Death does not loop: 23 frames, 24 samples.
    let robot = load("RobotExpressive.glb");
    let death = robot.model.clips[robot.model.find_clip("Death").unwrap()]
        .frame_timing()
        .unwrap();
    assert_eq!(
        (death.frame_count(), death.looping, death.sample_count()),
        (23, false, 24)
    );
    // Seconds ↔ frames ↔ normalized time.
    assert!((walk.seconds_to_frame(0.5) - 12.0).abs() < 1e-4);
    assert!((walk.ratio_to_seconds(0.5) - 0.3541667).abs() < 1e-5);
}
