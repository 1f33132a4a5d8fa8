//! A crowd of baked Fox impostors around a moving camera, composited on the CPU.
//!
//! ```sh
//! WGPU_BACKEND=vulkan cargo run --release -p marionette-cli -- bake-sprites \
//!     assets/gltf/Fox.glb --clip Run --directions 8 --frames 8 --size 64x64 \
//!     --out docs/images/fox_impostors.png
//! cargo run --release -p marionette-cli --example impostor_crowd -- \
//!     docs/images/fox_impostors.json docs/images/impostor_crowd.gif [STILL.png]
//! ```
//!
//! 50 sprites stand on three rings around the camera, each facing a random direction with
//! its own phase of the run cycle. Per sprite and output frame: the view direction
//! (`marionette_core::sprite::view_direction` of the sprite's facing and the camera) picks
//! the sheet's tag `dir<d>`, the tag's clip gives the cel at that time, and a cylindrical
//! billboard (`cylindrical_billboard`, stood on the ground with the sheet's
//! `meta.impostor.pivot_px`, sized with `units_per_px`) is rasterized with
//! perspective-correct texture lookup and alpha blending, far to near. The camera walks a
//! small circle while turning a full turn, so every sprite is seen from changing angles.

use glam::{Vec2, Vec3};
use marionette_core::sprite::{cylindrical_billboard, view_direction, SpriteClip};
use marionette_core::LoopMode;
use marionette_render::impostor::{read_png, write_gif_delays};
use marionette_render::Frame;
use serde_json::Value;
use std::path::PathBuf;

const W: u32 = 320;
const H: u32 = 180;
const FRAMES: usize = 48;
const DELAY_CS: u16 = 8;
const SPRITES: usize = 50;
const FOV_Y_DEG: f32 = 55.0;

/// A small deterministic generator (xorshift64*), so the GIF is the same every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32) / (1u64 << 24) as f32
    }
}

struct Sprite {
    pos: Vec3,
    facing: Vec3,
    phase: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let json = PathBuf::from(
        args.next()
            .unwrap_or_else(|| "docs/images/fox_impostors.json".into()),
    );
    let out = PathBuf::from(
        args.next()
            .unwrap_or_else(|| "docs/images/impostor_crowd.gif".into()),
    );
    // Optional: a PNG of one output frame (for a quick look without a GIF viewer).
    let still = args.next().map(PathBuf::from);
    let a = marionette_aseprite::load(&json)?;
    let sheet = &a.sheet;
    let atlas = read_png(a.image_path.as_deref().ok_or("the sheet has no image")?)?;
    let raw: Value = serde_json::from_str(&std::fs::read_to_string(&json)?)?;
    let meta = &raw["meta"]["impostor"];
    let directions = meta["directions"]
        .as_u64()
        .ok_or("meta.impostor.directions missing: bake the sheet with `marionette bake-sprites`")?
        as u32;
    let upp = meta["units_per_px"].as_f64().ok_or("no units_per_px")? as f32;
    let pivot_px = Vec2::new(
        meta["pivot_px"][0].as_f64().unwrap_or(0.0) as f32,
        meta["pivot_px"][1].as_f64().unwrap_or(0.0) as f32,
    );
    let clips: Vec<SpriteClip> = (0..directions)
        .map(|d| sheet.clip(Some(&format!("dir{d}"))))
        .collect::<Result<_, _>>()?;
    let cell = sheet.frames()[0].rect;
    let size = Vec2::new(cell.w as f32, cell.h as f32) * upp;
    // Pivot in [0,1]², y up from the bottom of the cell.
    let pivot = Vec2::new(pivot_px.x / cell.w as f32, 1.0 - pivot_px.y / cell.h as f32);
    // World unit: the cell's height. Rings at 2.5, 4 and 6 cell heights.
    let unit = size.y;
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut sprites = Vec::with_capacity(SPRITES);
    for (ring, count, radius) in [(0, 12, 2.2f32), (1, 17, 3.6), (2, 21, 5.4)] {
        for i in 0..count {
            let a = std::f32::consts::TAU * (i as f32 + 0.5 * ring as f32) / count as f32
                + (rng.next() - 0.5) * 0.2;
            let r = (radius + (rng.next() - 0.5) * 0.6) * unit;
            let f = rng.next() * std::f32::consts::TAU;
            sprites.push(Sprite {
                pos: Vec3::new(a.sin() * r, 0.0, a.cos() * r),
                facing: Vec3::new(f.sin(), 0.0, f.cos()),
                phase: f64::from(rng.next()),
            });
        }
    }
    let eye_height = 0.45 * unit;
    let focal = (H as f32 * 0.5) / (FOV_Y_DEG.to_radians() * 0.5).tan();
    let seconds = FRAMES as f64 * f64::from(DELAY_CS) / 100.0;
    let mut frames = Vec::with_capacity(FRAMES);
    for fi in 0..FRAMES {
        let t = fi as f64 * f64::from(DELAY_CS) / 100.0;
        let turn = (t / seconds) as f32 * std::f32::consts::TAU;
        // Walk a small circle while looking around a full turn.
        let eye = Vec3::new(turn.cos() * 0.6 * unit, eye_height, turn.sin() * 0.6 * unit);
        let yaw = -turn;
        let forward = Vec3::new(yaw.sin(), -0.08, -yaw.cos()).normalize();
        let right = forward.cross(Vec3::Y).normalize();
        let up = right.cross(forward);
        let mut img = background(eye, forward, right, up, focal, unit);
        let mut order: Vec<(f32, usize)> = sprites
            .iter()
            .enumerate()
            .map(|(i, s)| ((s.pos - eye).dot(forward), i))
            .filter(|(z, _)| *z > 0.05 * unit)
            .collect();
        order.sort_by(|a, b| b.0.total_cmp(&a.0));
        for &(_, i) in &order {
            let s = &sprites[i];
            let d = view_direction(s.pos, s.facing, eye, Vec3::Y, directions)?;
            let clip = &clips[d as usize];
            let pb = clip.playback(-s.phase * clip.duration_secs(), 1.0, LoopMode::Repeat, None)?;
            let rect = clip.sample(&pb, t)?.rect;
            let quad = cylindrical_billboard(s.pos, eye, Vec3::Y, size, pivot);
            let project = |p: Vec3| {
                let v = p - eye;
                let z = v.dot(forward);
                Vec3::new(
                    W as f32 * 0.5 + focal * v.dot(right) / z,
                    H as f32 * 0.5 - focal * v.dot(up) / z,
                    z,
                )
            };
            let q = quad.map(project);
            if q.iter().any(|p| p.z <= 0.01 * unit) {
                continue;
            }
            // BL, BR, TR, TL → cell (u right, v down).
            let uv = [
                Vec2::new(0.0, 1.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(0.0, 0.0),
            ];
            for tri in [[0, 1, 2], [0, 2, 3]] {
                draw_triangle(
                    &mut img,
                    tri.map(|k| q[k]),
                    tri.map(|k| uv[k]),
                    &atlas,
                    rect.to_array(),
                );
            }
        }
        frames.push(img);
    }
    write_gif_delays(&out, &frames, &[DELAY_CS; FRAMES], true)?;
    if let Some(still) = &still {
        marionette_render::write_png(still, &frames[FRAMES / 3])?;
    }
    println!(
        "wrote {} ({} frames, {W}x{H}, {} sprites, {} directions, {} bytes)",
        out.display(),
        FRAMES,
        SPRITES,
        directions,
        std::fs::metadata(&out)?.len()
    );
    Ok(())
}

/// Sky above the horizon, a ground grid below (ray–plane intersection per pixel).
fn background(eye: Vec3, forward: Vec3, right: Vec3, up: Vec3, focal: f32, unit: f32) -> Frame {
    let mut rgba = Vec::with_capacity((W * H * 4) as usize);
    for y in 0..H {
        for x in 0..W {
            let dir = forward * focal + right * (x as f32 + 0.5 - W as f32 * 0.5)
                - up * (y as f32 + 0.5 - H as f32 * 0.5);
            let c = if dir.y >= 0.0 {
                let k = (dir.y / dir.length()).min(1.0);
                [
                    (150.0 - 90.0 * k) as u8,
                    (185.0 - 70.0 * k) as u8,
                    (225.0 - 30.0 * k) as u8,
                ]
            } else {
                let s = -eye.y / dir.y;
                let p = eye + dir * s;
                let cell = ((p.x / unit).floor() as i64 + (p.z / unit).floor() as i64) & 1;
                let fade = (s * dir.length() / (12.0 * unit)).min(1.0);
                let base = if cell == 0 { 96.0 } else { 84.0 };
                let g = base + (110.0 - base) * fade;
                [(g * 0.75) as u8, g as u8, (g * 0.55) as u8]
            };
            rgba.extend_from_slice(&[c[0], c[1], c[2], 255]);
        }
    }
    Frame {
        width: W,
        height: H,
        rgba,
    }
}

/// Rasterizes one textured triangle: screen `p` (x, y, depth z), cell `uv` in [0,1]²,
/// perspective-correct, nearest texel of `rect` in `atlas`, straight-alpha blending.
fn draw_triangle(img: &mut Frame, p: [Vec3; 3], uv: [Vec2; 3], atlas: &Frame, rect: [u32; 4]) {
    let area = (p[1].x - p[0].x) * (p[2].y - p[0].y) - (p[2].x - p[0].x) * (p[1].y - p[0].y);
    if area.abs() < 1e-6 {
        return;
    }
    let min_x = p
        .iter()
        .map(|v| v.x)
        .fold(f32::INFINITY, f32::min)
        .floor()
        .max(0.0) as u32;
    let max_x = p
        .iter()
        .map(|v| v.x)
        .fold(f32::NEG_INFINITY, f32::max)
        .ceil()
        .min(W as f32) as u32;
    let min_y = p
        .iter()
        .map(|v| v.y)
        .fold(f32::INFINITY, f32::min)
        .floor()
        .max(0.0) as u32;
    let max_y = p
        .iter()
        .map(|v| v.y)
        .fold(f32::NEG_INFINITY, f32::max)
        .ceil()
        .min(H as f32) as u32;
    let inv_z = p.map(|v| 1.0 / v.z);
    for y in min_y..max_y {
        for x in min_x..max_x {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let edge = |a: Vec3, b: Vec3| (b.x - a.x) * (py - a.y) - (px - a.x) * (b.y - a.y);
            let w0 = edge(p[1], p[2]) / area;
            let w1 = edge(p[2], p[0]) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let iz = w0 * inv_z[0] + w1 * inv_z[1] + w2 * inv_z[2];
            let t = (uv[0] * w0 * inv_z[0] + uv[1] * w1 * inv_z[1] + uv[2] * w2 * inv_z[2]) / iz;
            let tx = rect[0] + ((t.x * rect[2] as f32) as u32).min(rect[2] - 1);
            let ty = rect[1] + ((t.y * rect[3] as f32) as u32).min(rect[3] - 1);
            let s = ((ty * atlas.width + tx) * 4) as usize;
            let a = f32::from(atlas.rgba[s + 3]) / 255.0;
            if a <= 0.0 {
                continue;
            }
            let d = ((y * W + x) * 4) as usize;
            for c in 0..3 {
                let v = f32::from(atlas.rgba[s + c]) * a + f32::from(img.rgba[d + c]) * (1.0 - a);
                img.rgba[d + c] = v.round() as u8;
            }
        }
    }
}
