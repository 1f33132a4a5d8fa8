//! Plays a glTF clip on the CPU: sample → local pose → model pose → skin, frame by frame.
//!
//! ```sh
//! cargo run --release -p marionette-gltf --example play_clip -- assets/gltf/Fox.glb Run
//! ```
//! Prints, per frame at 30 Hz, the clip time, the root joint's world position and the lowest
//! skinned vertex (where the feet touch the ground).

use marionette_core::model::DeformScratch;
use marionette_core::SamplingContext;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "assets/gltf/Fox.glb".into());
    let clip_name = args.next().unwrap_or_else(|| "0".into());
    let asset = marionette_gltf::load(&path)?;
    let model = &asset.model;
    let clip = model
        .find_clip(&clip_name)
        .ok_or_else(|| format!("no clip '{clip_name}' in {path}"))?;
    let duration = model.clips[clip].duration;
    println!(
        "{path}: clip '{}', {duration:.3} s, {} joints",
        model.clips[clip].name,
        model.skeleton.joint_count()
    );
    if let Some(timing) = model.clips[clip].frame_timing() {
        println!(
            "keys at {} Hz: {} frames, {} samples{}",
            timing.frame_rate_hz,
            timing.frame_count(),
            timing.sample_count(),
            if timing.looping {
                " (loops: last sample repeats the first)"
            } else {
                ""
            }
        );
    }
    // Everything the loop needs is allocated once, here.
    let mut buffers = model.pose_buffers();
    let mut context = SamplingContext::new(&model.clips[clip]);
    let mut scratch = DeformScratch::default();
    let mut positions = Vec::new();
    let frames = (duration * 30.0).ceil() as usize;
    for frame in 0..=frames {
        let t = (frame as f32 / 30.0).min(duration);
        model.evaluate_clip(clip, &mut context, t, &mut buffers)?;
        let root = buffers.model[0].w_axis;
        let mut lowest = f32::INFINITY;
        for i in 0..model.instances.len() {
            for p in 0..model.meshes[model.instances[i].mesh].primitives.len() {
                model.deform_primitive(i, p, &buffers, &mut scratch, &mut positions, None)?;
                lowest = positions.iter().fold(lowest, |m, v| m.min(v.y));
            }
        }
        println!(
            "t = {t:6.3} s  root ({:8.3}, {:8.3}, {:8.3})  lowest vertex y = {lowest:8.3}",
            root.x, root.y, root.z
        );
    }
    Ok(())
}
