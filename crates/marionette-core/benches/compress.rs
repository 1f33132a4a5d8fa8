//! Compressed-clip decompression (forward, backward, random) against raw sampling, and
//! compression throughput. The input is a seeded synthetic mocap-shaped clip (31 joints in
//! CMU's hierarchy shape, 120 Hz, 10 s, centimetres), built outside the timed loops.
//! Run: `cargo bench -p marionette-core --bench compress`.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use marionette_core::compress::{
    compress, CompressedClip, CompressionSettings, DecompressionJob, UNITS_PER_CM_CENTIMETRES,
};
use marionette_core::glam::{EulerRot, Quat, Vec3};
use marionette_core::{
    Clip, Interpolation, JointDef, RotationTrack, SamplingContext, SamplingJob, Skeleton,
    Transform, Vec3Track,
};

const JOINTS: usize = 31;
const RATE_HZ: f32 = 120.0;
const FRAMES: usize = 1200;

/// A skeleton of 5 chains of 6 joints under a root, and a clip of smooth, noisy rotations.
fn input() -> (Skeleton, Clip) {
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    };
    let defs: Vec<JointDef> = (0..JOINTS)
        .map(|i| JointDef {
            name: format!("j{i}"),
            parent: if i == 0 {
                None
            } else if (i - 1) % 6 == 0 {
                Some(0)
            } else {
                Some(i - 1)
            },
            rest: Transform {
                translation: Vec3::new(0.0, 8.0, 0.0),
                ..Transform::IDENTITY
            },
        })
        .collect();
    let (skeleton, _) = Skeleton::new(&defs).unwrap();
    let times: Vec<f32> = (0..FRAMES).map(|f| f as f32 / RATE_HZ).collect();
    let rotations = (0..JOINTS)
        .map(|j| {
            let (a, b, c) = (next() * 4.0, next() * 4.0, next() * 4.0);
            let values = times
                .iter()
                .map(|&t| {
                    Quat::from_euler(
                        EulerRot::ZYX,
                        (t * a).sin() * 0.6 + next() * 0.002,
                        (t * b).cos() * 0.4,
                        (t * c).sin() * 0.8,
                    )
                })
                .collect();
            RotationTrack::new_rotation("r", j as u32, Interpolation::Linear, times.clone(), values)
                .unwrap()
        })
        .collect();
    let root = Vec3Track::new(
        "t",
        0,
        Interpolation::Linear,
        times.clone(),
        times
            .iter()
            .map(|&t| Vec3::new(t * 50.0, 90.0 + (t * 6.0).sin() * 3.0, 0.0))
            .collect(),
        1,
    )
    .unwrap();
    let mut clip = Clip::new("synthetic", vec![root], rotations, vec![], vec![]);
    clip.frame_rate_hz = Some(RATE_HZ);
    (skeleton, clip)
}

fn settings() -> CompressionSettings {
    CompressionSettings {
        units_per_cm: UNITS_PER_CM_CENTIMETRES,
        ..CompressionSettings::default()
    }
}

/// 256 playback times: forward steps, the same backwards, and seeded random seeks.
fn playback_times(duration: f32) -> [(&'static str, Vec<f32>); 3] {
    let forward: Vec<f32> = (0..256).map(|i| duration * i as f32 / 255.0).collect();
    let backward: Vec<f32> = forward.iter().rev().copied().collect();
    let mut s = 0x9E37_79B9u32;
    let random = (0..256)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            duration * (s as f32 / u32::MAX as f32)
        })
        .collect();
    [
        ("forward", forward),
        ("backward", backward),
        ("random", random),
    ]
}

fn bench_decompress(c: &mut Criterion) {
    let (skeleton, clip) = input();
    let (compressed, report) = compress(&clip, &skeleton, &settings()).unwrap();
    eprintln!(
        "synthetic clip: ratio {:.2}, max {:.4} cm, {} → {} bytes",
        report.ratio, report.error.max_cm, report.raw_bytes, report.compressed_bytes
    );
    let mut group = c.benchmark_group("decompress_pose");
    group.throughput(Throughput::Elements(256));
    for (name, times) in playback_times(clip.duration) {
        let mut pose = skeleton.rest_pose().to_vec();
        group.bench_function(format!("compressed/{name}"), |b| {
            b.iter(|| {
                for &t in &times {
                    decompress(&compressed, t, &mut pose);
                }
                black_box(&pose);
            })
        });
        let mut context = SamplingContext::new(&clip);
        group.bench_function(format!("raw_clip/{name}"), |b| {
            b.iter(|| {
                for &t in &times {
                    SamplingJob {
                        clip: &clip,
                        context: &mut context,
                        time: t,
                        local: &mut pose,
                        weights: &mut [],
                        weight_offsets: &[],
                    }
                    .run()
                    .unwrap();
                }
                black_box(&pose);
            })
        });
    }
    group.finish();
}

fn decompress(clip: &CompressedClip, time: f32, pose: &mut [Transform]) {
    DecompressionJob {
        clip,
        time,
        local: pose,
        weights: &mut [],
        weight_offsets: &[],
    }
    .run()
    .unwrap();
}

fn bench_compress(c: &mut Criterion) {
    let (skeleton, clip) = input();
    let mut group = c.benchmark_group("compress");
    group.sample_size(10);
    // Throughput in joint samples (joints × frames) per second.
    group.throughput(Throughput::Elements((JOINTS * FRAMES) as u64));
    group.bench_function("synthetic_31_joints_1200_frames", |b| {
        b.iter(|| black_box(compress(&clip, &skeleton, &settings()).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench_decompress, bench_compress);
criterion_main!(benches);
