//! # marionette-pointcache
//!
//! Point-cache files into [`marionette_core::vertex_cache::VertexCache`]:
//!
//! - **MDD** (LightWave, Blender, Maya exporters), read. Big-endian: `i32` frame count
//!   `F`, `i32` vertex count `V`, `F × f32` frame times (seconds), then `F × V × 3 f32`
//!   positions (x, y, z). Some exporters write **one or more extra frames** past the ones
//!   the header declares (the ofxMDD README: "Some 3D packages appear to write an extra
//!   frame"; `cloth.mdd` declares 41 frames and stores 42). The header is trusted: the
//!   declared frames are read, and trailing bytes that make whole extra frames are ignored
//!   with a warning ([`Mdd::trailing_bytes`], [`Mdd::warnings`]) — they have no frame time,
//!   so there is no honest time to show them at. Trailing bytes that are not a whole frame,
//!   and a file shorter than its header, are errors.
//! - **PC2** (Blender, 3ds Max "POINTCACHE2"), read and written. Little-endian: 12 bytes
//!   `"POINTCACHE2\0"`, `i32` version (1), `i32` vertex count, `f32` start frame, `f32`
//!   sample rate (frames between samples), `i32` sample count, then `samples × V × 3 f32`.
//!   The file stores frames, not seconds: [`Pc2::to_cache`] takes the scene's frame rate.
//!   Its size must match the header exactly.
//!
//! Every count is checked against the file size before anything is allocated; bad input is
//! a [`PointCacheError`] naming the file part, never a panic.

#![warn(missing_docs)]

use marionette_core::glam::Vec3;
use marionette_core::vertex_cache::{VertexCache, VertexCacheError};
use std::path::Path;

/// Why a point-cache file was rejected.
#[derive(Debug, thiserror::Error)]
pub enum PointCacheError {
    /// The file could not be read ([`load_mdd`], [`load_pc2`]) or written ([`save_pc2`]).
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file's path, as given.
        path: String,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The file ends before a part its header promises.
    #[error("{format}: file is {got} bytes, too short for the {what} ({needed} bytes needed)")]
    Truncated {
        /// `"MDD"` or `"PC2"`.
        format: &'static str,
        /// The file part that does not fit (header, frame times, positions).
        what: &'static str,
        /// Bytes that part needs the file to have.
        needed: u64,
        /// Bytes the file has.
        got: u64,
    },
    /// A header count is zero or negative, or (when writing) does not fit the format's `i32`.
    #[error("{format}: {what} is {value}, must be > 0")]
    BadCount {
        /// `"MDD"` or `"PC2"`.
        format: &'static str,
        /// Which count (frame, vertex or sample count).
        what: &'static str,
        /// The value read (or, when writing, the count that does not fit).
        value: i64,
    },
    /// The file size does not match the header: PC2 must match exactly; MDD may only have
    /// whole extra frames after the declared ones.
    #[error("{format}: header declares {frames} frames x {vertices} vertices = {expected} bytes, but the file is {got} bytes")]
    SizeMismatch {
        /// `"MDD"` or `"PC2"`.
        format: &'static str,
        /// Frames (MDD) or samples (PC2) the header declares.
        frames: u64,
        /// Vertices the header declares.
        vertices: u64,
        /// File size, in bytes, the header implies.
        expected: u64,
        /// Actual file size, bytes.
        got: u64,
    },
    /// The header declares more than [`MAX_POSITIONS`] positions.
    #[error("{format}: header declares {frames} frames x {vertices} vertices, more than the limit of {limit} positions (the file is {got} bytes)")]
    TooLarge {
        /// `"MDD"` or `"PC2"`.
        format: &'static str,
        /// Frames (MDD) or samples (PC2) the header declares.
        frames: u64,
        /// Vertices the header declares.
        vertices: u64,
        /// [`MAX_POSITIONS`].
        limit: u64,
        /// Actual file size, bytes.
        got: u64,
    },
    /// A PC2 file does not start with `"POINTCACHE2\0"`.
    #[error("PC2: bad signature {found:?} (expected \"POINTCACHE2\\0\")")]
    BadMagic {
        /// The first 12 bytes, decoded lossily as UTF-8.
        found: String,
    },
    /// A PC2 header version other than 1; holds the version read.
    #[error("PC2: unsupported version {0} (expected 1)")]
    BadVersion(i32),
    /// A PC2 start frame is not finite, or its sample rate is not finite and > 0.
    #[error("PC2: {what} {value} must be finite{}", if *.positive { " and > 0" } else { "" })]
    BadHeaderValue {
        /// `"start frame"` or `"sample rate"`.
        what: &'static str,
        /// The value read.
        value: f32,
        /// Whether the value must also be > 0 (sample rate).
        positive: bool,
    },
    /// The data does not make a valid [`VertexCache`] (times not increasing, non-finite
    /// positions, bad frame rate, positions not a whole number of frames).
    #[error("{format}: {source}")]
    Cache {
        /// `"MDD"` or `"PC2"`.
        format: &'static str,
        /// Why the cache was rejected.
        source: VertexCacheError,
    },
}

/// Most positions a file may declare (2³² · 3 floats would be 48 GiB): a guard against
/// absurd headers on top of the exact size check.
pub const MAX_POSITIONS: u64 = 1 << 32;

/// A read MDD file.
#[derive(Clone, Debug, PartialEq)]
pub struct Mdd {
    /// Frame time of each declared frame, seconds, as stored.
    pub frame_times_secs: Vec<f32>,
    /// Vertices per frame.
    pub vertex_count: usize,
    /// `frames × vertices` positions, frame major.
    pub positions: Vec<Vec3>,
    /// Bytes after the declared frames (ignored; a whole number of frames).
    pub trailing_bytes: u64,
    /// Notes about recoverable oddities (e.g. ignored extra frames).
    pub warnings: Vec<String>,
}

impl Mdd {
    /// Declared frame count.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.frame_times_secs.len()
    }

    /// The runtime clip (validates times: finite, strictly increasing; positions finite).
    pub fn to_cache(&self) -> Result<VertexCache, PointCacheError> {
        VertexCache::new(
            self.vertex_count,
            self.frame_times_secs.clone(),
            self.positions.clone(),
        )
        .map_err(|source| PointCacheError::Cache {
            format: "MDD",
            source,
        })
    }
}

fn be_i32(b: &[u8], o: usize) -> i32 {
    i32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn be_f32(b: &[u8], o: usize) -> f32 {
    f32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn le_i32(b: &[u8], o: usize) -> i32 {
    i32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn le_f32(b: &[u8], o: usize) -> f32 {
    f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

fn count(format: &'static str, what: &'static str, v: i32) -> Result<u64, PointCacheError> {
    if v <= 0 {
        return Err(PointCacheError::BadCount {
            format,
            what,
            value: i64::from(v),
        });
    }
    Ok(v as u64)
}

fn read_file(path: &Path) -> Result<Vec<u8>, PointCacheError> {
    std::fs::read(path).map_err(|source| PointCacheError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Reads an MDD file from disk.
pub fn load_mdd(path: &Path) -> Result<Mdd, PointCacheError> {
    read_mdd(&read_file(path)?)
}

/// Reads MDD bytes. See the crate docs for the trailing-frame policy.
pub fn read_mdd(b: &[u8]) -> Result<Mdd, PointCacheError> {
    const F: &str = "MDD";
    let got = b.len() as u64;
    if got < 8 {
        return Err(PointCacheError::Truncated {
            format: F,
            what: "header (frame and vertex counts)",
            needed: 8,
            got,
        });
    }
    let frames = count(F, "frame count", be_i32(b, 0))?;
    let vertices = count(F, "vertex count", be_i32(b, 4))?;
    let times_end = 8 + 4 * frames;
    if got < times_end {
        return Err(PointCacheError::Truncated {
            format: F,
            what: "frame times",
            needed: times_end,
            got,
        });
    }
    let frame_bytes = vertices * 12;
    // Both counts are < 2^31, so the product fits a u64; the byte size may not: check first.
    if frames * vertices > MAX_POSITIONS {
        return Err(PointCacheError::TooLarge {
            format: F,
            frames,
            vertices,
            limit: MAX_POSITIONS,
            got,
        });
    }
    let expected = times_end + frames * frame_bytes;
    if got < expected {
        return Err(PointCacheError::Truncated {
            format: F,
            what: "positions",
            needed: expected,
            got,
        });
    }
    let trailing = got - expected;
    let mut warnings = Vec::new();
    if trailing > 0 {
        if !trailing.is_multiple_of(frame_bytes) {
            return Err(PointCacheError::SizeMismatch {
                format: F,
                frames,
                vertices,
                expected,
                got,
            });
        }
        warnings.push(format!(
            "MDD: {trailing} bytes ({} whole frame(s)) after the {frames} declared frames have no frame time and are ignored",
            trailing / frame_bytes
        ));
    }
    let times = (0..frames as usize).map(|i| be_f32(b, 8 + 4 * i)).collect();
    let n = (frames * vertices) as usize;
    let base = times_end as usize;
    let positions = (0..n)
        .map(|i| {
            let o = base + 12 * i;
            Vec3::new(be_f32(b, o), be_f32(b, o + 4), be_f32(b, o + 8))
        })
        .collect();
    Ok(Mdd {
        frame_times_secs: times,
        vertex_count: vertices as usize,
        positions,
        trailing_bytes: trailing,
        warnings,
    })
}

/// A PC2 (POINTCACHE2) cache.
#[derive(Clone, Debug, PartialEq)]
pub struct Pc2 {
    /// Vertices per sample.
    pub vertex_count: usize,
    /// Scene frame of the first sample.
    pub start_frame: f32,
    /// Scene frames between samples (> 0; 1 = every frame).
    pub sample_rate: f32,
    /// `samples × vertices` positions, sample major.
    pub positions: Vec<Vec3>,
}

/// Bytes of a PC2 header.
pub const PC2_HEADER_BYTES: usize = 32;
const PC2_MAGIC: &[u8; 12] = b"POINTCACHE2\0";

impl Pc2 {
    /// Number of samples.
    #[must_use]
    pub fn sample_count(&self) -> usize {
        self.positions
            .len()
            .checked_div(self.vertex_count)
            .unwrap_or(0)
    }

    /// The runtime clip: sample `i` at `(start_frame + i · sample_rate) / frame_rate_hz`
    /// seconds.
    pub fn to_cache(&self, frame_rate_hz: f32) -> Result<VertexCache, PointCacheError> {
        let err = |source| PointCacheError::Cache {
            format: "PC2",
            source,
        };
        if !(frame_rate_hz.is_finite() && frame_rate_hz > 0.0) {
            return Err(err(VertexCacheError::BadFrameRate(frame_rate_hz)));
        }
        let times = (0..self.sample_count())
            .map(|i| (self.start_frame + i as f32 * self.sample_rate) / frame_rate_hz)
            .collect();
        VertexCache::new(self.vertex_count, times, self.positions.clone()).map_err(err)
    }
}

/// Reads a PC2 file from disk.
pub fn load_pc2(path: &Path) -> Result<Pc2, PointCacheError> {
    read_pc2(&read_file(path)?)
}

/// Reads PC2 bytes; the size must match the header exactly.
pub fn read_pc2(b: &[u8]) -> Result<Pc2, PointCacheError> {
    const F: &str = "PC2";
    let got = b.len() as u64;
    if got < PC2_HEADER_BYTES as u64 {
        return Err(PointCacheError::Truncated {
            format: F,
            what: "header",
            needed: PC2_HEADER_BYTES as u64,
            got,
        });
    }
    if &b[..12] != PC2_MAGIC {
        return Err(PointCacheError::BadMagic {
            found: String::from_utf8_lossy(&b[..12]).into_owned(),
        });
    }
    let version = le_i32(b, 12);
    if version != 1 {
        return Err(PointCacheError::BadVersion(version));
    }
    let vertices = count(F, "vertex count", le_i32(b, 16))?;
    let start_frame = le_f32(b, 20);
    let sample_rate = le_f32(b, 24);
    let samples = count(F, "sample count", le_i32(b, 28))?;
    if !start_frame.is_finite() {
        return Err(PointCacheError::BadHeaderValue {
            what: "start frame",
            value: start_frame,
            positive: false,
        });
    }
    if !(sample_rate.is_finite() && sample_rate > 0.0) {
        return Err(PointCacheError::BadHeaderValue {
            what: "sample rate",
            value: sample_rate,
            positive: true,
        });
    }
    if samples * vertices > MAX_POSITIONS {
        return Err(PointCacheError::TooLarge {
            format: F,
            frames: samples,
            vertices,
            limit: MAX_POSITIONS,
            got,
        });
    }
    let expected = PC2_HEADER_BYTES as u64 + samples * vertices * 12;
    if got != expected {
        if got < expected {
            return Err(PointCacheError::Truncated {
                format: F,
                what: "positions",
                needed: expected,
                got,
            });
        }
        return Err(PointCacheError::SizeMismatch {
            format: F,
            frames: samples,
            vertices,
            expected,
            got,
        });
    }
    let n = (samples * vertices) as usize;
    let positions = (0..n)
        .map(|i| {
            let o = PC2_HEADER_BYTES + 12 * i;
            Vec3::new(le_f32(b, o), le_f32(b, o + 4), le_f32(b, o + 8))
        })
        .collect();
    Ok(Pc2 {
        vertex_count: vertices as usize,
        start_frame,
        sample_rate,
        positions,
    })
}

/// Encodes a PC2 file. Fails when the counts do not fit the format's `i32` fields or do
/// not make whole samples.
pub fn write_pc2(pc2: &Pc2) -> Result<Vec<u8>, PointCacheError> {
    const F: &str = "PC2";
    let v = pc2.vertex_count;
    if v == 0 || !pc2.positions.len().is_multiple_of(v) || pc2.positions.is_empty() {
        return Err(PointCacheError::Cache {
            format: F,
            source: VertexCacheError::Shape {
                positions: pc2.positions.len(),
                frames: pc2.sample_count(),
                vertices: v,
            },
        });
    }
    let samples = pc2.sample_count();
    let to_i32 = |what, x: usize| {
        i32::try_from(x).map_err(|_| PointCacheError::BadCount {
            format: F,
            what,
            value: i64::try_from(x).unwrap_or(i64::MAX),
        })
    };
    let mut out = Vec::with_capacity(PC2_HEADER_BYTES + pc2.positions.len() * 12);
    out.extend_from_slice(PC2_MAGIC);
    out.extend_from_slice(&1i32.to_le_bytes());
    out.extend_from_slice(&to_i32("vertex count", v)?.to_le_bytes());
    out.extend_from_slice(&pc2.start_frame.to_le_bytes());
    out.extend_from_slice(&pc2.sample_rate.to_le_bytes());
    out.extend_from_slice(&to_i32("sample count", samples)?.to_le_bytes());
    for p in &pc2.positions {
        for c in p.to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    Ok(out)
}

/// Writes a PC2 file to disk.
pub fn save_pc2(pc2: &Pc2, path: &Path) -> Result<(), PointCacheError> {
    let bytes = write_pc2(pc2)?;
    std::fs::write(path, bytes).map_err(|source| PointCacheError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// A point cache of either format, by file extension (`.mdd`, `.pc2`); PC2 samples are
/// converted to seconds at `pc2_frame_rate_hz`. Returns the clip and any warnings.
pub fn load_any(
    path: &Path,
    pc2_frame_rate_hz: f32,
) -> Result<(VertexCache, Vec<String>), PointCacheError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if ext == "pc2" {
        Ok((load_pc2(path)?.to_cache(pc2_frame_rate_hz)?, Vec::new()))
    } else {
        let m = load_mdd(path)?;
        Ok((m.to_cache()?, m.warnings))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mdd_bytes(frames: i32, verts: i32, stored_frames: usize) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&frames.to_be_bytes());
        b.extend_from_slice(&verts.to_be_bytes());
        for f in 0..frames {
            b.extend_from_slice(&(f as f32 / 24.0).to_be_bytes());
        }
        for f in 0..stored_frames {
            for v in 0..verts {
                for c in 0..3 {
                    b.extend_from_slice(&((f * 100 + v as usize * 3 + c) as f32).to_be_bytes());
                }
            }
        }
        b
    }

    #[test]
    fn mdd_reads_and_ignores_whole_extra_frames() {
        let m = read_mdd(&mdd_bytes(3, 2, 3)).unwrap();
        assert_eq!(m.frame_count(), 3);
        assert_eq!(m.positions[5], Vec3::new(203.0, 204.0, 205.0));
        assert!(m.warnings.is_empty());
        let extra = read_mdd(&mdd_bytes(3, 2, 4)).unwrap();
        assert_eq!(extra.trailing_bytes, 24);
        assert_eq!(extra.positions, m.positions);
        assert_eq!(extra.warnings.len(), 1);
        let mut partial = mdd_bytes(3, 2, 3);
        partial.extend_from_slice(&[0; 5]);
        assert!(matches!(
            read_mdd(&partial),
            Err(PointCacheError::SizeMismatch { .. })
        ));
        let short = mdd_bytes(3, 2, 2);
        let e = read_mdd(&short).unwrap_err();
        assert!(e.to_string().contains("too short for the positions"), "{e}");
        assert!(matches!(
            read_mdd(&mdd_bytes(-1, 2, 0)),
            Err(PointCacheError::BadCount { .. })
        ));
    }

    #[test]
    fn pc2_round_trip_and_errors() {
        let pc2 = Pc2 {
            vertex_count: 2,
            start_frame: 10.0,
            sample_rate: 1.0,
            positions: vec![Vec3::X, Vec3::Y, Vec3::Z, Vec3::NEG_ONE],
        };
        let b = write_pc2(&pc2).unwrap();
        assert_eq!(b.len(), 32 + 4 * 12);
        assert_eq!(read_pc2(&b).unwrap(), pc2);
        let c = pc2.to_cache(24.0).unwrap();
        assert_eq!(c.first_time_secs(), 10.0 / 24.0);
        assert!((c.duration_secs() - 1.0 / 24.0).abs() < 1e-7);
        assert!(matches!(
            read_pc2(&b[..40]),
            Err(PointCacheError::Truncated { .. })
        ));
        let mut long = b.clone();
        long.push(0);
        assert!(matches!(
            read_pc2(&long),
            Err(PointCacheError::SizeMismatch { .. })
        ));
        let mut bad = b.clone();
        bad[0] = b'X';
        assert!(matches!(
            read_pc2(&bad),
            Err(PointCacheError::BadMagic { .. })
        ));
        let mut ver = b;
        ver[12] = 2;
        assert!(matches!(
            read_pc2(&ver),
            Err(PointCacheError::BadVersion(2))
        ));
    }
}
