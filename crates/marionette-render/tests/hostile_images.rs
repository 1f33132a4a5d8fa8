//! Image bombs: a few bytes declaring gigapixels are refused before anything is decoded.

use marionette_render::impostor::{read_gif, read_png};
use std::path::PathBuf;

fn temp(name: &str, bytes: &[u8]) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("marionette-hostile-images-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// CRC-32 (ISO-HDLC), as PNG chunks need it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut out = (data.len() as u32).to_be_bytes().to_vec();
    let mut body = kind.to_vec();
    body.extend_from_slice(data);
    out.extend_from_slice(&body);
    out.extend_from_slice(&crc32(&body).to_be_bytes());
    out
}

/// A PNG whose IHDR declares `w × h` RGBA8, with an empty image stream.
fn png_bomb(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 6, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &ihdr));
    // A zlib stream of a few bytes; a real bomb would inflate to the declared size.
    png.extend(chunk(
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    ));
    png.extend(chunk(b"IEND", &[]));
    png
}

#[test]
fn png_headers_over_the_limits_are_refused() {
    for (w, h) in [(100_000, 100_000), (16_385, 1), (16_384, 16_384)] {
        let path = temp(&format!("bomb_{w}x{h}.png"), &png_bomb(w, h));
        let err = read_png(&path)
            .expect_err("a bomb must be refused")
            .to_string();
        assert!(err.contains("bomb_"), "names the file: {err}");
        assert!(!err.contains('\n'), "one line: {err}");
    }
    // Within the limits, the same construction is read (as a truncated image it fails to
    // decode, but only after the size check let it through).
    let small = temp("small.png", &png_bomb(2, 2));
    let err = read_png(&small)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(!err.contains("limit"), "{err}");
}

#[test]
fn gif_screens_over_the_limits_are_refused() {
    let mut gif = b"GIF89a".to_vec();
    gif.extend_from_slice(&65_535u16.to_le_bytes());
    gif.extend_from_slice(&65_535u16.to_le_bytes());
    // No global colour table; one 1×1 frame with a local 2-colour table, then the trailer.
    gif.extend_from_slice(&[0, 0, 0]);
    gif.extend_from_slice(&[0x2C, 0, 0, 0, 0, 1, 0, 1, 0, 0x80, 0, 0, 0, 255, 255, 255]);
    gif.extend_from_slice(&[2, 2, 0x44, 0x01, 0, 0x3B]);
    let path = temp("bomb.gif", &gif);
    let err = read_gif(&path).expect_err("refused").to_string();
    assert!(err.contains("65535x65535"), "{err}");
}
