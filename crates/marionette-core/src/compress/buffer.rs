//! The compressed-clip buffer: layout, writer and validating reader.
//!
//! All numbers are little-endian. Layout, version 2 (version 1 is read too: it is version 2
//! without the STEP flag):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `MRNC` |
//! | 4 | 2 | version (2) |
//! | 6 | 2 | reserved (0) |
//! | 8 | 4 | total length of the buffer, bytes |
//! | 12 | 4 | FNV-1a 32 checksum of bytes `16..total` |
//! | 16 | 4 | duration, seconds (f32) |
//! | 20 | 4 | sample rate, Hz (f32) |
//! | 24 | 4 | sample count |
//! | 28 | 4 | joint count of the skeleton |
//! | 32 | 4 | joint track count `T` |
//! | 36 | 4 | weight track count `W` |
//! | 40 | 4 | name length `L` (UTF-8 bytes) |
//! | 44 | 4 | data block length `D` (includes 4 bytes of read padding) |
//! | 48 | L, padded to 4 | name |
//! | … | 48 × T | joint tracks: kind u8, format u8, bits u8, flags u8 (bits 0–1: dropped rotation component; bit 7: STEP, hold each key until the next), joint u32, stride u32, key count u32, data offset u32, min 4×f32, extent 3×f32 |
//! | … | 12 × W | weight tracks: slot u32, width u32, data offset u32 |
//! | … | D | data block |

use super::{CompressedClip, TrackDesc, TrackFormat, TrackKind, WeightTrackDesc};

/// Magic bytes at the start of every compressed clip.
pub const MAGIC: [u8; 4] = *b"MRNC";
/// The buffer version this build writes and reads.
pub const VERSION: u16 = 2;
/// Bit of the track entry's fourth byte that marks a STEP track (version 2).
const STEP_FLAG: u8 = 0x80;
const HEADER: usize = 48;
const TRACK_ENTRY: usize = 48;
const WEIGHT_ENTRY: usize = 12;
/// Bytes after the last key so that 4-byte reads never run past the block.
pub(crate) const DATA_PADDING: usize = 4;
/// Most joints a buffer may declare (2^20): callers size pose buffers by it, so a corrupted
/// count must not ask for gigabytes.
pub const MAX_JOINTS: u32 = 1 << 20;

/// Why a buffer was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FormatError {
    #[error("compressed clip: {got} bytes is shorter than the {needed}-byte {what}")]
    /// The buffer ends before a part its header promises.
    Truncated {
        /// The part that does not fit (header, name, track table, data block).
        what: &'static str,
        /// Buffer length, bytes, needed to hold that part.
        needed: usize,
        /// Bytes the buffer has.
        got: usize,
    },
    #[error("compressed clip: bad magic {found:?} (expected \"MRNC\")")]
    /// The buffer does not start with `MRNC`.
    BadMagic {
        /// The first four bytes.
        found: [u8; 4],
    },
    #[error("compressed clip: version {found} is not supported (this build reads {supported})")]
    /// A format version this build does not read.
    Version {
        /// The version in the header.
        found: u16,
        /// The newest version this build reads.
        supported: u16,
    },
    #[error("compressed clip: header says {declared} bytes, buffer has {actual}")]
    /// The header's total length differs from the buffer's length.
    Length {
        /// Length in the header, bytes.
        declared: usize,
        /// Length of the buffer, bytes.
        actual: usize,
    },
    #[error(
        "compressed clip: checksum {stored:#010x} does not match the contents ({computed:#010x})"
    )]
    /// The FNV-1a checksum of bytes `16..total` differs from the stored one: the buffer is corrupted.
    Checksum {
        /// Checksum in the header.
        stored: u32,
        /// Checksum of the contents.
        computed: u32,
    },
    #[error("compressed clip: {what}: {reason}")]
    /// A field is out of range or inconsistent (e.g. a joint index, bit count, track count).
    Invalid {
        /// The field concerned.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// FNV-1a 32 over `bytes`.
pub(crate) fn checksum(bytes: &[u8]) -> u32 {
    let mut h: u32 = 0x811C_9DC5;
    for &b in bytes {
        h ^= b as u32;
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

/// What the encoder hands to [`write`].
pub(crate) struct Parts<'a> {
    pub name: &'a str,
    pub duration_secs: f32,
    pub sample_rate_hz: f32,
    pub sample_count: u32,
    pub joint_count: u32,
    pub tracks: &'a [TrackDesc],
    pub weights: &'a [WeightTrackDesc],
    /// Data block without the padding.
    pub data: &'a [u8],
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}
fn put_f32(out: &mut Vec<u8>, v: f32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Serializes a clip into a fresh buffer and reads it back (so every buffer handed out has
/// passed the reader's validation).
pub(crate) fn write(parts: &Parts) -> Result<CompressedClip, FormatError> {
    let mut out = Vec::with_capacity(
        HEADER + parts.name.len() + 4 + parts.tracks.len() * TRACK_ENTRY + parts.data.len() + 8,
    );
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    put_u32(&mut out, 0); // total length, patched below
    put_u32(&mut out, 0); // checksum, patched below
    put_f32(&mut out, parts.duration_secs);
    put_f32(&mut out, parts.sample_rate_hz);
    put_u32(&mut out, parts.sample_count);
    put_u32(&mut out, parts.joint_count);
    put_u32(&mut out, parts.tracks.len() as u32);
    put_u32(&mut out, parts.weights.len() as u32);
    put_u32(&mut out, parts.name.len() as u32);
    put_u32(&mut out, (parts.data.len() + DATA_PADDING) as u32);
    out.extend_from_slice(parts.name.as_bytes());
    while out.len() % 4 != 0 {
        out.push(0);
    }
    for t in parts.tracks {
        let flags = t.dropped | if t.step { STEP_FLAG } else { 0 };
        out.extend_from_slice(&[t.kind as u8, t.format as u8, t.bits, flags]);
        put_u32(&mut out, t.joint);
        put_u32(&mut out, t.stride);
        put_u32(&mut out, t.key_count);
        put_u32(&mut out, t.data_offset);
        for v in t.min {
            put_f32(&mut out, v);
        }
        for v in t.extent {
            put_f32(&mut out, v);
        }
    }
    for w in parts.weights {
        put_u32(&mut out, w.slot);
        put_u32(&mut out, w.width);
        put_u32(&mut out, w.data_offset);
    }
    out.extend_from_slice(parts.data);
    out.extend_from_slice(&[0u8; DATA_PADDING]);
    let total = out.len() as u32;
    out[8..12].copy_from_slice(&total.to_le_bytes());
    let sum = checksum(&out[16..]);
    out[12..16].copy_from_slice(&sum.to_le_bytes());
    CompressedClip::from_bytes(out)
}

/// A bounds-checked little-endian reader.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&[u8], FormatError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(FormatError::Truncated {
                what,
                needed: self.at.saturating_add(n),
                got: self.bytes.len(),
            });
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, FormatError> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn f32(&mut self, what: &'static str) -> Result<f32, FormatError> {
        Ok(f32::from_bits(self.u32(what)?))
    }
}

fn invalid(what: impl Into<String>, reason: impl Into<String>) -> FormatError {
    FormatError::Invalid {
        what: what.into(),
        reason: reason.into(),
    }
}

/// Most grid samples a clip may have: 2^24, so every sample index is exact as `f32`
/// (77 hours at 60 Hz).
pub const MAX_SAMPLES: u32 = 1 << 24;

/// Keys a track with `stride` needs on a grid of `samples` samples.
#[must_use]
pub(crate) fn keys_for_stride(samples: u32, stride: u32) -> u32 {
    if samples <= 1 {
        1
    } else {
        (samples - 1).div_ceil(stride) + 1
    }
}

impl CompressedClip {
    /// Reads and validates a buffer: magic, version, length, checksum, then every count,
    /// index, range and offset, so that sampling can never read out of bounds.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<CompressedClip, FormatError> {
        let mut r = Reader {
            bytes: &bytes,
            at: 0,
        };
        let head = r.take(HEADER, "header")?;
        let magic = [head[0], head[1], head[2], head[3]];
        if magic != MAGIC {
            return Err(FormatError::BadMagic { found: magic });
        }
        let version = u16::from_le_bytes([head[4], head[5]]);
        if version != VERSION && version != 1 {
            return Err(FormatError::Version {
                found: version,
                supported: VERSION,
            });
        }
        r.at = 8;
        let total = r.u32("header")? as usize;
        if total != bytes.len() {
            return Err(FormatError::Length {
                declared: total,
                actual: bytes.len(),
            });
        }
        let stored = r.u32("header")?;
        let computed = checksum(&bytes[16..]);
        if stored != computed {
            return Err(FormatError::Checksum { stored, computed });
        }
        let duration_secs = r.f32("header")?;
        let sample_rate_hz = r.f32("header")?;
        let sample_count = r.u32("header")?;
        let joint_count = r.u32("header")?;
        let track_count = r.u32("header")? as usize;
        let weight_count = r.u32("header")? as usize;
        let name_len = r.u32("header")? as usize;
        let data_len = r.u32("header")? as usize;
        if !(duration_secs.is_finite() && duration_secs >= 0.0) {
            return Err(invalid("duration", format!("{duration_secs} s")));
        }
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(invalid("sample rate", format!("{sample_rate_hz} Hz")));
        }
        if sample_count == 0 {
            return Err(invalid("sample count", "0"));
        }
        if sample_count > MAX_SAMPLES {
            return Err(invalid(
                "sample count",
                format!(
                    "{sample_count} (limit {MAX_SAMPLES}: sample indices must stay exact as f32)"
                ),
            ));
        }
        if joint_count > MAX_JOINTS {
            return Err(invalid(
                "joint count",
                format!("{joint_count} (limit {MAX_JOINTS})"),
            ));
        }
        if data_len < DATA_PADDING {
            return Err(invalid(
                "data block",
                format!("{data_len} bytes, below the padding"),
            ));
        }
        let name = r.take(name_len, "name")?;
        let name = std::str::from_utf8(name)
            .map_err(|_| invalid("name", "not UTF-8"))?
            .to_string();
        r.take((4 - name_len % 4) % 4, "name padding")?;
        let table = track_count
            .checked_mul(TRACK_ENTRY)
            .ok_or_else(|| invalid("track count", track_count.to_string()))?;
        if r.at + table > bytes.len() {
            return Err(FormatError::Truncated {
                what: "track table",
                needed: r.at + table,
                got: bytes.len(),
            });
        }
        let mut tracks = Vec::with_capacity(track_count);
        for i in 0..track_count {
            let e = r.take(4, "track table")?;
            let (kind, format, bits, flags) = (e[0], e[1], e[2], e[3]);
            let step = version >= 2 && flags & STEP_FLAG != 0;
            let dropped = if version >= 2 {
                flags & !STEP_FLAG
            } else {
                flags
            };
            let what = || format!("track {i}");
            let kind = match kind {
                0 => TrackKind::Translation,
                1 => TrackKind::Rotation,
                2 => TrackKind::Scale,
                k => return Err(invalid(what(), format!("kind {k}"))),
            };
            let format = match format {
                0 => TrackFormat::Constant,
                1 => TrackFormat::Quantized,
                2 => TrackFormat::Raw,
                f => return Err(invalid(what(), format!("format {f}"))),
            };
            let joint = r.u32("track table")?;
            let stride = r.u32("track table")?;
            let key_count = r.u32("track table")?;
            let data_offset = r.u32("track table")?;
            let mut min = [0.0f32; 4];
            for v in &mut min {
                *v = r.f32("track table")?;
            }
            let mut extent = [0.0f32; 3];
            for v in &mut extent {
                *v = r.f32("track table")?;
            }
            if joint >= joint_count {
                return Err(invalid(
                    what(),
                    format!("joint {joint} ≥ joint count {joint_count}"),
                ));
            }
            if dropped > 3 {
                return Err(invalid(what(), format!("dropped component {dropped}")));
            }
            if !min.iter().chain(&extent).all(|v| v.is_finite()) || extent.iter().any(|&e| e < 0.0)
            {
                return Err(invalid(
                    what(),
                    "range is not finite or has a negative extent",
                ));
            }
            let key_bytes = match format {
                TrackFormat::Constant => {
                    if key_count != 1 || bits != 0 {
                        return Err(invalid(what(), "constant with keys or bits"));
                    }
                    0
                }
                TrackFormat::Quantized | TrackFormat::Raw => {
                    if stride == 0 || stride > sample_count.max(1) {
                        return Err(invalid(what(), format!("stride {stride}")));
                    }
                    if key_count != keys_for_stride(sample_count, stride) {
                        return Err(invalid(
                            what(),
                            format!(
                                "{key_count} keys for {sample_count} samples at stride {stride}"
                            ),
                        ));
                    }
                    if format == TrackFormat::Quantized {
                        if !(1..=super::encode::MAX_BITS).contains(&bits) {
                            return Err(invalid(what(), format!("{bits} bits per component")));
                        }
                        (key_count as usize * 3 * bits as usize).div_ceil(8)
                    } else {
                        if bits != 32 {
                            return Err(invalid(what(), format!("raw with {bits} bits")));
                        }
                        let width = if kind == TrackKind::Rotation { 16 } else { 12 };
                        key_count as usize * width
                    }
                }
            };
            let end = (data_offset as usize).checked_add(key_bytes);
            if end.is_none_or(|e| e + DATA_PADDING > data_len) {
                return Err(invalid(what(), "keys run past the data block"));
            }
            tracks.push(TrackDesc {
                kind,
                format,
                bits,
                dropped,
                step,
                joint,
                stride: stride.max(1),
                key_count,
                data_offset,
                min,
                extent,
            });
        }
        let mut weights = Vec::with_capacity(weight_count.min(bytes.len() / WEIGHT_ENTRY));
        for i in 0..weight_count {
            let slot = r.u32("weight table")?;
            let width = r.u32("weight table")?;
            let data_offset = r.u32("weight table")?;
            let need = (width as usize)
                .checked_mul(sample_count as usize)
                .and_then(|n| n.checked_mul(4))
                .and_then(|n| n.checked_add(data_offset as usize));
            if width == 0 || need.is_none_or(|e| e + DATA_PADDING > data_len) {
                return Err(invalid(
                    format!("weight track {i}"),
                    "samples run past the data block",
                ));
            }
            weights.push(WeightTrackDesc {
                slot,
                width,
                data_offset,
            });
        }
        let data_start = r.at;
        r.take(data_len, "data block")?;
        if r.at != bytes.len() {
            return Err(invalid(
                "buffer",
                format!("{} trailing bytes", bytes.len() - r.at),
            ));
        }
        // Raw weight samples must be finite; so must raw keys.
        let data = &bytes[data_start..data_start + data_len];
        for (i, t) in tracks.iter().enumerate() {
            if t.format == TrackFormat::Raw {
                let width = if t.kind == TrackKind::Rotation { 4 } else { 3 };
                let start = t.data_offset as usize;
                let end = start + t.key_count as usize * width * 4;
                if data[start..end]
                    .chunks_exact(4)
                    .any(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
                {
                    return Err(invalid(format!("track {i}"), "raw key is not finite"));
                }
            }
        }
        Ok(CompressedClip {
            name,
            duration_secs,
            sample_rate_hz,
            sample_count,
            joint_count,
            tracks,
            weights,
            data_start,
            data_len,
            bytes,
        })
    }
}
