//! `marionette bake-sprites` (impostors via the GPU renderer) and `marionette render
//! SHEET.json` (sprite playback into a GIF, CPU only).
//!
//! The bake needs a GPU adapter: without one and without `WGPU_BACKEND` set it is skipped
//! with a message; with `WGPU_BACKEND` set (CI: lavapipe) a missing adapter fails.

use marionette_render::impostor::{read_gif, read_png};
use serde_json::Value;
use std::path::{Path, PathBuf};

mod common;
use common::{assets, run};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("marionette-bake-sprites-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn cell(img: &marionette_render::Frame, r: [u32; 4]) -> Vec<u8> {
    let mut out = Vec::with_capacity((r[2] * r[3] * 4) as usize);
    for y in r[1]..r[1] + r[3] {
        let s = ((y * img.width + r[0]) * 4) as usize;
        out.extend_from_slice(&img.rgba[s..s + (r[2] * 4) as usize]);
    }
    out
}

#[test]
fn bake_fox_run_8_directions_4_frames() {
    let png = tmp("fox_run.png");
    let fox = assets().join("gltf/Fox.glb");
    let (code, _, err) = run(&[
        "bake-sprites",
        fox.to_str().unwrap(),
        "--clip",
        "Run",
        "--directions",
        "8",
        "--frames",
        "4",
        "--out",
        png.to_str().unwrap(),
        "--size",
        "48x40",
    ]);
    if code != 0 && err.contains("adapter") && std::env::var_os("WGPU_BACKEND").is_none() {
        eprintln!("skipped (no GPU adapter): {err}");
        return;
    }
    assert_eq!(code, 0, "{err}");
    let json = png.with_extension("json");
    // Through the importer: 32 frames, 8 tags, every rect inside the image.
    let a = marionette_aseprite::load(&json).unwrap_or_else(|e| panic!("{e}"));
    let sheet = &a.sheet;
    assert_eq!(sheet.frames().len(), 32);
    assert_eq!(sheet.tags().len(), 8);
    assert_eq!(sheet.image_size(), (4 * 48, 8 * 40), "4 columns x 8 rows");
    let raw: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // Per-frame duration = clip duration / 4, whole ms.
    let (c, out, e) = run(&["info", fox.to_str().unwrap(), "--json"]);
    assert_eq!(c, 0, "{e}");
    let info: Value = serde_json::from_str(&out).unwrap();
    let dur = info["clips"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "Run")
        .unwrap()["duration"]
        .as_f64()
        .unwrap();
    let want_ms = (dur * 1000.0 / 4.0).round();
    for (i, f) in sheet.frames().iter().enumerate() {
        assert!(f.rect.fits_in(sheet.image_size()), "frame {i} {:?}", f.rect);
        assert_eq!(f.rect.w, 48);
        assert_eq!(f.rect.h, 40);
        let (d, k) = (i / 4, i % 4);
        assert_eq!(f.rect.x, k as u32 * 48);
        assert_eq!(f.rect.y, d as u32 * 40);
        assert_eq!(raw["frames"][i]["duration"].as_f64().unwrap(), want_ms);
    }
    for (d, t) in sheet.tags().iter().enumerate() {
        assert_eq!(t.name, format!("dir{d}"));
        assert_eq!((t.from, t.to), (4 * d, 4 * d + 3));
        assert_eq!(t.direction.as_str(), "forward");
    }
    let meta = &raw["meta"]["impostor"];
    assert_eq!(meta["directions"], 8);
    assert!(meta["units_per_px"].as_f64().unwrap() > 0.0);
    // The PNG: the documented size; every cell shows something; directions differ.
    let img = read_png(&png).unwrap();
    assert_eq!((img.width, img.height), (192, 320));
    let cells: Vec<Vec<u8>> = sheet
        .frames()
        .iter()
        .map(|f| cell(&img, f.rect.to_array()))
        .collect();
    for (i, c) in cells.iter().enumerate() {
        let opaque = c.chunks_exact(4).filter(|p| p[3] > 0).count();
        let total = c.len() / 4;
        assert!(
            opaque * 100 > total && opaque < total,
            "frame {i}: {opaque} of {total} pixels covered"
        );
    }
    for k in 0..4 {
        for d in 0..8 {
            for e in d + 1..8 {
                assert_ne!(
                    cells[d * 4 + k],
                    cells[e * 4 + k],
                    "frame {k}: directions {d} and {e} are identical"
                );
            }
        }
        // Time moves too.
        assert_ne!(
            cells[k],
            cells[(k + 1) % 4],
            "frames {k} and {} of dir0",
            (k + 1) % 4
        );
    }
    // The baked sheet plays back through `render SHEET.json`.
    let gif = tmp("fox_dir2.gif");
    let (code, _, err) = run(&[
        "render",
        json.to_str().unwrap(),
        "--tag",
        "dir2",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let g = read_gif(&gif).unwrap();
    assert_eq!(g.frames.len(), 4);
    assert_eq!((g.frames[0].width, g.frames[0].height), (48, 40));
}

fn sprites(name: &str) -> PathBuf {
    assets().join("sprites").join(name)
}

/// Expected (frame index, delay in 1/100 s) of a tag, read from the JSON independently.
fn expected(json: &Path, tag: &str) -> Vec<(usize, u16)> {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    let frames = v["frames"].as_array().unwrap();
    let t = v["meta"]["frameTags"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == tag)
        .unwrap();
    let (from, to) = (
        t["from"].as_u64().unwrap() as usize,
        t["to"].as_u64().unwrap() as usize,
    );
    let seq: Vec<usize> = match t["direction"].as_str().unwrap() {
        "forward" => (from..=to).collect(),
        "reverse" => (from..=to).rev().collect(),
        "pingpong" => (from..=to).chain((from + 1..to).rev()).collect(),
        d => panic!("direction {d}"),
    };
    seq.into_iter()
        .map(|i| {
            let ms = frames[i]["duration"].as_f64().unwrap();
            (i, (ms / 10.0).round() as u16)
        })
        .collect()
}

#[test]
fn render_sheet_pingpong_tag_to_gif() {
    let json = sprites("countAndColours.json");
    let gif = tmp("cc_pingpong.gif");
    let (code, _, err) = run(&[
        "render",
        json.to_str().unwrap(),
        "--tag",
        "PingPong",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let want = expected(&json, "PingPong");
    assert_eq!(want.len(), 6, "15 16 17 18 17 16");
    let g = read_gif(&gif).unwrap();
    assert_eq!(g.frames.len(), 6);
    assert_eq!(
        g.delays_cs,
        want.iter().map(|w| w.1).collect::<Vec<_>>(),
        "per-frame delays"
    );
    assert_eq!(g.repeat, None, "loops forever by default");
    // Each GIF frame shows its atlas cell (colours quantized: compare loosely).
    let atlas = read_png(&sprites("countAndColours.png")).unwrap();
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for (gf, &(index, _)) in g.frames.iter().zip(&want) {
        let r = &v["frames"][index]["frame"];
        let rect = ["x", "y", "w", "h"].map(|k| r[k].as_u64().unwrap() as u32);
        assert_eq!((gf.width, gf.height), (rect[2], rect[3]));
        let src = cell(&atlas, rect);
        let diff: u64 = src
            .chunks_exact(4)
            .zip(gf.rgba.chunks_exact(4))
            .filter(|(a, _)| a[3] == 255)
            .map(|(a, b)| (0..3).map(|c| u64::from(a[c].abs_diff(b[c]))).sum::<u64>())
            .sum();
        let mean = diff as f64 / (src.len() / 4) as f64;
        assert!(mean < 24.0, "frame {index}: mean colour error {mean}");
    }
    // Distinct frames differ in the GIF too.
    assert_ne!(g.frames[0].rgba, g.frames[1].rgba);
    assert_eq!(
        g.frames[1].rgba, g.frames[5].rgba,
        "16 again on the way back"
    );
}

#[test]
fn render_sheet_options_and_errors() {
    let json = sprites("countAndColours.json");
    let gif = tmp("cc_once.gif");
    let (code, _, err) = run(&[
        "render",
        json.to_str().unwrap(),
        "--tag",
        "PingPong",
        "--loop",
        "once",
        "--rate",
        "2",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let g = read_gif(&gif).unwrap();
    assert_eq!(g.repeat, Some(0));
    let want: Vec<u16> = expected(&json, "PingPong")
        .iter()
        .map(|w| w.1 / 2)
        .collect();
    assert_eq!(g.delays_cs, want);
    let (code, _, err) = run(&[
        "render",
        json.to_str().unwrap(),
        "--tag",
        "Nope",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("no tag 'Nope'"), "{err}");
    let (code, _, err) = run(&[
        "render",
        json.to_str().unwrap(),
        "--out",
        tmp("x.png").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("OUT.gif"), "{err}");
    let fox = assets().join("gltf/Fox.glb");
    let (code, _, err) = run(&[
        "render",
        fox.to_str().unwrap(),
        "--tag",
        "Run",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("--tag applies to sprite sheets"), "{err}");
    let (code, _, err) = run(&[
        "bake-sprites",
        fox.to_str().unwrap(),
        "--clip",
        "Nope",
        "--out",
        tmp("y.png").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("no clip 'Nope'"), "{err}");
}
