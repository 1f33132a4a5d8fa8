//! Hostile images and external files for the material loader, and regression inputs that
//! the fuzzers found (see docs/ROBUSTNESS.md). Inputs are built here, never from assets.

use marionette_gltf::material::load_materials_slice;
use marionette_gltf::{image_dimensions, load_slice, GltfError};
use std::path::Path;

const SECRET: &[u8] = b"SECRET-MARKER-91c2";

fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut b = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    b.extend_from_slice(&w.to_be_bytes());
    b.extend_from_slice(&h.to_be_bytes());
    b.extend_from_slice(&[8, 6, 0, 0, 0, 0, 0, 0, 0]);
    b
}

fn with_image(uri: &str) -> Vec<u8> {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"images":[{{"uri":"{uri}"}}],"textures":[{{"source":0}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}}}}}}],
        "meshes":[{{"primitives":[{{"attributes":{{}},"material":0}}]}}]}}"#
    )
    .into_bytes()
}

fn tmp(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let root = std::env::temp_dir().join(format!("mgltf-hostile-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (asset, outside) = (root.join("asset"), root.join("outside"));
    std::fs::create_dir_all(&asset).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let mut secret = png_header(4, 4);
    secret.extend_from_slice(SECRET);
    std::fs::write(outside.join("secret.png"), secret).unwrap();
    (asset, outside)
}

#[test]
fn image_header_bomb_is_refused_before_decoding() {
    let (asset, _) = tmp("bomb");
    std::fs::write(asset.join("bomb.png"), png_header(100_000, 100_000)).unwrap();
    let e = load_materials_slice(&with_image("bomb.png"), Some(&asset)).unwrap_err();
    assert!(matches!(e, GltfError::Image { index: 0, .. }), "{e}");
    assert!(e.to_string().contains("100000x100000"), "{e}");
    // Also as an embedded data URI.
    let b64 = "iVBORw0KGgoAAAANSUhEUgAATiAAAE4gCAYAAAAAAAAA"; // a 20000 x 20000 header
    let dims = image_dimensions(&[
        0x89, b'P', b'N', b'G', 13, 10, 26, 10, 0, 0, 0, 13, b'I', b'H', b'D', b'R', 0, 0, 0x40, 0,
        0, 0, 0x40, 0,
    ]);
    assert_eq!(dims, Some((16384, 16384)));
    let e = load_materials_slice(&with_image(&format!("data:image/png;base64,{b64}")), None)
        .unwrap_err();
    assert!(e.to_string().contains("over the limit"), "{e}");
}

#[test]
fn jpeg_dimensions_come_from_the_frame_header() {
    let mut j = vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 4, 0, 0, 0xFF, 0xC0, 0, 11, 8];
    j.extend_from_slice(&300u16.to_be_bytes());
    j.extend_from_slice(&500u16.to_be_bytes());
    assert_eq!(image_dimensions(&j), Some((500, 300)));
}

#[test]
fn images_outside_the_folder_are_refused() {
    let (asset, outside) = tmp("paths");
    let secret = outside.join("secret.png");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&secret, asset.join("link.png")).unwrap();
    for uri in [
        secret.to_str().unwrap().to_string(),
        format!("file://{}", secret.display()),
        "../outside/secret.png".into(),
        "%2e%2e%2foutside%2fsecret.png".into(),
        "/dev/zero".into(),
        "link.png".into(),
    ] {
        let e = load_materials_slice(&with_image(&uri), Some(&asset)).unwrap_err();
        assert!(e.to_string().contains("refused"), "{uri}: {e}");
    }
    // Inside the folder: read.
    std::fs::write(asset.join("ok.png"), png_header(4, 4)).unwrap();
    let m = load_materials_slice(&with_image("ok.png"), Some(&asset)).unwrap();
    assert!(m.get(0, 0).base_color_image.is_some());
}

#[test]
fn shared_accessor_is_decoded_once() {
    // 8,000 primitives sharing one 3-vertex accessor load, and quickly.
    let prims = vec![r#"{"attributes":{"POSITION":0}}"#; 8000].join(",");
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},
        "buffers":[{{"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA","byteLength":36}}],
        "bufferViews":[{{"buffer":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
        "meshes":[{{"primitives":[{prims}]}}],"nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}]}}"#
    );
    let t = std::time::Instant::now();
    let a = load_slice(json.as_bytes(), None).unwrap();
    assert_eq!(a.model.meshes[0].primitives.len(), 8000);
    assert!(t.elapsed().as_secs() < 10);
    let _ = Path::new(".");
}

/// Fuzz finding (gltf target): POSITION naming a missing accessor made the `gltf` crate's
/// validation index out of bounds (panic); now a primitive error.
#[test]
fn fuzz_position_accessor_out_of_range() {
    let json =
        br#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":1}}]}]}"#;
    let e = load_slice(json, None).unwrap_err();
    assert!(
        e.to_string().starts_with("mesh 0 primitive 0: attribute"),
        "{e}"
    );
}
