//! Hostile but well-formed input, written to a temp folder by each test: every file must be
//! refused with exit code 1 and one line of stderr naming what and where, quickly, and
//! traversal attempts must never show bytes of the file outside the asset folder.

mod common;
use common::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const SECRET: &str = "SECRET-MARKER-7d1f";

/// A fresh folder `asset/` for the hostile files and, beside it, `outside/secret.bin`.
struct Dirs {
    asset: PathBuf,
    outside: PathBuf,
}

fn dirs(name: &str) -> Dirs {
    let root =
        std::env::temp_dir().join(format!("marionette-hostile-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let asset = root.join("asset");
    let outside = root.join("outside");
    std::fs::create_dir_all(&asset).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    // Large enough for any byteLength below; a PNG signature so image readers would take it.
    let mut secret = b"\x89PNG\r\n\x1a\n".to_vec();
    while secret.len() < 4096 {
        secret.extend_from_slice(SECRET.as_bytes());
    }
    std::fs::write(outside.join("secret.bin"), &secret).unwrap();
    Dirs { asset, outside }
}

/// Runs `marionette args` and checks: exit 1, one stderr line containing every needle,
/// under 20 s, and no secret bytes anywhere in the output.
fn refused(args: &[&str], needles: &[&str]) {
    let start = Instant::now();
    let (code, out, err) = run(args);
    let took = start.elapsed();
    assert_eq!(
        code, 1,
        "{args:?}: exit {code}\nstdout: {out}\nstderr: {err}"
    );
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: stderr is not one line: {err}"
    );
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks '{n}': {err}");
    }
    assert!(
        !out.contains(SECRET) && !err.contains(SECRET),
        "{args:?}: secret leaked"
    );
    assert!(took < Duration::from_secs(20), "{args:?} took {took:?}");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn b64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= c.len() {
                out.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A one-triangle glTF: POSITION (accessor 0) in buffer 0 (`uri`, 36 bytes).
fn triangle(uri: &str) -> Value {
    json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": uri, "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}]
    })
}

fn triangle_data_uri() -> String {
    let mut b = Vec::new();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    format!("data:application/octet-stream;base64,{}", b64(&b))
}

fn write_json(dir: &Path, name: &str, v: &Value) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_vec(v).unwrap()).unwrap();
    p
}

#[test]
fn gltf_external_buffers_outside_the_folder_are_refused() {
    let d = dirs("gltf-paths");
    let secret = d.outside.join("secret.bin");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&secret, d.asset.join("link.bin")).unwrap();
        std::os::unix::fs::symlink("/dev/zero", d.asset.join("zero.bin")).unwrap();
        let fifo = d.asset.join("fifo.bin");
        assert!(std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
    }
    let cases: Vec<(String, &str)> = vec![
        (s(&secret).to_string(), "absolute"),
        (format!("file://{}", s(&secret)), "scheme"),
        ("../outside/secret.bin".into(), "'..'"),
        ("%2e%2e%2foutside%2fsecret.bin".into(), "'..'"),
        ("sub/%2E%2E/%2e%2e/outside/secret.bin".into(), "'..'"),
        ("/dev/zero".into(), "absolute"),
        ("/dev/urandom".into(), "absolute"),
        ("link.bin".into(), "outside the asset folder"),
        ("zero.bin".into(), "outside the asset folder"),
        ("fifo.bin".into(), "not a regular file"),
    ];
    for (uri, why) in &cases {
        let f = write_json(&d.asset, "hostile.gltf", &triangle(uri));
        refused(&["info", s(&f)], &["buffer 0", why]);
    }
    // A regular file inside the folder that is shorter than byteLength.
    std::fs::write(d.asset.join("short.bin"), [0u8; 8]).unwrap();
    let f = write_json(&d.asset, "short.gltf", &triangle("short.bin"));
    refused(
        &["info", s(&f)],
        &["buffer 0", "declares 36 bytes but the file has 8"],
    );
    // The same file, long enough: loads (only 36 bytes are read).
    std::fs::write(d.asset.join("ok.bin"), vec![0u8; 1 << 20]).unwrap();
    let f = write_json(&d.asset, "ok.gltf", &triangle("ok.bin"));
    let (code, _, err) = run(&["info", s(&f)]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn gltf_sizes_are_checked_before_allocating() {
    let d = dirs("gltf-sizes");
    // 2^28 VEC3 floats without a buffer view (one sparse value): 3 GiB of zeros.
    let sparse = |count: u64| {
        json!({"componentType": 5126, "count": count, "type": "VEC3",
               "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0],
               "sparse": {"count": 1,
                          "indices": {"bufferView": 0, "componentType": 5125},
                          "values": {"bufferView": 0}}})
    };
    let mut v = triangle(&triangle_data_uri());
    v["accessors"][0] = sparse(1 << 28);
    let f = write_json(&d.asset, "zeros.gltf", &v);
    refused(&["info", s(&f)], &["accessor 0", "over the limit"]);

    // One accessor of 100,000 vertices shared by 8,000 primitives: decoded once, but the
    // 8,000 copies would be 9.6 GB: refused.
    let mut v = triangle(&triangle_data_uri());
    v["accessors"][0] = sparse(100_000);
    let prims: Vec<Value> = (0..8000)
        .map(|_| json!({"attributes": {"POSITION": 0}}))
        .collect();
    v["meshes"][0]["primitives"] = Value::Array(prims.clone());
    let f = write_json(&d.asset, "shared.gltf", &v);
    refused(&["info", s(&f)], &["over the limit"]);

    // The same with the 3-vertex triangle: loads fast.
    let mut v = triangle(&triangle_data_uri());
    v["meshes"][0]["primitives"] = Value::Array(prims);
    let f = write_json(&d.asset, "shared_ok.gltf", &v);
    let start = Instant::now();
    let (code, _, err) = run(&["info", s(&f)]);
    assert_eq!(code, 0, "{err}");
    assert!(start.elapsed() < Duration::from_secs(20));
}

fn animated(rotation_key: [f32; 4]) -> Value {
    let mut b = Vec::new();
    for v in [0.0f32, 1.0] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for _ in 0..2 {
        for c in rotation_key {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": format!("data:application/octet-stream;base64,{}", b64(&b)), "byteLength": b.len()}],
        "bufferViews": [{"buffer": 0, "byteLength": 8}, {"buffer": 0, "byteOffset": 8, "byteLength": 32}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]},
            {"bufferView": 1, "componentType": 5126, "count": 2, "type": "VEC4"}
        ],
        "nodes": [{"name": "a"}, {"name": "b"}],
        "scenes": [{"nodes": [0, 1]}],
        "animations": [{
            "samplers": [{"input": 0, "output": 1}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]
        }]
    })
}

#[test]
fn gltf_invalid_values_are_refused() {
    let d = dirs("gltf-values");
    let f = write_json(&d.asset, "quat_key.gltf", &animated([1e38, 1e38, 0.0, 0.0]));
    refused(
        &["info", s(&f)],
        &["animation 0 channel 0", "cannot be normalized"],
    );
    let f = write_json(&d.asset, "zero_key.gltf", &animated([0.0; 4]));
    refused(&["info", s(&f)], &["animation 0 channel 0"]);

    let mut v = animated([0.0, 0.0, 0.0, 1.0]);
    v["nodes"][1]["rotation"] = json!([1e38, 1e38, 0.0, 0.0]);
    let f = write_json(&d.asset, "quat_node.gltf", &v);
    refused(&["info", s(&f)], &["node 1", "rotation"]);

    for (path, value) in [
        ("translation", json!([1e39, 0, 0])),
        ("scale", json!([1, -1e39, 1])),
    ] {
        let mut v = animated([0.0, 0.0, 0.0, 1.0]);
        v["nodes"][1][path] = value;
        let f = write_json(&d.asset, "big_node.gltf", &v);
        refused(&["info", s(&f)], &[]);
    }

    let mut v = animated([0.0, 0.0, 0.0, 1.0]);
    let ch = v["animations"][0]["channels"][0].clone();
    v["animations"][0]["channels"] = json!([ch.clone(), ch]);
    let f = write_json(&d.asset, "dup_channel.gltf", &v);
    refused(
        &["info", s(&f)],
        &["animation 0 channel 1", "node 0 rotation again"],
    );

    let mut v = animated([0.0, 0.0, 0.0, 1.0]);
    v["skins"] = json!([{"joints": [0, 1, 0]}]);
    let f = write_json(&d.asset, "dup_joint.gltf", &v);
    refused(
        &["info", s(&f)],
        &["skin 0", "joints 0 and 2 are both node 0"],
    );

    let mut v = animated([0.0, 0.0, 0.0, 1.0]);
    v["asset"]["version"] = json!("1.0");
    let f = write_json(&d.asset, "v1.gltf", &v);
    refused(&["info", s(&f)], &["asset.version", "1.0"]);
}

#[test]
fn gltf_deep_extras_load() {
    let d = dirs("gltf-extras");
    let mut deep = json!(1);
    for _ in 0..200 {
        deep = json!({ "x": [deep] });
    }
    let mut v = animated([0.0, 0.0, 0.0, 1.0]);
    v["nodes"][0]["extras"] = deep;
    let f = write_json(&d.asset, "deep.gltf", &v);
    let (code, _, err) = run(&["info", s(&f)]);
    assert_eq!(code, 0, "{err}");
    // Past the explicit limit of 10,000 levels: refused, no stack overflow.
    let text = format!(
        "{{\"asset\":{{\"version\":\"2.0\"}},\"extras\":{}1{}}}",
        "[".repeat(20_000),
        "]".repeat(20_000)
    );
    let p = d.asset.join("deeper.gltf");
    std::fs::write(&p, text).unwrap();
    refused(&["info", s(&p)], &["nested more than 10000"]);
}

const ZERO_CHANNELS: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 0\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\n";

#[test]
fn bvh_frame_counts_and_times() {
    let d = dirs("bvh");
    for frames in ["2000000000", "18446744073709551615"] {
        let p = d.asset.join("frames.bvh");
        std::fs::write(
            &p,
            format!("{ZERO_CHANNELS}Frames: {frames}\nFrame Time: 0.033\n"),
        )
        .unwrap();
        refused(&["info", s(&p)], &["line 13", "Frames declares"]);
    }
    let one = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 1 Zrotation\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\n";
    let p = d.asset.join("lying.bvh");
    std::fs::write(
        &p,
        format!("{one}Frames: 100000000\nFrame Time: 0.033\n0\n"),
    )
    .unwrap();
    refused(&["info", s(&p)], &["Frames declares 100000000"]);
    for t in ["1e-300", "0", "-1", "nan", "inf", "1e300"] {
        let p = d.asset.join("time.bvh");
        std::fs::write(&p, format!("{one}Frames: 1\nFrame Time: {t}\n0\n")).unwrap();
        refused(&["info", s(&p)], &["Frame Time"]);
    }
}

fn fnv(bytes: &[u8]) -> u32 {
    let mut h: u32 = 0x811C_9DC5;
    for &b in bytes {
        h ^= b as u32;
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

#[test]
fn mcc_sample_count_with_valid_checksums() {
    let d = dirs("mcc");
    let bvh = d.asset.join("tiny.bvh");
    let one = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 1 Zrotation\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\n";
    std::fs::write(&bvh, format!("{one}Frames: 2\nFrame Time: 0.5\n0\n0\n")).unwrap();
    let mcc = d.asset.join("tiny.mcc");
    let (code, _, err) = run(&["compress", s(&bvh), "--out", s(&mcc)]);
    assert_eq!(code, 0, "{err}");
    let mut b = std::fs::read(&mcc).unwrap();
    let at = b
        .windows(4)
        .position(|w| w == b"MRNC")
        .expect("clip buffer");
    b[at + 24..at + 28].copy_from_slice(&u32::MAX.to_le_bytes());
    let c = fnv(&b[at + 16..]);
    b[at + 12..at + 16].copy_from_slice(&c.to_le_bytes());
    let c = fnv(&b[16..]);
    b[12..16].copy_from_slice(&c.to_le_bytes());
    let p = d.asset.join("huge.mcc");
    std::fs::write(&p, &b).unwrap();
    refused(&["info", s(&p)], &["sample count", "4294967295"]);
}

#[test]
fn pc2_size_overflow_is_a_sane_message() {
    let d = dirs("pc2");
    let mut b = b"POINTCACHE2\0".to_vec();
    b.extend_from_slice(&1i32.to_le_bytes());
    b.extend_from_slice(&i32::MAX.to_le_bytes());
    b.extend_from_slice(&0f32.to_le_bytes());
    b.extend_from_slice(&1f32.to_le_bytes());
    b.extend_from_slice(&i32::MAX.to_le_bytes());
    let p = d.asset.join("wrap.pc2");
    std::fs::write(&p, &b).unwrap();
    refused(
        &["info", s(&p)],
        &["PC2", "2147483647 frames x 2147483647 vertices", "limit"],
    );
    let (_, _, err) = run(&["info", s(&p)]);
    assert!(!err.contains("18446744"), "{err}");
    // MDD, same counts.
    let mut b = i32::MAX.to_be_bytes().to_vec();
    b.extend_from_slice(&i32::MAX.to_be_bytes());
    let p = d.asset.join("wrap.mdd");
    std::fs::write(&p, &b).unwrap();
    refused(&["info", s(&p)], &["MDD"]);
}

fn sheet(image: Option<&str>, source: (u64, u64)) -> Value {
    let mut v = json!({
        "frames": {"a": {"frame": {"x": 0, "y": 0, "w": 8, "h": 8},
                          "sourceSize": {"w": source.0, "h": source.1}, "duration": 100}},
        "meta": {"size": {"w": 8, "h": 8}}
    });
    if let Some(i) = image {
        v["meta"]["image"] = json!(i);
    }
    v
}

fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut b = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    b.extend_from_slice(&w.to_be_bytes());
    b.extend_from_slice(&h.to_be_bytes());
    b.extend_from_slice(&[8, 6, 0, 0, 0, 0, 0, 0, 0]);
    b
}

#[test]
fn aseprite_sheets() {
    let d = dirs("aseprite");
    let f = write_json(&d.asset, "big.json", &sheet(None, (65536, 65536)));
    refused(
        &["info", s(&f)],
        &["source size", "65536x65536", "too large"],
    );

    let secret = d.outside.join("secret.bin");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&secret, d.asset.join("link.png")).unwrap();
        let fifo = d.asset.join("fifo.png");
        assert!(std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
    }
    for (image, why) in [
        (s(&secret), "absolute"),
        ("../outside/secret.bin", "'..'"),
        ("/dev/zero", "absolute"),
        ("file:///dev/zero", "URIs"),
        ("link.png", "outside"),
        ("fifo.png", "not a regular file"),
    ] {
        let f = write_json(&d.asset, "sheet.json", &sheet(Some(image), (8, 8)));
        refused(&["info", s(&f)], &["meta.image", why]);
    }
    // A PNG header declaring 65536 x 65536: only the header is read, and refused.
    std::fs::write(d.asset.join("bomb.png"), png_header(65536, 65536)).unwrap();
    let mut v = sheet(Some("bomb.png"), (8, 8));
    v["meta"]["size"] = json!({"w": 65536, "h": 65536});
    let f = write_json(&d.asset, "bomb.json", &v);
    refused(&["info", s(&f)], &["image 65536x65536", "too large"]);
}

/// `--asset-root DIR` widens where external files may come from: `..` out of the asset's
/// folder is refused by default, read when it stays inside the named root, and refused
/// when it leaves that root too.
#[test]
fn asset_root_widens_the_external_file_policy() {
    let d = dirs("asset-root");
    let root = d.asset.parent().unwrap().to_path_buf();
    std::fs::write(d.outside.join("tri.bin"), [0u8; 36]).unwrap();
    let f = write_json(&d.asset, "t.gltf", &triangle("../outside/tri.bin"));
    refused(&["info", s(&f)], &["buffer 0", "'..'"]);
    let (code, _, err) = run(&["info", s(&f), "--asset-root", s(&root)]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&["info", s(&f), "--asset-root", s(&d.asset)]);
    assert_eq!(code, 1, "{err}");
    let g = write_json(
        &d.asset,
        "far.gltf",
        &triangle("../../../../../../etc/hostname"),
    );
    let (code, out, err) = run(&["info", s(&g), "--asset-root", s(&root)]);
    assert_eq!(code, 1, "{out}");
    assert!(
        err.lines().count() == 1 && err.contains("buffer 0"),
        "{err}"
    );
    let (code, _, err) = run(&["info", s(&f), "--asset-root", "/no/such/folder"]);
    assert_eq!(code, 1);
    assert!(err.starts_with("error: --asset-root"), "{err}");
}
