//! Writing frames: looping animated GIF, one PNG per frame, or a contact sheet.

use crate::error::RenderError;
use crate::renderer::Frame;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The temporary file beside `path` that [`write_atomically`] writes first.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Writes `path` atomically: `write` fills a temporary file in the same folder, which is
/// renamed to `path` only when `write` succeeds (on failure it is removed, and `path` is
/// left as it was). `io` turns the rename's error into `E`.
pub fn write_atomically<E>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
    io: impl FnOnce(std::io::Error) -> E,
) -> Result<(), E> {
    let temp = temp_path(path);
    let result = write(&temp).and_then(|()| std::fs::rename(&temp, path).map_err(io));
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    result
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> RenderError + '_ {
    move |source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Creates `temp` (standing in for `path` in errors).
fn create(temp: &Path, path: &Path) -> Result<BufWriter<File>, RenderError> {
    File::create(temp)
        .map(BufWriter::new)
        .map_err(io_error(path))
}

/// Flushes and closes a finished output, reporting write errors.
fn close(writer: BufWriter<File>, path: &Path) -> Result<(), RenderError> {
    let file = writer
        .into_inner()
        .map_err(|e| io_error(path)(e.into_error()))?;
    file.sync_all().map_err(io_error(path))
}

/// GIF delays in hundredths of a second for frames shown for `secs` each: the cumulative
/// boundaries are rounded, so the rounding error is carried forward and the delays add up
/// to the total time within 5 ms. A delay is at least 2 (viewers play shorter delays
/// slowly); the frames after such a frame give the time back.
#[must_use]
pub fn gif_delays(secs: impl IntoIterator<Item = f64>) -> Vec<u16> {
    let mut t = 0.0f64;
    let mut shown = 0i64;
    secs.into_iter()
        .map(|s| {
            t += s;
            let end = (t * 100.0).round() as i64;
            let d = (end - shown).clamp(2, i64::from(u16::MAX));
            shown += d;
            d as u16
        })
        .collect()
}

/// An animated GIF written frame by frame (to a temporary file that [`GifWriter::finish`]
/// renames into place; dropped unfinished, it leaves nothing behind).
pub struct GifWriter {
    path: PathBuf,
    temp: PathBuf,
    size: (u32, u32),
    dispose: gif::DisposalMethod,
    encoder: Option<gif::Encoder<BufWriter<File>>>,
}

impl GifWriter {
    /// Starts a `width × height` GIF at `path`; `looping` false plays it once and stays on
    /// the last frame.
    pub fn create(
        path: &Path,
        width: u32,
        height: u32,
        looping: bool,
    ) -> Result<GifWriter, RenderError> {
        let enc = |reason: String| RenderError::Encode {
            path: path.to_path_buf(),
            reason,
        };
        if width == 0 || height == 0 || width > u32::from(u16::MAX) || height > u32::from(u16::MAX)
        {
            return Err(enc(format!("{width}x{height} is not a size GIF allows")));
        }
        let temp = temp_path(path);
        let mut writer = GifWriter {
            path: path.to_path_buf(),
            temp: temp.clone(),
            size: (width, height),
            dispose: gif::DisposalMethod::Any,
            encoder: None,
        };
        let file = create(&temp, path)?;
        let mut encoder = gif::Encoder::new(file, width as u16, height as u16, &[])
            .map_err(|e| enc(e.to_string()))?;
        encoder
            .set_repeat(if looping {
                gif::Repeat::Infinite
            } else {
                gif::Repeat::Finite(0)
            })
            .map_err(|e| enc(e.to_string()))?;
        writer.encoder = Some(encoder);
        Ok(writer)
    }

    /// Each frame replaces the previous one, so transparent pixels do not show it
    /// (sprites with alpha).
    #[must_use]
    pub fn replacing_frames(mut self) -> GifWriter {
        self.dispose = gif::DisposalMethod::Background;
        self
    }

    fn encode_error(&self, reason: String) -> RenderError {
        RenderError::Encode {
            path: self.path.clone(),
            reason,
        }
    }

    /// Appends `frame` (quantized in place, no copy), shown for `delay_cs` hundredths of a
    /// second.
    pub fn push(&mut self, mut frame: Frame, delay_cs: u16) -> Result<(), RenderError> {
        if (frame.width, frame.height) != self.size {
            return Err(self.encode_error(format!(
                "frame of {}x{} in a {}x{} GIF",
                frame.width, frame.height, self.size.0, self.size.1
            )));
        }
        let (w, h) = (self.size.0 as u16, self.size.1 as u16);
        let mut f = gif::Frame::from_rgba_speed(w, h, &mut frame.rgba, 10);
        f.delay = delay_cs;
        f.dispose = self.dispose;
        let result = match self.encoder.as_mut() {
            Some(e) => e.write_frame(&f).map_err(|e| e.to_string()),
            None => Err("the GIF is already finished".into()),
        };
        result.map_err(|reason| self.encode_error(reason))
    }

    /// Writes the trailer, flushes, checks for write errors and renames the file into place.
    pub fn finish(mut self) -> Result<(), RenderError> {
        let encoder = self
            .encoder
            .take()
            .ok_or_else(|| self.encode_error("the GIF is already finished".into()))?;
        let writer = encoder.into_inner().map_err(io_error(&self.path))?;
        close(writer, &self.path)?;
        std::fs::rename(&self.temp, &self.path).map_err(io_error(&self.path))
    }
}

impl Drop for GifWriter {
    fn drop(&mut self) {
        // Unfinished (an error on the way): leave nothing behind. After `finish` the
        // temporary file has been renamed and this finds nothing.
        drop(self.encoder.take());
        let _ = std::fs::remove_file(&self.temp);
    }
}

/// Writes a looping animated GIF at `fps` frames per second (delays from [`gif_delays`]).
/// Colours are quantized per frame.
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
    let step = 1.0 / f64::from(fps.max(0.01));
    let delays = gif_delays(frames.iter().map(|_| step));
    write_gif_frames(path, frames.iter().cloned(), &delays, looping)
}

/// Writes `frames` with per-frame `delays` (hundredths of a second) atomically.
pub fn write_gif_frames(
    path: &Path,
    frames: impl IntoIterator<Item = Frame>,
    delays: &[u16],
    looping: bool,
) -> Result<(), RenderError> {
    let mut frames = frames.into_iter().peekable();
    let first = frames.peek().ok_or_else(|| RenderError::Encode {
        path: path.to_path_buf(),
        reason: "no frames".into(),
    })?;
    let mut gif = GifWriter::create(path, first.width, first.height, looping)?;
    for (i, f) in frames.enumerate() {
        gif.push(f, delays.get(i).copied().unwrap_or(10))?;
    }
    gif.finish()
}

/// Writes one frame as an RGBA PNG, atomically.
pub fn write_png(path: &Path, frame: &Frame) -> Result<(), RenderError> {
    write_atomically(
        path,
        |temp| {
            let mut file = create(temp, path)?;
            let mut encoder = png::Encoder::new(&mut file, frame.width, frame.height);
            encoder.set_color(png::ColorType::Rgba);
            encoder.set_depth(png::BitDepth::Eight);
            let enc = |e: png::EncodingError| RenderError::Encode {
                path: path.to_path_buf(),
                reason: e.to_string(),
            };
            let mut writer = encoder.write_header().map_err(enc)?;
            writer.write_image_data(&frame.rgba).map_err(enc)?;
            writer.finish().map_err(enc)?;
            close(file, path)
        },
        io_error(path),
    )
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
