//! Samples ozz's walk, compressed with ACL's defaults, in place for N frames at 60 Hz (or at
//! pseudo-random times with `random`): a target for `perf` / cachegrind.
//!
//! `cargo run --release -p marionette-gltf --example compressed_profile -- 100000 [random|soa|still|stats]`
//! (`soa`: the same clip uncompressed, as an `SoaClip`, forward; `still`: one time over and
//! over, so no key is decoded; `stats`: the clip's layout and the sampler's bytes too).

use marionette_core::compress::{compress, CompressedSampler, CompressionSettings};
use marionette_core::soa::{sample_soa, SoaClip, SoaCursor, SoaTransform};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let mode = args.next().unwrap_or_default();
    let random = mode == "random";
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let model = marionette_gltf::load(dir.join("peer/arnaud.glb"))
        .unwrap()
        .model;
    let clip = model
        .clips
        .iter()
        .find(|c| c.name == "walk")
        .unwrap_or(&model.clips[0]);
    let soa = SoaClip::from_clip(clip, &model.skeleton).unwrap();
    let mut soa_cursor = SoaCursor::default();
    let (clip, _) = compress(clip, &model.skeleton, &CompressionSettings::default()).unwrap();
    if mode == "stats" {
        use marionette_core::compress::TrackFormat;
        let seg = clip
            .tracks()
            .iter()
            .filter(|t| t.format == TrackFormat::Segmented)
            .count();
        let keyed = clip
            .tracks()
            .iter()
            .filter(|t| t.format == TrackFormat::Keyed)
            .count();
        println!(
            "rate {} Hz, samples {}, segment {} x {}, tracks {} (segmented {seg}, keyed {keyed}), bytes {}",
            clip.sample_rate_hz(),
            clip.sample_count(),
            clip.segment_samples(),
            clip.segment_count(),
            clip.tracks().len(),
            clip.size_bytes()
        );
    }
    let sampler = CompressedSampler::new(&clip, model.rest_local()).unwrap();
    let mut cursor = sampler.cursor();
    if mode == "stats" {
        println!(
            "cursor {} bytes, sampler {} bytes",
            cursor.size_bytes(),
            sampler.size_bytes()
        );
    }
    let mut pose = vec![SoaTransform::IDENTITY; sampler.group_count()];
    let duration = clip.duration_secs();
    let (mut t, mut seed) = (0.0f32, 12345u32);
    let mut sum = 0.0f32;
    let start = std::time::Instant::now();
    for _ in 0..n {
        if mode == "still" {
            t = 0.123;
        } else if random {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            t = (seed >> 8) as f32 / (1u32 << 24) as f32 * duration;
        } else {
            t = (t + 1.0 / 60.0) % duration;
        }
        if mode == "soa" {
            sample_soa(&soa, &mut soa_cursor, std::hint::black_box(t), &mut pose);
        } else {
            sampler.sample(&mut cursor, std::hint::black_box(t), &mut pose);
        }
        sum += pose[1].rotation.x.x;
    }
    let ns = start.elapsed().as_nanos() as f64 / n.max(1) as f64;
    println!("{n} samples, {ns:.1} ns each, checksum {sum}");
}
