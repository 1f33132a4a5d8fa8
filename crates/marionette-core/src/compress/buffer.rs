//! The compressed-clip buffer: layout, writer and validating reader.
//!
//! All numbers are little-endian. Layout, version 3 (versions 1 and 2 are read and converted
//! to version 3 on read, see [`BufferVersion`]):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `MRNC` |
//! | 4 | 2 | version (3) |
//! | 6 | 2 | reserved (0) |
//! | 8 | 4 | total length of the buffer, bytes |
//! | 12 | 4 | FNV-1a 32 checksum of bytes `16..total` |
//! | 16 | 4 | duration, seconds (f32) |
//! | 20 | 4 | sample rate, Hz (f32) |
//! | 24 | 4 | sample count `N` |
//! | 28 | 4 | joint count of the skeleton |
//! | 32 | 4 | joint track count `T` |
//! | 36 | 4 | weight track count `W` |
//! | 40 | 4 | name length `L` (UTF-8 bytes) |
//! | 44 | 4 | data block length `D` (includes 4 bytes of read padding) |
//! | 48 | 4 | samples per segment `G` (1–255) |
//! | 52 | 4 | segment count `S` = max(1, ceil((N − 1) / G)) |
//! | 56 | L, padded to 4 | name |
//! | … | 36, 44 or 52 × T | joint tracks: kind u8, format u8 (0 constant, 1 segmented, 2 keyed), flags u8 (bits 0–1: dropped rotation component; bit 2: a basis follows; bit 7: STEP, hold each key until the next), cubic u8 (keyed: 1 = CUBICSPLINE; else 0), joint u32, min 4×f32 (a constant's value; else the track's range minimum per stored component, in the basis), extent 3×f32, basis 4×f32 if flagged (a unit quaternion `B`: the stored components are `B · (min + extent ⊙ x)`), keyed: key count u32 and byte offset u32 of its keys in the data block |
//! | … | 12 × W | weight tracks: slot u32, width u32, data offset u32 (raw f32 at every sample) |
//! | … | 4 × S | byte offset of each segment in the data block |
//! | … | D | data block |
//!
//! Segment `s` owns samples `[s·G, (s+1)·G)`; the last one also owns the final sample
//! `N − 1`. In it, every segmented track (in table order) has: a header byte (bits 0–4: bits
//! per component, 1–24, or 31 for raw `f32` keys; bit 5: a stride byte follows, else the key
//! stride is 1; bit 6: adaptive component bits; bit 7: a sub-range follows), the key stride
//! byte if flagged (2–G), the sub-range if flagged (min x, y, z and extent x, y, z in
//! 1/255ths of the track's range), then its keys, byte-aligned: every stride-th owned sample
//! (and the final sample in the last segment), 3 components per key (4 for a raw rotation)
//! bit-packed LSB first. With adaptive bits, the header's count is the widest component's
//! and each other component has one bit less per halving of its extent against the widest
//! (the track's extent, times the sub-range's share of it where there is one), down to 0
//! bits (the middle of its range). After the last key of a segment a track interpolates
//! towards the first key of
//! the next segment, so a sample reads at most two segments: constant time, no search.
//!
//! After the segments come the keyed tracks' keys (each: `key count` times as f32, then the
//! values, 3 or 4 f32 each, three per key for CUBICSPLINE: a binary search over the track's
//! own times, used where the source's keys are fewer bytes than the grid), then the weight
//! samples.
//! A quantized component decodes as `min + extent × (r_min + r_extent × q / (2^bits − 1))`
//! (without a sub-range: `min + extent × q / (2^bits − 1)`); a rotation rebuilds its
//! dropped component as `sqrt(1 − x² − y² − z²)`.

use glam::Quat;

use super::shared::{ByteRange, SharedBytes};
use super::{
    component_bits, key_bytes, keyed_bytes, legacy, CompressedClip, Segment, TrackDesc,
    TrackFormat, TrackKind, WeightTrackDesc, ADAPTIVE_FLAG, BITS_MASK, RANGE_FLAG, RAW_BITS,
    STRIDE_FLAG,
};

/// Magic bytes at the start of every compressed clip.
pub const MAGIC: [u8; 4] = *b"MRNC";
/// The buffer version this build writes.
pub const VERSION: u16 = BufferVersion::CURRENT as u16;

/// Versions of the compressed-clip buffer. Values are never renumbered; every version
/// listed is still read (older ones are converted to the current layout on read), and each
/// has a fixture under `crates/marionette-core/tests/fixtures/mrnc/`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u16)]
pub enum BufferVersion {
    /// One range and bit rate per track, power-of-two key strides over the whole clip.
    V1 = 1,
    /// Version 1 plus the STEP flag.
    V2 = 2,
    /// Segments (per-segment bit rates, strides and sub-ranges), 36-byte track entries.
    V3 = 3,
}

impl BufferVersion {
    /// The version this build writes.
    pub const CURRENT: BufferVersion = BufferVersion::V3;

    /// The version for a header value, if this build reads it.
    #[must_use]
    pub fn from_u16(v: u16) -> Option<BufferVersion> {
        match v {
            1 => Some(BufferVersion::V1),
            2 => Some(BufferVersion::V2),
            3 => Some(BufferVersion::V3),
            _ => None,
        }
    }
}

/// Bit of the track entry's flags byte that marks a STEP track.
pub(crate) const STEP_FLAG: u8 = 0x80;
/// Bit of the track entry's flags byte (version 3): a basis (4 × f32) follows the extent.
const BASIS_FLAG: u8 = 0x04;
pub(crate) const HEADER: usize = 56;
const TRACK_ENTRY: usize = 36;
pub(crate) const WEIGHT_ENTRY: usize = 12;
/// Bytes after the last key so that 4-byte reads never run past the block.
pub(crate) const DATA_PADDING: usize = 4;
/// Most joints a buffer may declare (2^20): callers size pose buffers by it, so a corrupted
/// count must not ask for gigabytes.
pub const MAX_JOINTS: u32 = 1 << 20;
/// Most samples per segment (the stride is one byte).
pub const MAX_SEGMENT_SAMPLES: u32 = 255;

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

/// What the encoder (or the legacy converter) hands to [`write`].
pub(crate) struct Parts<'a> {
    pub name: &'a str,
    pub duration_secs: f32,
    pub sample_rate_hz: f32,
    pub sample_count: u32,
    pub joint_count: u32,
    pub segment_samples: u32,
    pub tracks: &'a [TrackDesc],
    pub weights: &'a [WeightTrackDesc],
    /// Byte offset of each segment in `data`.
    pub segment_offsets: &'a [u32],
    /// Data block without the padding.
    pub data: &'a [u8],
}

/// Segments of a grid of `samples` samples, `segment_samples` each.
#[must_use]
pub(crate) fn segment_count(samples: u32, segment_samples: u32) -> u32 {
    samples
        .saturating_sub(1)
        .div_ceil(segment_samples.max(1))
        .max(1)
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}
fn put_f32(out: &mut Vec<u8>, v: f32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Serializes a clip into a fresh buffer (current version) without reading it back.
pub(crate) fn write_bytes(parts: &Parts) -> Vec<u8> {
    let mut out = Vec::with_capacity(
        HEADER
            + parts.name.len()
            + 4
            + parts.tracks.len() * TRACK_ENTRY
            + parts.weights.len() * WEIGHT_ENTRY
            + parts.segment_offsets.len() * 4
            + parts.data.len()
            + DATA_PADDING,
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
    put_u32(&mut out, parts.segment_samples);
    put_u32(&mut out, parts.segment_offsets.len() as u32);
    out.extend_from_slice(parts.name.as_bytes());
    while out.len() % 4 != 0 {
        out.push(0);
    }
    for t in parts.tracks {
        let rotated = t.basis != Quat::IDENTITY;
        let flags =
            t.dropped | if t.step { STEP_FLAG } else { 0 } | if rotated { BASIS_FLAG } else { 0 };
        out.extend_from_slice(&[t.kind as u8, t.format as u8, flags, u8::from(t.cubic)]);
        put_u32(&mut out, t.joint);
        for v in t.min {
            put_f32(&mut out, v);
        }
        for v in t.extent {
            put_f32(&mut out, v);
        }
        if rotated {
            for v in t.basis.to_array() {
                put_f32(&mut out, v);
            }
        }
        if t.format == TrackFormat::Keyed {
            put_u32(&mut out, t.key_count);
            put_u32(&mut out, t.key_offset);
        }
    }
    for w in parts.weights {
        put_u32(&mut out, w.slot);
        put_u32(&mut out, w.width);
        put_u32(&mut out, w.data_offset);
    }
    for &o in parts.segment_offsets {
        put_u32(&mut out, o);
    }
    out.extend_from_slice(parts.data);
    out.extend_from_slice(&[0u8; DATA_PADDING]);
    let total = out.len() as u32;
    out[8..12].copy_from_slice(&total.to_le_bytes());
    let sum = checksum(&out[16..]);
    out[12..16].copy_from_slice(&sum.to_le_bytes());
    out
}

/// Serializes a clip and reads it back (so every buffer handed out has passed the reader's
/// validation).
pub(crate) fn write(parts: &Parts) -> Result<CompressedClip, FormatError> {
    CompressedClip::from_bytes(write_bytes(parts))
}

/// A bounds-checked little-endian reader.
pub(crate) struct Reader<'a> {
    pub bytes: &'a [u8],
    pub at: usize,
}

impl Reader<'_> {
    pub(crate) fn take(&mut self, n: usize, what: &'static str) -> Result<&[u8], FormatError> {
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
    pub(crate) fn u32(&mut self, what: &'static str) -> Result<u32, FormatError> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    pub(crate) fn f32(&mut self, what: &'static str) -> Result<f32, FormatError> {
        Ok(f32::from_bits(self.u32(what)?))
    }

    /// `count` weight-track entries (slot, width, data offset; the same in every version),
    /// after checking that they fit in the buffer.
    pub(crate) fn weight_table(
        &mut self,
        count: usize,
    ) -> Result<Vec<WeightTrackDesc>, FormatError> {
        let table = count.checked_mul(WEIGHT_ENTRY);
        if table.is_none_or(|w| self.at.saturating_add(w) > self.bytes.len()) {
            return Err(FormatError::Truncated {
                what: "weight table",
                needed: self.at.saturating_add(table.unwrap_or(usize::MAX)),
                got: self.bytes.len(),
            });
        }
        let mut weights = Vec::with_capacity(count);
        for _ in 0..count {
            weights.push(WeightTrackDesc {
                slot: self.u32("weight table")?,
                width: self.u32("weight table")?,
                data_offset: self.u32("weight table")?,
            });
        }
        Ok(weights)
    }

    /// The clip name (`name_len` UTF-8 bytes, padded to 4), after checking that the
    /// `track_count` entries of `entry_bytes` that follow fit in the buffer (before anything
    /// is allocated for them).
    pub(crate) fn name_and_track_room(
        &mut self,
        name_len: usize,
        track_count: usize,
        entry_bytes: usize,
    ) -> Result<String, FormatError> {
        let name = self.take(name_len, "name")?;
        let name = std::str::from_utf8(name)
            .map_err(|_| invalid("name", "not UTF-8"))?
            .to_string();
        self.take((4 - name_len % 4) % 4, "name padding")?;
        let table = track_count
            .checked_mul(entry_bytes)
            .ok_or_else(|| invalid("track count", track_count.to_string()))?;
        if self.at.saturating_add(table) > self.bytes.len() {
            return Err(FormatError::Truncated {
                what: "track table",
                needed: self.at.saturating_add(table),
                got: self.bytes.len(),
            });
        }
        Ok(name)
    }
}

pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> FormatError {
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

/// Checks the header fields every version shares: magic, length, checksum. Returns the
/// version.
pub(crate) fn check_envelope(bytes: &[u8]) -> Result<BufferVersion, FormatError> {
    if bytes.len() < 16 {
        return Err(FormatError::Truncated {
            what: "header",
            needed: 16,
            got: bytes.len(),
        });
    }
    let magic = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if magic != MAGIC {
        return Err(FormatError::BadMagic { found: magic });
    }
    let raw = u16::from_le_bytes([bytes[4], bytes[5]]);
    let Some(version) = BufferVersion::from_u16(raw) else {
        return Err(FormatError::Version {
            found: raw,
            supported: VERSION,
        });
    };
    if bytes[6] != 0 || bytes[7] != 0 {
        return Err(invalid("header", "reserved bytes 6–7 are not zero"));
    }
    let total = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
    if total != bytes.len() {
        return Err(FormatError::Length {
            declared: total,
            actual: bytes.len(),
        });
    }
    let stored = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]);
    let computed = checksum(&bytes[16..]);
    if stored != computed {
        return Err(FormatError::Checksum { stored, computed });
    }
    Ok(version)
}

/// Header fields shared by every version, validated.
pub(crate) struct Common {
    pub duration_secs: f32,
    pub sample_rate_hz: f32,
    pub sample_count: u32,
    pub joint_count: u32,
}

pub(crate) fn check_common(c: &Common) -> Result<(), FormatError> {
    let Common {
        duration_secs,
        sample_rate_hz,
        sample_count,
        joint_count,
    } = *c;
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
            format!("{sample_count} (limit {MAX_SAMPLES}: sample indices must stay exact as f32)"),
        ));
    }
    if joint_count > MAX_JOINTS {
        return Err(invalid(
            "joint count",
            format!("{joint_count} (limit {MAX_JOINTS})"),
        ));
    }
    Ok(())
}

/// Checks that `width × sample_count` raw weights fit in the data block.
pub(crate) fn check_weights(
    weights: &[WeightTrackDesc],
    sample_count: u32,
    data_len: usize,
) -> Result<(), FormatError> {
    for (i, w) in weights.iter().enumerate() {
        let need = (w.width as usize)
            .checked_mul(sample_count as usize)
            .and_then(|n| n.checked_mul(4))
            .and_then(|n| n.checked_add(w.data_offset as usize));
        if w.width == 0 || need.is_none_or(|e| e + DATA_PADDING > data_len) {
            return Err(invalid(
                format!("weight track {i}"),
                "samples run past the data block",
            ));
        }
    }
    Ok(())
}

fn finite_f32s(bytes: &[u8]) -> bool {
    bytes
        .chunks_exact(4)
        .all(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
}

impl CompressedClip {
    /// Reads and validates a buffer: magic, version, length, checksum, then every count,
    /// index, range, segment header and offset, so that sampling can never read out of
    /// bounds. Versions 1 and 2 are converted to the current layout.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<CompressedClip, FormatError> {
        CompressedClip::read(ByteRange::owned(bytes))
    }

    /// As [`CompressedClip::from_bytes`], on `range` of a shared buffer (a container file,
    /// a memory map), which the clip then reads in place: no byte of the current version is
    /// copied (versions 1 and 2 are converted into a buffer of their own).
    pub fn from_shared(
        owner: SharedBytes,
        range: std::ops::Range<usize>,
    ) -> Result<CompressedClip, FormatError> {
        let total = (*owner).as_ref().len();
        let Some(bytes) = ByteRange::new(owner, range.clone()) else {
            return Err(FormatError::Truncated {
                what: "shared buffer range",
                needed: range.end,
                got: total,
            });
        };
        CompressedClip::read(bytes)
    }

    fn read(bytes: ByteRange) -> Result<CompressedClip, FormatError> {
        match check_envelope(bytes.as_slice())? {
            BufferVersion::V1 | BufferVersion::V2 => {
                let parts = legacy::read(bytes.as_slice())?;
                CompressedClip::from_bytes(parts)
            }
            BufferVersion::V3 => read_v3(bytes),
        }
    }
}

fn read_v3(shared: ByteRange) -> Result<CompressedClip, FormatError> {
    let bytes = shared.as_slice();
    let mut r = Reader { bytes, at: 0 };
    r.take(HEADER, "header")?;
    r.at = 16;
    let common = Common {
        duration_secs: r.f32("header")?,
        sample_rate_hz: r.f32("header")?,
        sample_count: r.u32("header")?,
        joint_count: r.u32("header")?,
    };
    let track_count = r.u32("header")? as usize;
    let weight_count = r.u32("header")? as usize;
    let name_len = r.u32("header")? as usize;
    let data_len = r.u32("header")? as usize;
    let segment_samples = r.u32("header")?;
    let segment_total = r.u32("header")?;
    check_common(&common)?;
    let Common {
        duration_secs,
        sample_rate_hz,
        sample_count,
        joint_count,
    } = common;
    if data_len < DATA_PADDING {
        return Err(invalid(
            "data block",
            format!("{data_len} bytes, below the padding"),
        ));
    }
    if !(1..=MAX_SEGMENT_SAMPLES).contains(&segment_samples) {
        return Err(invalid(
            "samples per segment",
            format!("{segment_samples} (must be 1 to {MAX_SEGMENT_SAMPLES})"),
        ));
    }
    let expected_segments = segment_count(sample_count, segment_samples);
    if segment_total != expected_segments {
        return Err(invalid(
            "segment count",
            format!(
                "{segment_total}, expected {expected_segments} for {sample_count} samples of {segment_samples} per segment"
            ),
        ));
    }
    let name = r.name_and_track_room(name_len, track_count, TRACK_ENTRY)?;
    let mut tracks = Vec::with_capacity(track_count);
    for i in 0..track_count {
        let e = r.take(4, "track table")?;
        let (kind, format, flags, reserved) = (e[0], e[1], e[2], e[3]);
        let what = || format!("track {i}");
        let kind = match kind {
            0 => TrackKind::Translation,
            1 => TrackKind::Rotation,
            2 => TrackKind::Scale,
            k => return Err(invalid(what(), format!("kind {k}"))),
        };
        let format = match format {
            0 => TrackFormat::Constant,
            1 => TrackFormat::Segmented,
            2 => TrackFormat::Keyed,
            f => return Err(invalid(what(), format!("format {f}"))),
        };
        let cubic = reserved == 1 && format == TrackFormat::Keyed;
        if (reserved != 0 && !cubic) || flags & !(STEP_FLAG | BASIS_FLAG | 3) != 0 {
            return Err(invalid(what(), "reserved bits set"));
        }
        let joint = r.u32("track table")?;
        let mut min = [0.0f32; 4];
        for v in &mut min {
            *v = r.f32("track table")?;
        }
        let mut extent = [0.0f32; 3];
        for v in &mut extent {
            *v = r.f32("track table")?;
        }
        let mut basis = Quat::IDENTITY;
        if flags & BASIS_FLAG != 0 {
            let mut q = [0.0f32; 4];
            for v in &mut q {
                *v = r.f32("track table")?;
            }
            basis = Quat::from_array(q);
            if !(basis.is_finite() && (basis.length() - 1.0).abs() <= 1e-3)
                || format != TrackFormat::Segmented
            {
                return Err(invalid(what(), "basis is not a unit quaternion"));
            }
        }
        let (mut key_count, mut key_offset) = (0, 0);
        if format == TrackFormat::Keyed {
            key_count = r.u32("track table")?;
            key_offset = r.u32("track table")?;
            if key_count == 0 || (cubic && flags & STEP_FLAG != 0) {
                return Err(invalid(
                    what(),
                    "keyed track without keys or both STEP and cubic",
                ));
            }
        }
        if joint >= joint_count {
            return Err(invalid(
                what(),
                format!("joint {joint} ≥ joint count {joint_count}"),
            ));
        }
        if !min.iter().chain(&extent).all(|v| v.is_finite()) || extent.iter().any(|&e| e < 0.0) {
            return Err(invalid(
                what(),
                "range is not finite or has a negative extent",
            ));
        }
        tracks.push(TrackDesc {
            kind,
            format,
            dropped: flags & 3,
            step: flags & STEP_FLAG != 0,
            joint,
            min,
            extent,
            basis,
            cubic,
            key_count,
            key_offset,
        });
    }
    let weights = r.weight_table(weight_count)?;
    let segment_table = r.at;
    r.take(4 * segment_total as usize, "segment table")?;
    let data_start = r.at;
    r.take(data_len, "data block")?;
    if r.at != bytes.len() {
        return Err(invalid(
            "buffer",
            format!("{} trailing bytes", bytes.len() - r.at),
        ));
    }
    check_weights(&weights, sample_count, data_len)?;
    let data = &bytes[data_start..data_start + data_len];
    // Every segment: its offset is where the previous one ended, every header is valid and
    // every key lies in the block.
    let keys_end = data_len - DATA_PADDING;
    let mut expected_at = 0usize;
    for s in 0..segment_total {
        let at = segment_table + 4 * s as usize;
        let offset =
            u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as usize;
        let what = || format!("segment {s}");
        if offset != expected_at {
            return Err(invalid(
                what(),
                format!("offset {offset}, expected {expected_at}"),
            ));
        }
        let seg = Segment::new(s, segment_samples, segment_total, sample_count);
        let mut cur = offset;
        for (i, t) in tracks.iter().enumerate() {
            if t.format != TrackFormat::Segmented {
                continue;
            }
            let what = || format!("segment {s}, track {i}");
            let flags = *data
                .get(cur)
                .filter(|_| cur < keys_end)
                .ok_or_else(|| invalid(what(), "header runs past the data block"))?;
            cur += 1;
            let stride = if flags & STRIDE_FLAG != 0 {
                if cur >= keys_end {
                    return Err(invalid(what(), "stride runs past the data block"));
                }
                cur += 1;
                let stride = data[cur - 1] as u32;
                if stride == 1 {
                    return Err(invalid(what(), "stride 1 stored"));
                }
                stride
            } else {
                1
            };
            let bits = flags & BITS_MASK;
            let has_range = flags & RANGE_FLAG != 0;
            let adaptive = flags & ADAPTIVE_FLAG != 0;
            if !((1..=super::encode::MAX_BITS).contains(&bits) || bits == RAW_BITS) {
                return Err(invalid(what(), format!("{bits} bits per component")));
            }
            if bits == RAW_BITS && (has_range || adaptive) {
                return Err(invalid(
                    what(),
                    "raw keys with a sub-range or adaptive bits",
                ));
            }
            if stride == 0 || stride > segment_samples {
                return Err(invalid(what(), format!("stride {stride}")));
            }
            if has_range {
                if cur + 6 > keys_end {
                    return Err(invalid(what(), "sub-range runs past the data block"));
                }
                let r = &data[cur..cur + 6];
                if (0..3).any(|c| r[c] as u32 + r[3 + c] as u32 > 255) {
                    return Err(invalid(what(), "sub-range beyond the track's range"));
                }
                cur += 6;
            }
            let keys = seg.keys(stride);
            let range = has_range.then(|| {
                let mut r = [0u8; 6];
                r.copy_from_slice(&data[cur - 6..cur]);
                r
            });
            let len = key_bytes(t.kind, bits, component_bits(t, bits, range, adaptive), keys);
            if cur + len > keys_end {
                return Err(invalid(what(), "keys run past the data block"));
            }
            if bits == RAW_BITS && !finite_f32s(&data[cur..cur + len]) {
                return Err(invalid(what(), "raw key is not finite"));
            }
            cur += len;
        }
        expected_at = cur;
    }
    // Keyed tracks follow the segments: finite, non-decreasing times and finite values.
    for (i, t) in tracks.iter().enumerate() {
        if t.format != TrackFormat::Keyed {
            continue;
        }
        let start = t.key_offset as usize;
        let len = keyed_bytes(t.kind, t.cubic, t.key_count);
        let what = || format!("track {i}");
        if start < expected_at || start.checked_add(len).is_none_or(|e| e > keys_end) {
            return Err(invalid(what(), "keys lie outside the keyed block"));
        }
        let region = &data[start..start + len];
        if !finite_f32s(region) {
            return Err(invalid(what(), "key is not finite"));
        }
        let times = &region[..4 * t.key_count as usize];
        let mut previous = f32::NEG_INFINITY;
        for c in times.chunks_exact(4) {
            let time = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            if time < previous {
                return Err(invalid(what(), "key times decrease"));
            }
            previous = time;
        }
    }
    // Weight samples follow the segments and must be finite.
    for (i, w) in weights.iter().enumerate() {
        let start = w.data_offset as usize;
        if start < expected_at {
            return Err(invalid(
                format!("weight track {i}"),
                "samples overlap the segments",
            ));
        }
        let end = start + w.width as usize * sample_count as usize * 4;
        if !finite_f32s(&data[start..end]) {
            return Err(invalid(format!("weight track {i}"), "weight is not finite"));
        }
    }
    Ok(CompressedClip {
        name,
        duration_secs,
        sample_rate_hz,
        sample_count,
        joint_count,
        segment_samples,
        segment_count: segment_total,
        tracks,
        weights,
        segment_table,
        data_start,
        data_len,
        bytes: shared,
    })
}

/// Packs values LSB first into bytes.
#[derive(Default)]
pub(crate) struct BitWriter {
    bytes: Vec<u8>,
    bit: usize,
}

impl BitWriter {
    /// Appends the low `bits` bits of `value`.
    pub(crate) fn put(&mut self, value: u32, bits: u32) {
        for b in 0..bits {
            if self.bit.is_multiple_of(8) {
                self.bytes.push(0);
            }
            if (value >> b) & 1 == 1 {
                let last = self.bytes.len() - 1;
                self.bytes[last] |= 1 << (self.bit % 8);
            }
            self.bit += 1;
        }
    }
    /// The packed bytes (the last one zero-filled).
    pub(crate) fn finish(self) -> Vec<u8> {
        self.bytes
    }
}
