//! Prints ACL-metric compression results for BVH files:
//! `cargo run --release -p marionette-bvh --example compress_report -- FILE UNITS_PER_CM`.
use marionette_core::compress::{compress, CompressionSettings};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = std::path::Path::new(&args[0]);
    let units_per_cm: f32 = args
        .get(1)
        .map_or(1.0, |s| s.parse().expect("units per cm"));
    let model = marionette_bvh::load_model(path).expect("load");
    let settings = CompressionSettings {
        units_per_cm,
        ..CompressionSettings::default()
    };
    let start = std::time::Instant::now();
    let (clip, report) = compress(&model.clips[0], &model.skeleton, &settings).expect("compress");
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{}: {} bytes, {report:#?} in {secs:.3} s",
        path.display(),
        clip.size_bytes()
    );
}
