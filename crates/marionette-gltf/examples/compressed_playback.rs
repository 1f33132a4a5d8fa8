//! Plays a compressed clip in place, as a game would: compress once (offline), prepare a
//! `CompressedSampler` once per clip and skeleton, give each character a cursor, sample
//! every frame into a caller-owned SoA pose.
//! `cargo run --release -p marionette-gltf --example compressed_playback [FILE.glb] [CLIP]`
//! (default: Fox.glb, its last clip).
use marionette_core::compress::{compress, CompressionSettings, TrackFormat, TrackKind};
use marionette_core::soa::{from_soa, SoaTransform};

fn main() {
    let mut args = std::env::args().skip(1);
    let file = args.next().unwrap_or_else(|| "assets/gltf/Fox.glb".into());
    let model = marionette_gltf::load(&file).expect("load").model;
    let index = args
        .next()
        .and_then(|n| model.clips.iter().position(|c| c.name == n))
        .unwrap_or(model.clips.len() - 1);
    // Offline: glTF is in metres (ACL's defaults: 3 cm shell, 0.01 cm error).
    let (clip, report) = compress(
        &model.clips[index],
        &model.skeleton,
        &CompressionSettings::default(),
    )
    .expect("compress");
    println!(
        "'{}': {} bytes, max error {:.4} cm",
        clip.name(),
        clip.size_bytes(),
        report.error.max_cm
    );
    // Runtime: one sampler per clip, one cursor and pose per character.
    let sampler = marionette_core::compress::CompressedSampler::new(&clip, model.rest_local())
        .expect("the model's rest pose");
    let mut characters: Vec<_> = (0..3)
        .map(|i| {
            let pose = vec![SoaTransform::IDENTITY; sampler.group_count()];
            (i as f32 * 0.25, sampler.cursor(), pose)
        })
        .collect();
    let mut local = model.rest_local().to_vec();
    let joint = clip
        .tracks()
        .iter()
        .find(|t| t.format == TrackFormat::Segmented && t.kind == TrackKind::Rotation)
        .map_or(0, |t| t.joint as usize);
    for frame in 0..60 {
        for (time, cursor, pose) in &mut characters {
            *time = (*time + 1.0 / 60.0) % clip.duration_secs();
            sampler.sample(cursor, *time, pose);
        }
        if frame % 20 == 19 {
            let (time, _, pose) = &characters[0];
            from_soa(pose, &mut local);
            let name = &model.skeleton.names()[joint];
            println!(
                "t = {time:.3} s: '{name}' rotation {:?}",
                local[joint].rotation
            );
        }
    }
}
