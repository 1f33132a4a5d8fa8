//! Sprite sampling for crowds (100,000 sprites, each with its own start time and a view
//! direction) and point-cache playback (ns per vertex). Inputs are built outside the timed
//! loops from a fixed seed. Run: `cargo bench -p marionette-core --bench sprites`.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use marionette_core::glam::Vec3;
use marionette_core::sprite::{
    view_direction, Direction, FrameTag, Rect, SpriteFrame, SpriteSample, SpriteSheet,
};
use marionette_core::vertex_cache::VertexCache;
use marionette_core::{LoopMode, Playback};

fn rng(seed: u64) -> impl FnMut() -> f32 {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// 8 directions × 8 frames of a run cycle, 100 ms each (a baked-impostor layout).
fn sheet() -> SpriteSheet {
    let mut frames = Vec::new();
    let mut tags = Vec::new();
    for d in 0..8u32 {
        for f in 0..8u32 {
            frames.push(SpriteFrame::untrimmed(
                format!("d{d}f{f}"),
                Rect::new(f * 64, d * 64, 64, 64),
                0.1,
            ));
        }
        tags.push(FrameTag {
            name: format!("dir{d}"),
            from: (d * 8) as usize,
            to: (d * 8 + 7) as usize,
            direction: Direction::Forward,
        });
    }
    SpriteSheet::new((512, 512), frames, tags).unwrap()
}

fn bench_sprites(c: &mut Criterion) {
    let sheet = sheet();
    let clips: Vec<_> = (0..8)
        .map(|d| sheet.clip(Some(&format!("dir{d}"))).unwrap())
        .collect();
    let n = 100_000;
    let mut r = rng(7);
    let playbacks: Vec<Playback> = (0..n)
        .map(|_| {
            clips[0]
                .playback(
                    f64::from(r() * 10.0),
                    0.8 + f64::from(r()) * 0.4,
                    LoopMode::Repeat,
                    None,
                )
                .unwrap()
        })
        .collect();
    let positions: Vec<Vec3> = (0..n)
        .map(|_| Vec3::new(r() * 200.0 - 100.0, 0.0, r() * 200.0 - 100.0))
        .collect();
    let facings: Vec<Vec3> = (0..n)
        .map(|_| {
            let a = r() * std::f32::consts::TAU;
            Vec3::new(a.sin(), 0.0, a.cos())
        })
        .collect();
    let camera = Vec3::new(0.0, 30.0, 150.0);
    let mut out: Vec<SpriteSample> = Vec::with_capacity(n);
    let mut group = c.benchmark_group("sprites");
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function("sample_100k", |b| {
        let mut t = 100.0;
        b.iter(|| {
            t += 1.0 / 60.0;
            out.clear();
            for pb in &playbacks {
                out.push(clips[0].sample(pb, t).unwrap());
            }
            black_box(&out);
        })
    });
    group.bench_function("view_direction_and_sample_100k", |b| {
        let mut t = 100.0;
        b.iter(|| {
            t += 1.0 / 60.0;
            out.clear();
            for i in 0..n {
                let d = view_direction(positions[i], facings[i], camera, Vec3::Y, 8).unwrap();
                out.push(clips[d as usize].sample(&playbacks[i], t).unwrap());
            }
            black_box(&out);
        })
    });
    group.finish();
}

fn bench_point_cache(c: &mut Criterion) {
    let mut group = c.benchmark_group("point_cache");
    for &vertices in &[2500usize, 50_000] {
        let frames = 41;
        let mut r = rng(vertices as u64);
        let positions: Vec<Vec3> = (0..frames * vertices)
            .map(|_| Vec3::new(r(), r(), r()))
            .collect();
        let cache = VertexCache::uniform(vertices, 0.0, 24.0, positions).unwrap();
        let pb = cache.playback(0.0, 1.0, LoopMode::Repeat, None).unwrap();
        let mut out = vec![Vec3::ZERO; vertices];
        group.throughput(Throughput::Elements(vertices as u64));
        group.bench_with_input(BenchmarkId::new("lerp", vertices), &vertices, |b, _| {
            let mut t = 0.013;
            b.iter(|| {
                t += 1.0 / 60.0;
                cache.sample(&pb, t, &mut out).unwrap();
                black_box(&out);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_sprites, bench_point_cache);
criterion_main!(benches);
