//! Renders the demo GIFs of docs/RENDERING.md into `docs/images/` (or the folder given as
//! the first argument): the generated torus morphing into a cylinder, the Fox running,
//! RobotExpressive dancing with its facial morph targets driven on top of the clip, and
//! BoxAnimated's rigid hierarchy.
//!
//! `WGPU_BACKEND=vulkan cargo run --release -p marionette-render --example demos`

use marionette_core::Model;
use marionette_render::{
    contact_sheet, render_clip, shapes, write_gif, write_png, FrameOptions, Gpu,
};
use std::path::{Path, PathBuf};

const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/gltf");
const FPS: f32 = 15.0;

fn times(seconds: f32) -> Vec<f32> {
    let n = (seconds * FPS).round().max(1.0) as usize;
    (0..n).map(|i| i as f32 / FPS).collect()
}

fn clip_index(model: &Model, name: &str) -> usize {
    model.find_clip(name).unwrap_or(0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out: PathBuf = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/images"));
    std::fs::create_dir_all(&out)?;
    let gpu = Gpu::new()?;
    eprintln!("adapter: {}", gpu.describe());
    let options = FrameOptions {
        width: 320,
        height: 240,
        ..Default::default()
    };
    let stills = std::cell::RefCell::new(Vec::new());
    let save = |name: &str,
                frames: &[marionette_render::Frame]|
     -> Result<(), Box<dyn std::error::Error>> {
        stills.borrow_mut().push(frames[frames.len() / 2].clone());
        let path = out.join(name);
        write_gif(&path, frames, FPS)?;
        eprintln!(
            "wrote {} ({} frames, {} KiB)",
            path.display(),
            frames.len(),
            std::fs::metadata(&path)?.len() / 1024
        );
        Ok(())
    };

    // 1. Torus → cylinder: a morph target with the same vertex count, spinning.
    let torus = shapes::torus_morph_model(64, 32);
    let (frames, _) = render_clip(
        &gpu,
        &torus,
        None,
        Some(0),
        &times(4.0),
        &FrameOptions {
            pitch_deg: 25.0,
            ..options
        },
        |_, _, _| {},
        |_| {},
    )?;
    save("torus_morph.gif", &frames)?;

    // 2. Fox running (textured; normals computed, the file has none).
    let fox_path = format!("{ASSETS}/Fox.glb");
    let fox = marionette_gltf::load(&fox_path)?;
    let fox_mat = marionette_gltf::load_materials(&fox_path)?;
    let run = clip_index(&fox.model, "Run");
    let d = fox.model.clips[run].duration;
    let (frames, _) = render_clip(
        &gpu,
        &fox.model,
        Some(&fox_mat),
        Some(run),
        &times(d),
        &FrameOptions {
            yaw_deg: 60.0,
            skeleton: true,
            ..options
        },
        |_, _, _| {},
        |_| {},
    )?;
    save("fox_run.gif", &frames)?;

    // 3. RobotExpressive: skeletal clip, facial morph targets driven on top.
    let robot_path = format!("{ASSETS}/RobotExpressive.glb");
    let robot = marionette_gltf::load(&robot_path)?;
    let robot_mat = marionette_gltf::load_materials(&robot_path)?;
    let wave = clip_index(&robot.model, "Wave");
    let d = robot.model.clips[wave].duration;
    let slots = robot.model.morph_slots.clone();
    let (frames, _) = render_clip(
        &gpu,
        &robot.model,
        Some(&robot_mat),
        Some(wave),
        &times(d),
        &FrameOptions {
            yaw_deg: 20.0,
            pitch_deg: 5.0,
            ..options
        },
        |_, t, pose| {
            // Each face target pulses at its own phase: surprise, smile, anger in turn.
            for s in &slots {
                for k in 0..s.count as usize {
                    let phase = t * 2.0 + k as f32 * 2.1;
                    pose.weights[s.offset as usize + k] = (0.5 + 0.5 * phase.sin()).powi(2);
                }
            }
        },
        |_| {},
    )?;
    save("robot_face.gif", &frames)?;

    // 4. BoxAnimated: a rigid hierarchy (no skin), node transforms only.
    let box_path = format!("{ASSETS}/BoxAnimated.glb");
    let boxes = marionette_gltf::load(&box_path)?;
    let box_mat = marionette_gltf::load_materials(&box_path)?;
    let d = boxes.model.clips[0].duration;
    let (frames, _) = render_clip(
        &gpu,
        &boxes.model,
        Some(&box_mat),
        Some(0),
        &times(d),
        &FrameOptions {
            pitch_deg: 25.0,
            ..options
        },
        |_, _, _| {},
        |_| {},
    )?;
    save("box_animated.gif", &frames)?;
    let path = out.join("demo_stills.png");
    write_png(&path, &contact_sheet(&stills.borrow(), 2, 2)?)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
