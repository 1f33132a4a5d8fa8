//! A character in a game loop: Fox walks, cross-fades to a run in step, reports footsteps
//! and root motion, and hands its skinning palette to a renderer every frame.
//!
//! `cargo run --release -p marionette-gltf --example animator`
use std::sync::Arc;

use marionette_core::animator::{affine_rows_bytes, AffineRows, Animator, Play, Rig, SyncMode};
use marionette_core::{ClipEvent, RootMotionSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/gltf/Fox.glb");
    let model = Arc::new(marionette_gltf::load(path)?.model);
    let mut rig = Rig::new(model.clone())?;
    let (walk, run) = (rig.find("Walk")?, rig.find("Run")?);
    let step = |t| ClipEvent {
        name: "footstep".into(),
        time_secs: t,
    };
    rig.set_events(walk.0 as usize, vec![step(0.1), step(0.45)])?;
    rig.set_events(run.0 as usize, vec![step(0.2), step(0.75)])?;
    let hips = model.skeleton.find_by_name("b_Hip_01").ok_or("no hips")?;
    rig.set_root_motion(RootMotionSettings::new(hips))?;
    let mut fox = Animator::with_base_layer(Arc::new(rig))?;
    fox.play(0, walk, &Play::repeat(1.0))?;
    let mut rows = vec![AffineRows::default(); model.skins[0].joints.len()];
    for frame in 0..180 {
        if frame == 60 {
            fox.cross_fade(0, run, 0.5, SyncMode::Phase)?;
        }
        fox.update(1.0 / 60.0); // no Result, no allocation
        for e in fox.events() {
            println!(
                "{:.3} s: {} ({})",
                e.time_secs,
                fox.event_name(e),
                rig_clip(&fox, e.clip)
            );
        }
        fox.palette_rows(0, &mut rows);
        upload_to_gpu(affine_rows_bytes(&rows));
    }
    let moved = fox.root_motion_total();
    println!(
        "root motion after 3 s: {:?}, heading {:?}",
        moved.translation, moved.rotation
    );
    Ok(())
}

fn rig_clip(a: &Animator, clip: u32) -> &str {
    a.rig().motion_name(marionette_core::MotionId(clip))
}

/// Stands in for `queue.write_buffer(&palette_buffer, 0, bytes)`.
fn upload_to_gpu(bytes: &[u8]) {
    assert_eq!(bytes.len() % 48, 0);
}
