//! Crowd scaling: characters (1 → 100,000), joints (ozz's 67-joint human, RecursiveSkeletons'
//! 924-node tree, a 1,024-joint synthetic chain-of-chains) and threads (1, 2). Each
//! character is an animator playing a phase-synced blend of two clips (sample ×2, blend,
//! local-to-model, skinning palette; `marionette_core::crowd::Crowd`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::{Mat4, Quat, Vec3};
use marionette_core::animator::Rig;
use marionette_core::clip::Track;
use marionette_core::crowd::{Crowd, TwoClipState};
use marionette_core::{Clip, Interpolation, JointDef, Model, Skeleton, Skin, Transform};
use std::path::PathBuf;
use std::sync::Arc;

fn load(name: &str) -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(name);
    marionette_gltf::load(&path).unwrap().model
}

/// `joints` joints in chains of 16, every joint with a 30-key rotation and translation track.
fn synthetic(joints: usize) -> Model {
    let defs: Vec<JointDef> = (0..joints)
        .map(|i| JointDef {
            name: format!("j{i}"),
            parent: (i % 16 != 0).then(|| i - 1).or((i > 0).then_some(0)),
            rest: Transform {
                translation: Vec3::new(0.0, 0.1, 0.0),
                ..Transform::IDENTITY
            },
        })
        .collect();
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let times: Vec<f32> = (0..30).map(|k| k as f32 / 30.0).collect();
    let clip = |phase: f32| {
        let rotations = (0..joints as u32)
            .map(|j| {
                let values = times
                    .iter()
                    .map(|&t| {
                        Quat::from_rotation_z(
                            (t * std::f32::consts::TAU + phase + j as f32 * 0.1).sin() * 0.3,
                        )
                    })
                    .collect();
                Track::new_rotation("r", j, Interpolation::Linear, times.clone(), values).unwrap()
            })
            .collect();
        let translations = (0..joints as u32)
            .map(|j| {
                let values = times
                    .iter()
                    .map(|&t| {
                        Vec3::new(
                            0.0,
                            0.1 + 0.01 * (t * std::f32::consts::TAU + phase).cos(),
                            0.0,
                        )
                    })
                    .collect();
                Track::new("t", j, Interpolation::Linear, times.clone(), values, 1).unwrap()
            })
            .collect();
        Clip::new("c", translations, rotations, vec![], vec![])
    };
    let skin = Skin::new("all".into(), (0..joints as u32).collect(), None, joints).unwrap();
    Model::new(
        skeleton,
        vec![skin],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![clip(0.0), clip(1.0)],
    )
    .unwrap()
}

fn crowd(c: &mut Criterion) {
    let arnaud = load("peer/arnaud.glb");
    let mut pab = load("peer/pab_walk.glb");
    pab.clips.extend(load("peer/pab_jog.glb").clips);
    // pab has no skin: use arnaud's (same skeleton) for the palette.
    pab.skins = arnaud.skins.clone();
    let recursive = {
        let mut m = load("gltf/RecursiveSkeletons.glb");
        if m.clips.len() < 2 {
            let c0 = m.clips[0].clone();
            m.clips.push(c0);
        }
        m
    };
    let rigs = |model: Model| {
        let mut rig = Rig::new(Arc::new(model)).unwrap();
        let blend = rig.add_blend("ab", &[(0, 0.5), (1, 0.5)], true).unwrap();
        (Arc::new(rig), blend)
    };
    let models: Vec<(&str, Model)> = vec![
        ("pab67_walk_jog", pab),
        ("recursive924", recursive),
        ("synthetic1024", synthetic(1024)),
    ];
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut group = c.benchmark_group(format!("crowd/threads{threads}"));
        group.sample_size(10);
        for (label, model) in &models {
            let counts: &[usize] = if label.starts_with("pab") {
                &[1, 100, 1_000, 10_000, 100_000]
            } else {
                &[100, 1_000]
            };
            for &n in counts {
                let (rig, blend) = rigs(model.clone());
                let states: Vec<TwoClipState> = (0..n)
                    .map(|i| TwoClipState {
                        phase: (i as f32 * 0.618_034).fract(),
                        weight: (i as f32 * 0.381_966 + 0.25).fract(),
                    })
                    .collect();
                let mut crowd = Crowd::two_clip(rig, blend, &states).unwrap();
                group.throughput(Throughput::Elements(n as u64));
                group.bench_function(BenchmarkId::new(*label, n), |b| {
                    b.iter(|| pool.install(|| crowd.update(1.0 / 60.0)))
                });
                std::hint::black_box(
                    crowd
                        .palette(0, 0)
                        .first()
                        .copied()
                        .unwrap_or(Mat4::IDENTITY),
                );
            }
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(2));
    targets = crowd
}
criterion_main!(benches);
