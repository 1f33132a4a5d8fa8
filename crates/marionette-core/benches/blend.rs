//! Blending, synced cross-fade and event-lookup costs. Inputs are built outside the timed
//! loops from a fixed seed. Run: `cargo bench -p marionette-core --bench blend`.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use marionette_core::glam::{EulerRot, Quat, Vec3};
use marionette_core::{
    BlendJob, BlendLayer, Clip, ClipEvent, CrossFade, EventTrack, FadeCurve, FiredEvent,
    Interpolation, JointAccum, LoopMode, Playback, RotationTrack, SamplingContext, SyncGroup,
    SyncedBlendJob, Transform, Vec3Track, DEFAULT_BLEND_THRESHOLD,
};

/// A deterministic pseudo-random pose (xorshift from `seed`).
fn pose(seed: u64, joints: usize) -> Vec<Transform> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..joints)
        .map(|_| Transform {
            translation: Vec3::new(next(), next(), next()),
            rotation: Quat::from_euler(EulerRot::YXZ, next() * 6.0, next() * 3.0, next() * 6.0),
            scale: Vec3::splat(0.5 + next()),
        })
        .collect()
}

fn bench_blend(c: &mut Criterion) {
    let mut group = c.benchmark_group("blend");
    for &joints in &[24usize, 100, 1000] {
        let rest = pose(0, joints);
        let inputs: Vec<Vec<Transform>> = (1..=4).map(|i| pose(i, joints)).collect();
        let mut out = vec![Transform::IDENTITY; joints];
        let mut scratch = vec![JointAccum::default(); joints];
        group.throughput(Throughput::Elements(joints as u64));
        for ways in [2usize, 4] {
            let layers: Vec<BlendLayer<'_>> = inputs[..ways]
                .iter()
                .enumerate()
                .map(|(i, p)| BlendLayer {
                    local: p,
                    weight: 1.0 + i as f32,
                    mask: None,
                })
                .collect();
            group.bench_with_input(
                BenchmarkId::new(format!("{ways}-way"), joints),
                &joints,
                |b, _| {
                    b.iter(|| {
                        BlendJob {
                            layers: black_box(&layers),
                            additive: &[],
                            rest: &rest,
                            threshold: DEFAULT_BLEND_THRESHOLD,
                            scratch: &mut scratch,
                            output: &mut out,
                        }
                        .run()
                        .unwrap();
                        black_box(&out);
                    })
                },
            );
        }
    }
    group.finish();
}

/// A looping clip animating every joint's rotation and translation with `keys` keys.
fn clip(name: &str, joints: usize, keys: usize, duration: f32, phase: f32) -> Clip {
    let times: Vec<f32> = (0..keys)
        .map(|k| duration * k as f32 / (keys - 1) as f32)
        .collect();
    let rotations = (0..joints)
        .map(|j| {
            let values = (0..keys)
                .map(|k| Quat::from_rotation_y(phase + (j + k) as f32 * 0.1))
                .collect();
            RotationTrack::new_rotation("r", j as u32, Interpolation::Linear, times.clone(), values)
                .unwrap()
        })
        .collect();
    let translations = (0..joints)
        .map(|j| {
            let values = (0..keys)
                .map(|k| Vec3::splat((j * k) as f32 * 0.01))
                .collect();
            Vec3Track::new(
                "t",
                j as u32,
                Interpolation::Linear,
                times.clone(),
                values,
                1,
            )
            .unwrap()
        })
        .collect();
    Clip::new(name, translations, rotations, vec![], vec![])
}

fn bench_crossfade_sync(c: &mut Criterion) {
    let joints = 24;
    let walk = clip("walk", joints, 18, 0.708, 0.0);
    let run = clip("run", joints, 29, 1.16, 0.5);
    let clips = [&walk, &run];
    let durations = [f64::from(walk.duration), f64::from(run.duration)];
    let rest = pose(0, joints);
    let mut contexts = [SamplingContext::new(&walk), SamplingContext::new(&run)];
    let mut poses = vec![rest.clone(), rest.clone()];
    let mut out = rest.clone();
    let mut scratch = vec![JointAccum::default(); joints];
    let fade = CrossFade::new(0.0, 1.0, FadeCurve::SmoothStep).unwrap();
    let mut group_state = SyncGroup::default();
    let mut t = 0.0f64;
    let dt = 1.0 / 60.0;
    c.bench_function("crossfade_sync/24 joints, sample 2 clips + blend", |b| {
        b.iter(|| {
            t = (t + dt) % 1.0;
            let w = fade.target_weight(t).unwrap() as f32;
            let weights = [1.0 - w, w];
            group_state.advance(dt, &weights, &durations).unwrap();
            SyncedBlendJob {
                clips: &clips,
                weights: &weights,
                ratio: group_state.ratio(),
                contexts: &mut contexts,
                poses: &mut poses,
                rest: &rest,
                morph_weights: &mut [],
                weight_offsets: &[],
                scratch: &mut scratch,
                output: &mut out,
            }
            .run()
            .unwrap();
            black_box(&out);
        })
    });
}

fn bench_events(c: &mut Criterion) {
    let mut group = c.benchmark_group("events");
    for &count in &[4usize, 64] {
        let d = 1.0;
        let track = EventTrack::new(
            d,
            (0..count)
                .map(|i| ClipEvent {
                    name: format!("e{i}"),
                    time_secs: d * i as f64 / count as f64,
                })
                .collect(),
        )
        .unwrap();
        for (label, rate, mode) in [
            ("forward", 1.0, LoopMode::Repeat),
            ("reverse", -1.0, LoopMode::Repeat),
            ("pingpong", 1.3, LoopMode::PingPong),
        ] {
            let pb = Playback::new(d, 0.0, rate, mode, None).unwrap();
            let mut t = 0.0f64;
            group.bench_with_input(
                BenchmarkId::new(format!("{label} 1/60 s step"), count),
                &count,
                |b, _| {
                    b.iter(|| {
                        let mut fired = 0usize;
                        track
                            .crossed(&pb, t, t + 1.0 / 60.0, |e: FiredEvent| fired += e.event)
                            .unwrap();
                        t += 1.0 / 60.0;
                        black_box(fired)
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_blend, bench_crossfade_sync, bench_events);
criterion_main!(benches);
