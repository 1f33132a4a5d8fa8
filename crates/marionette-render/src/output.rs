//! Writing frames: looping animated GIF, one PNG per frame, or a contact sheet.

use crate::error::RenderError;
use crate::renderer::Frame;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

fn create(path: &Path) -> Result<BufWriter<File>, RenderError> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|source| RenderError::Io {
            path: path.to_path_buf(),
            source,
        })
}

/// Writes a looping animated GIF at `fps` frames per second (GIF delays are whole
/// hundredths of a second, so 30 fps plays at 33⅓). Colours are quantized per frame.
pub fn write_gif(path: &Path, frames: &[Frame], fps: f32) -> Result<(), RenderError> {
    write_gif_looping(path, frames, fps, true)
}

/// As [`write_gif`]; `looping` false writes a GIF that plays once and stays on its last
/// frame (for a clip that does not loop).
pub fn write_gif_looping(
    path: &Path,
    frames: &[Frame],
    fps: f32,
    looping: bool,
) -> Result<(), RenderError> {
    let enc = |reason: String| RenderError::Encode {
        path: path.to_path_buf(),
        reason,
    };
    let first = frames.first().ok_or_else(|| enc("no frames".into()))?;
    let (w, h) = (first.width, first.height);
    if w > u16::MAX as u32 || h > u16::MAX as u32 {
        return Err(enc(format!("{w}x{h} is larger than GIF allows")));
    }
    let file = create(path)?;
    let mut encoder =
        gif::Encoder::new(file, w as u16, h as u16, &[]).map_err(|e| enc(e.to_string()))?;
    encoder
        .set_repeat(if looping {
            gif::Repeat::Infinite
        } else {
            gif::Repeat::Finite(0)
        })
        .map_err(|e| enc(e.to_string()))?;
    let delay = (100.0 / fps.max(0.01)).round().clamp(2.0, 65_535.0) as u16;
    for f in frames {
        if (f.width, f.height) != (w, h) {
            return Err(enc("frames differ in size".into()));
        }
        let mut rgba = f.rgba.clone();
        let mut frame = gif::Frame::from_rgba_speed(w as u16, h as u16, &mut rgba, 10);
        frame.delay = delay;
        encoder
            .write_frame(&frame)
            .map_err(|e| enc(e.to_string()))?;
    }
    Ok(())
}

/// Writes one frame as an RGBA PNG.
pub fn write_png(path: &Path, frame: &Frame) -> Result<(), RenderError> {
    let file = create(path)?;
    let mut encoder = png::Encoder::new(file, frame.width, frame.height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let enc = |e: png::EncodingError| RenderError::Encode {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let mut writer = encoder.write_header().map_err(enc)?;
    writer.write_image_data(&frame.rgba).map_err(enc)?;
    writer.finish().map_err(enc)
}

/// Tiles frames left to right, top to bottom into `cols × rows` (missing cells stay black).
pub fn contact_sheet(frames: &[Frame], cols: u32, rows: u32) -> Result<Frame, RenderError> {
    let first = frames
        .first()
        .ok_or_else(|| RenderError::input("contact sheet", "no frames"))?;
    if cols == 0 || rows == 0 {
        return Err(RenderError::input(
            "contact sheet",
            format!("{cols}x{rows} has no cells"),
        ));
    }
    let (w, h) = (first.width, first.height);
    let (sw, sh) = (w * cols, h * rows);
    let mut rgba = vec![0u8; (sw * sh * 4) as usize];
    for (i, f) in frames.iter().take((cols * rows) as usize).enumerate() {
        let (cx, cy) = (i as u32 % cols, i as u32 / cols);
        for y in 0..h.min(f.height) {
            let src = (y * f.width * 4) as usize;
            let dst = (((cy * h + y) * sw + cx * w) * 4) as usize;
            let len = (w.min(f.width) * 4) as usize;
            rgba[dst..dst + len].copy_from_slice(&f.rgba[src..src + len]);
        }
    }
    Ok(Frame {
        width: sw,
        height: sh,
        rgba,
    })
}
