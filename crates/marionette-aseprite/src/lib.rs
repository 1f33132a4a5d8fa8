//! # marionette-aseprite
//!
//! Reads the JSON that Aseprite's sprite-sheet exporter writes ("Export Sprite Sheet" →
//! JSON data) into a [`marionette_core::sprite::SpriteSheet`], and writes the same format
//! back ([`to_json`]) for sheets marionette bakes.
//!
//! - **Both layouts**: `frames` as an object keyed by frame name ("Hash") — kept in **file
//!   order**, not sorted — and as an array of objects with a `filename` ("Array").
//! - `duration` is milliseconds in the file and seconds in the sheet; it must be > 0.
//! - `meta.frameTags` (`from`, `to` inclusive; `direction` `forward`, `reverse`,
//!   `pingpong`, `pingpong_reverse`), `meta.size` (pixels), `meta.image`.
//! - Trimmed frames: `spriteSourceSize` and `sourceSize` become
//!   [`SpriteFrame::source_rect`] and [`SpriteFrame::source_size`]. Rotated frames
//!   (`"rotated": true`, which Aseprite never writes) are rejected.
//!
//! ## The image
//! `meta.image` is resolved relative to the JSON's folder. Exporters sometimes write a path
//! relative to the exporting project instead (`countAndColours.json` says
//! `examples/countAndColours.png` and sits beside `countAndColours.png`), so when that path
//! does not exist the JSON's folder + the image's **file name** is tried next; if neither
//! exists, [`AsepriteError::ImageMissing`] lists both. The atlas size is read from the
//! PNG's header (IHDR) and must agree with `meta.size`; every frame must lie inside it.

#![warn(missing_docs)]

use marionette_core::sprite::{Direction, FrameTag, Rect, SpriteError, SpriteFrame, SpriteSheet};
use serde::de::{MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a file was rejected. Every variant names the file and, where it applies, the frame
/// or tag (index and name).
#[derive(Debug, thiserror::Error)]
pub enum AsepriteError {
    /// The JSON file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The JSON file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The text is not JSON, or not the shape Aseprite's exporter writes.
    #[error("{path}: malformed Aseprite JSON: {message}")]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A frame has `"rotated": true`, which marionette does not support.
    #[error("{path}: frame {index} ('{name}'): rotated frames are not supported")]
    Rotated {
        /// The JSON file.
        path: PathBuf,
        /// Frame index, in file order.
        index: usize,
        /// Frame name (`filename`).
        name: String,
    },
    /// A frame tag's `direction` is not `forward`, `reverse`, `pingpong` or `pingpong_reverse`.
    #[error("{path}: tag {index} ('{name}'): unknown direction '{direction}' (expected forward, reverse, pingpong or pingpong_reverse)")]
    UnknownDirection {
        /// The JSON file.
        path: PathBuf,
        /// Tag index in `meta.frameTags`.
        index: usize,
        /// Tag name.
        name: String,
        /// The direction string as written.
        direction: String,
    },
    /// A frame's `duration` is zero, negative or not finite.
    #[error("{path}: frame {index} ('{name}'): duration {duration_ms} ms must be finite and > 0")]
    BadDuration {
        /// The JSON file.
        path: PathBuf,
        /// Frame index, in file order.
        index: usize,
        /// Frame name (`filename`).
        name: String,
        /// The duration as written, in milliseconds.
        duration_ms: f64,
    },
    /// `meta.image` exists neither as declared nor by file name beside the JSON.
    #[error("{path}: meta.image '{declared}' not found (tried {})", tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    ImageMissing {
        /// The JSON file.
        path: PathBuf,
        /// `meta.image` as written.
        declared: String,
        /// The paths tried, in order (declared path, then JSON folder + file name).
        tried: Vec<PathBuf>,
    },
    /// `meta.image` is not a safe relative path (absolute, URI, backslash, `..`), resolves outside
    /// the asset root (e.g. via a symlink), or its header cannot be read.
    #[error("{path}: meta.image '{declared}' refused: {reason}")]
    ImageRefused {
        /// The JSON file.
        path: PathBuf,
        /// `meta.image` as written.
        declared: String,
        /// Why it was refused.
        reason: String,
    },
    /// Neither `meta.image` nor `meta.size` is present, so the atlas size is unknown.
    #[error("{path}: no meta.image and no meta.size: the atlas size is unknown")]
    NoImageSize {
        /// The JSON file.
        path: PathBuf,
    },
    /// The image file does not start with a valid PNG signature and IHDR chunk.
    #[error("{image}: not a PNG file ({reason})")]
    NotPng {
        /// The image file that was read.
        image: PathBuf,
        /// What is wrong with its header.
        reason: &'static str,
    },
    /// `meta.size` disagrees with the PNG's dimensions.
    #[error("{path}: meta.size {meta_w}x{meta_h} px disagrees with the image {image} ({png_w}x{png_h} px)")]
    SizeMismatch {
        /// The JSON file.
        path: PathBuf,
        /// The image file that was read.
        image: PathBuf,
        /// `meta.size.w`, pixels.
        meta_w: u32,
        /// `meta.size.h`, pixels.
        meta_h: u32,
        /// PNG width from IHDR, pixels.
        png_w: u32,
        /// PNG height from IHDR, pixels.
        png_h: u32,
    },
    /// The frames and tags were read but `marionette-core` rejected the sheet (e.g. a frame
    /// outside the atlas, a tag range past the last frame).
    #[error("{path}: {source}")]
    Sheet {
        /// The JSON file.
        path: PathBuf,
        /// Why the sheet was rejected.
        source: SpriteError,
    },
}

/// Which `frames` layout the file used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// `frames` is an object keyed by frame name.
    Hash,
    /// `frames` is an array of objects with a `filename`.
    Array,
}

/// A loaded Aseprite sheet.
#[derive(Clone, Debug)]
pub struct AsepriteSheet {
    /// The runtime sprite sheet (durations in seconds).
    pub sheet: SpriteSheet,
    /// Which `frames` layout the file used ([`to_json`] always writes [`Layout::Array`]).
    pub layout: Layout,
    /// `meta.image` as written in the file.
    pub image_declared: Option<String>,
    /// The image file actually found (`None` for [`parse_str`] without an image).
    pub image_path: Option<PathBuf>,
    /// `meta.app`: the exporting application, as written (Aseprite writes its web address).
    pub app: Option<String>,
    /// `meta.version`: the exporting application's version, as written.
    pub version: Option<String>,
    /// Notes about recoverable oddities (e.g. the image found by file name only).
    pub warnings: Vec<String>,
}

#[derive(Deserialize, Serialize, Clone, Copy)]
struct JRect {
    x: u32,
    y: u32,
    w: u32,
    h: u32,
}

#[derive(Deserialize, Serialize, Clone, Copy)]
struct JSize {
    w: u32,
    h: u32,
}

#[derive(Deserialize, Serialize)]
#[serde(rename_all = "camelCase")]
struct JFrame {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    filename: Option<String>,
    frame: JRect,
    #[serde(default)]
    rotated: bool,
    #[serde(default)]
    trimmed: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    sprite_source_size: Option<JRect>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    source_size: Option<JSize>,
    duration: f64,
}

#[derive(Deserialize, Serialize)]
struct JTag {
    name: String,
    from: usize,
    to: usize,
    #[serde(default = "forward")]
    direction: String,
}

fn forward() -> String {
    "forward".into()
}

#[derive(Deserialize, Serialize, Default)]
#[serde(rename_all = "camelCase")]
struct JMeta {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    app: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    version: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    image: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    format: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    size: Option<JSize>,
    #[serde(default)]
    frame_tags: Vec<JTag>,
}

/// `frames` in either layout, in file order.
struct JFrames {
    layout: Layout,
    frames: Vec<(Option<String>, JFrame)>,
}

impl<'de> Deserialize<'de> for JFrames {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = JFrames;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of frames keyed by name, or an array of frames")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<JFrames, A::Error> {
                let mut frames = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, JFrame>()? {
                    frames.push((Some(k), v));
                }
                Ok(JFrames {
                    layout: Layout::Hash,
                    frames,
                })
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<JFrames, A::Error> {
                let mut frames = Vec::new();
                while let Some(v) = seq.next_element::<JFrame>()? {
                    frames.push((None, v));
                }
                Ok(JFrames {
                    layout: Layout::Array,
                    frames,
                })
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Deserialize)]
struct JFile {
    frames: JFrames,
    #[serde(default)]
    meta: JMeta,
}

/// Reads an Aseprite JSON file and its image's size.
pub fn load(path: &Path) -> Result<AsepriteSheet, AsepriteError> {
    load_with_root(path, None)
}

/// Like [`load`], with the folder the image must lie in (`None`: the JSON's folder).
/// `meta.image` must be a relative path without `..` naming a regular file that, with
/// symlinks resolved, lies inside that folder; only its 24-byte PNG header is read.
pub fn load_with_root(
    path: &Path,
    asset_root: Option<&Path>,
) -> Result<AsepriteSheet, AsepriteError> {
    let text = std::fs::read_to_string(path).map_err(|source| AsepriteError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file = parse_json(&text, path)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut warnings = Vec::new();
    let (image_path, size) = match &file.meta.image {
        Some(declared) => {
            let refused = |reason: String| AsepriteError::ImageRefused {
                path: path.to_path_buf(),
                declared: declared.clone(),
                reason,
            };
            check_relative(declared).map_err(|r| refused(r.to_string()))?;
            let image = resolve_image(path, dir, declared, &mut warnings)?;
            let bytes = read_header(&image, asset_root.unwrap_or(dir)).map_err(refused)?;
            let png = png_size(&bytes).map_err(|reason| AsepriteError::NotPng {
                image: image.clone(),
                reason,
            })?;
            if let Some(m) = file.meta.size {
                if (m.w, m.h) != png {
                    return Err(AsepriteError::SizeMismatch {
                        path: path.to_path_buf(),
                        image,
                        meta_w: m.w,
                        meta_h: m.h,
                        png_w: png.0,
                        png_h: png.1,
                    });
                }
            }
            (Some(image), png)
        }
        None => match file.meta.size {
            Some(m) => (None, (m.w, m.h)),
            None => {
                return Err(AsepriteError::NoImageSize {
                    path: path.to_path_buf(),
                })
            }
        },
    };
    build(file, path, size, image_path, warnings)
}

/// Parses Aseprite JSON from memory. The atlas size is `image_size` when given, else
/// `meta.size`; `origin` names the source in errors. No image is read.
pub fn parse_str(
    json: &str,
    origin: &Path,
    image_size: Option<(u32, u32)>,
) -> Result<AsepriteSheet, AsepriteError> {
    let file = parse_json(json, origin)?;
    let size = match (image_size, file.meta.size) {
        (Some(s), _) => s,
        (None, Some(m)) => (m.w, m.h),
        (None, None) => {
            return Err(AsepriteError::NoImageSize {
                path: origin.to_path_buf(),
            })
        }
    };
    build(file, origin, size, None, Vec::new())
}

fn parse_json(text: &str, path: &Path) -> Result<JFile, AsepriteError> {
    serde_json::from_str(text).map_err(|e| AsepriteError::Json {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// A declared image path must be relative, with no `..`, scheme, backslash or NUL.
fn check_relative(declared: &str) -> Result<(), &'static str> {
    let p = Path::new(declared);
    if p.is_absolute() || declared.starts_with('/') {
        return Err("absolute paths are not allowed");
    }
    if declared.contains('\\') || declared.contains('\0') {
        return Err("backslashes and NUL are not allowed");
    }
    if declared.contains("://") || declared.starts_with("file:") {
        return Err("URIs are not allowed (only a path relative to the JSON)");
    }
    if p.components().any(|c| {
        !matches!(
            c,
            std::path::Component::Normal(_) | std::path::Component::CurDir
        )
    }) {
        return Err("'..' is not allowed (the image must be inside the JSON's folder)");
    }
    Ok(())
}

/// The first 24 bytes (the PNG signature and IHDR) of `image`, if it is a regular file
/// inside `root` once symlinks are resolved.
fn read_header(image: &Path, root: &Path) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let canonical = image
        .canonicalize()
        .map_err(|e| format!("{}: {e}", image.display()))?;
    let root = root
        .canonicalize()
        .map_err(|e| format!("{}: {e}", root.display()))?;
    if !canonical.starts_with(&root) {
        return Err(format!(
            "{} resolves to {}, outside {} (symlink?)",
            image.display(),
            canonical.display(),
            root.display()
        ));
    }
    // Checked before opening: opening a FIFO would block.
    let meta = std::fs::metadata(&canonical).map_err(|e| format!("{}: {e}", image.display()))?;
    if !meta.is_file() {
        return Err(format!(
            "{} is not a regular file (device, FIFO or folder)",
            image.display()
        ));
    }
    let file = std::fs::File::open(&canonical).map_err(|e| format!("{}: {e}", image.display()))?;
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return Err(format!("{} is not a regular file", image.display()));
    }
    let mut head = Vec::with_capacity(24);
    file.take(24)
        .read_to_end(&mut head)
        .map_err(|e| format!("{}: {e}", image.display()))?;
    Ok(head)
}

fn resolve_image(
    json: &Path,
    dir: &Path,
    declared: &str,
    warnings: &mut Vec<String>,
) -> Result<PathBuf, AsepriteError> {
    let direct = dir.join(declared);
    // `exists`, not `is_file`: a device or FIFO is then refused by name, not "not found".
    if direct.exists() {
        return Ok(direct);
    }
    let mut tried = vec![direct];
    if let Some(name) = Path::new(declared).file_name() {
        let beside = dir.join(name);
        if beside.exists() {
            warnings.push(format!(
                "meta.image '{declared}' is not relative to the JSON; using {} (same file name, beside the JSON)",
                beside.display()
            ));
            return Ok(beside);
        }
        if !tried.contains(&beside) {
            tried.push(beside);
        }
    }
    Err(AsepriteError::ImageMissing {
        path: json.to_path_buf(),
        declared: declared.to_string(),
        tried,
    })
}

fn build(
    file: JFile,
    path: &Path,
    size: (u32, u32),
    image_path: Option<PathBuf>,
    warnings: Vec<String>,
) -> Result<AsepriteSheet, AsepriteError> {
    let p = || path.to_path_buf();
    let mut frames = Vec::with_capacity(file.frames.frames.len());
    for (index, (key, f)) in file.frames.frames.into_iter().enumerate() {
        let name = key
            .or(f.filename.clone())
            .unwrap_or_else(|| index.to_string());
        if f.rotated {
            return Err(AsepriteError::Rotated {
                path: p(),
                index,
                name,
            });
        }
        if !(f.duration.is_finite() && f.duration > 0.0) {
            return Err(AsepriteError::BadDuration {
                path: p(),
                index,
                name,
                duration_ms: f.duration,
            });
        }
        let rect = Rect::new(f.frame.x, f.frame.y, f.frame.w, f.frame.h);
        let source_rect = f
            .sprite_source_size
            .map_or(Rect::new(0, 0, rect.w, rect.h), |r| {
                Rect::new(r.x, r.y, r.w, r.h)
            });
        let source_size = f.source_size.map_or((rect.w, rect.h), |s| (s.w, s.h));
        frames.push(SpriteFrame {
            name,
            rect,
            source_rect,
            source_size,
            duration_secs: f.duration / 1000.0,
        });
    }
    let mut tags = Vec::with_capacity(file.meta.frame_tags.len());
    for (index, t) in file.meta.frame_tags.into_iter().enumerate() {
        let direction =
            Direction::parse(&t.direction).ok_or_else(|| AsepriteError::UnknownDirection {
                path: p(),
                index,
                name: t.name.clone(),
                direction: t.direction.clone(),
            })?;
        tags.push(FrameTag {
            name: t.name,
            from: t.from,
            to: t.to,
            direction,
        });
    }
    let sheet = SpriteSheet::new(size, frames, tags)
        .map_err(|source| AsepriteError::Sheet { path: p(), source })?;
    Ok(AsepriteSheet {
        sheet,
        layout: file.frames.layout,
        image_declared: file.meta.image,
        image_path,
        app: file.meta.app,
        version: file.meta.version,
        warnings,
    })
}

/// Width and height, pixels, from a PNG's signature and IHDR chunk (the first 24 bytes).
pub fn png_size(bytes: &[u8]) -> Result<(u32, u32), &'static str> {
    const SIG: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    if bytes.len() < 24 {
        return Err("shorter than a PNG header");
    }
    if bytes[..8] != SIG {
        return Err("no PNG signature");
    }
    if &bytes[12..16] != b"IHDR" {
        return Err("first chunk is not IHDR");
    }
    let be = |o: usize| u32::from_be_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let (w, h) = (be(16), be(20));
    if w == 0 || h == 0 {
        return Err("zero width or height");
    }
    Ok((w, h))
}

/// Writes `sheet` as Aseprite JSON (array layout, durations in whole milliseconds, rounded)
/// with `meta.image = image` (a path relative to where the JSON will be written).
#[must_use]
pub fn to_json(sheet: &SpriteSheet, image: &str) -> String {
    #[derive(Serialize)]
    struct Out<'a> {
        frames: Vec<JFrame>,
        meta: &'a JMeta,
    }
    let frames = sheet
        .frames()
        .iter()
        .map(|f| {
            let r = f.rect;
            let s = f.source_rect;
            JFrame {
                filename: Some(f.name.clone()),
                frame: JRect {
                    x: r.x,
                    y: r.y,
                    w: r.w,
                    h: r.h,
                },
                rotated: false,
                trimmed: f.is_trimmed(),
                sprite_source_size: Some(JRect {
                    x: s.x,
                    y: s.y,
                    w: s.w,
                    h: s.h,
                }),
                source_size: Some(JSize {
                    w: f.source_size.0,
                    h: f.source_size.1,
                }),
                duration: (f.duration_secs * 1000.0).round().max(1.0),
            }
        })
        .collect();
    let (w, h) = sheet.image_size();
    let meta = JMeta {
        app: Some("marionette".into()),
        version: Some(env!("CARGO_PKG_VERSION").into()),
        image: Some(image.into()),
        format: Some("RGBA8888".into()),
        size: Some(JSize { w, h }),
        frame_tags: sheet
            .tags()
            .iter()
            .map(|t| JTag {
                name: t.name.clone(),
                from: t.from,
                to: t.to,
                direction: t.direction.as_str().into(),
            })
            .collect(),
    };
    serde_json::to_string_pretty(&Out {
        frames,
        meta: &meta,
    })
    .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_header() {
        let mut b = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a, 0, 0, 0, 13];
        b.extend_from_slice(b"IHDR");
        b.extend_from_slice(&608u32.to_be_bytes());
        b.extend_from_slice(&32u32.to_be_bytes());
        assert_eq!(png_size(&b), Ok((608, 32)));
        assert!(png_size(&b[..20]).is_err());
        b[1] = b'X';
        assert!(png_size(&b).is_err());
    }

    #[test]
    fn write_then_read() {
        let sheet = SpriteSheet::new(
            (32, 8),
            vec![
                SpriteFrame::untrimmed("z", Rect::new(0, 0, 8, 8), 0.1),
                SpriteFrame::untrimmed("a", Rect::new(8, 0, 8, 8), 0.25),
            ],
            vec![FrameTag {
                name: "t".into(),
                from: 0,
                to: 1,
                direction: Direction::PingPongReverse,
            }],
        )
        .unwrap();
        let json = to_json(&sheet, "x.png");
        let back = parse_str(&json, Path::new("mem.json"), None).unwrap();
        assert_eq!(back.sheet, sheet);
        assert_eq!(back.layout, Layout::Array);
    }
}
