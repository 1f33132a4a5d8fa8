//! Prints ACL-metric compression results for BVH files:
//! `cargo run --release -p marionette-bvh --example compress_report -- FILE [UNITS_PER_CM]`
//! (without `UNITS_PER_CM`, the unit `compress::guess_units` finds from the skeleton).
use marionette_core::compress::{compress, guess_units, CompressionSettings};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = std::path::Path::new(&args[0]);
    let model = marionette_bvh::load_model(path).expect("load");
    let units_per_cm: f32 = args.get(1).map_or_else(
        || guess_units(&model.skeleton).units_per_cm,
        |s| s.parse().expect("units per cm"),
    );
    let settings = CompressionSettings {
        units_per_cm,
        ..CompressionSettings::default()
    };
    let start = std::time::Instant::now();
    let (clip, report) = compress(&model.clips[0], &model.skeleton, &settings).expect("compress");
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{}: {units_per_cm} units per cm, {} bytes, {report:#?} in {secs:.3} s",
        path.display(),
        clip.size_bytes()
    );
}
