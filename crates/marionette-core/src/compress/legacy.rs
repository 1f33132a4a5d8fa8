//! Buffers of versions 1 and 2, converted on read into the current layout.
//!
//! Version 2 (version 1 is version 2 without the STEP flag) has a 48-byte header (version 3's
//! without the segment fields), 48-byte track entries (kind u8, format u8 — 0 constant,
//! 1 quantized, 2 raw —, bits u8, flags u8, joint u32, stride u32, key count u32, data offset
//! u32, min 4×f32, extent 3×f32), 12-byte weight entries and one data block. A quantized
//! track holds `key_count` keys at `min(k × stride, N − 1)`, bit-packed over the whole clip
//! against one range per track. That is version 3 with segments of a multiple of every
//! stride, each key copied bit for bit, no sub-ranges: samples decode to the same values.

use super::buffer::{
    check_common, check_weights, invalid, keys_for_stride, segment_count, write_bytes, BitWriter,
    Common, FormatError, Parts, Reader, DATA_PADDING, MAX_SEGMENT_SAMPLES, STEP_FLAG,
};
use super::{
    put_segment_header, Segment, TrackDesc, TrackFormat, TrackKind, WeightTrackDesc, RAW_BITS,
};
use glam::Vec4;

const HEADER: usize = 48;
const TRACK_ENTRY: usize = 48;

/// One track of a version-1/2 buffer.
struct OldTrack {
    desc: TrackDesc,
    /// 0 constant, 1 quantized, 2 raw.
    format: u8,
    bits: u8,
    stride: u32,
    data_offset: u32,
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Reads and validates a version-1 or version-2 buffer (envelope already checked) and
/// returns the same clip as a version-3 buffer.
pub(crate) fn read(bytes: &[u8]) -> Result<Vec<u8>, FormatError> {
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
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
    check_common(&common)?;
    let n = common.sample_count;
    if data_len < DATA_PADDING {
        return Err(invalid(
            "data block",
            format!("{data_len} bytes, below the padding"),
        ));
    }
    let name = r.name_and_track_room(name_len, track_count, TRACK_ENTRY)?;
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
        if format > 2 {
            return Err(invalid(what(), format!("format {format}")));
        }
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
        if joint >= common.joint_count {
            return Err(invalid(
                what(),
                format!("joint {joint} ≥ joint count {}", common.joint_count),
            ));
        }
        if dropped > 3 {
            return Err(invalid(what(), format!("dropped component {dropped}")));
        }
        if !min.iter().chain(&extent).all(|v| v.is_finite()) || extent.iter().any(|&e| e < 0.0) {
            return Err(invalid(
                what(),
                "range is not finite or has a negative extent",
            ));
        }
        let key_bytes = if format == 0 {
            if key_count != 1 || bits != 0 {
                return Err(invalid(what(), "constant with keys or bits"));
            }
            0
        } else {
            if stride == 0 || stride > MAX_SEGMENT_SAMPLES {
                return Err(invalid(what(), format!("stride {stride}")));
            }
            if key_count != keys_for_stride(n, stride) {
                return Err(invalid(
                    what(),
                    format!("{key_count} keys for {n} samples at stride {stride}"),
                ));
            }
            if format == 1 {
                if !(1..=super::encode::MAX_BITS).contains(&bits) {
                    return Err(invalid(what(), format!("{bits} bits per component")));
                }
                (key_count as usize * 3 * bits as usize).div_ceil(8)
            } else {
                if bits != 32 {
                    return Err(invalid(what(), format!("raw with {bits} bits")));
                }
                key_count as usize * if kind == TrackKind::Rotation { 16 } else { 12 }
            }
        };
        let end = (data_offset as usize).checked_add(key_bytes);
        if end.is_none_or(|e| e + DATA_PADDING > data_len) {
            return Err(invalid(what(), "keys run past the data block"));
        }
        let mut desc = TrackDesc {
            kind,
            format: if format == 0 {
                TrackFormat::Constant
            } else {
                TrackFormat::Segmented
            },
            dropped: if format == 1 { dropped } else { 0 },
            step,
            joint,
            min,
            extent,
            basis: glam::Quat::IDENTITY,
            cubic: false,
            key_count: 0,
            key_offset: 0,
        };
        if format == 0 && kind == TrackKind::Rotation {
            // Version 2 normalized constant rotations when sampling.
            desc.min = Vec4::from_array(min).normalize().to_array();
        }
        if format == 2 {
            desc.min = [0.0; 4];
            desc.extent = [0.0; 3];
        }
        tracks.push(OldTrack {
            desc,
            format,
            bits,
            stride,
            data_offset,
        });
    }
    let weights = r.weight_table(weight_count)?;
    check_weights(&weights, n, data_len)?;
    let data_start = r.at;
    r.take(data_len, "data block")?;
    if r.at != bytes.len() {
        return Err(invalid(
            "buffer",
            format!("{} trailing bytes", bytes.len() - r.at),
        ));
    }
    let old = &bytes[data_start..data_start + data_len];

    // Segments of the largest multiple of every stride that fits.
    let lcm = tracks
        .iter()
        .filter(|t| t.format != 0)
        .try_fold(1u32, |acc, t| {
            let l = acc / gcd(acc, t.stride) * t.stride;
            (l <= MAX_SEGMENT_SAMPLES).then_some(l)
        })
        .ok_or_else(|| invalid("key strides", "no common segment length up to 255"))?;
    let segment_samples = MAX_SEGMENT_SAMPLES / lcm * lcm;
    let segments = segment_count(n, segment_samples);
    let mut data = Vec::new();
    let mut segment_offsets = Vec::with_capacity(segments as usize);
    for s in 0..segments {
        segment_offsets.push(data.len() as u32);
        let seg = Segment::new(s, segment_samples, segments, n);
        for t in tracks.iter().filter(|t| t.format != 0) {
            let first = seg.start / t.stride;
            let keys = seg.keys(t.stride);
            if t.format == 1 {
                put_segment_header(&mut data, t.bits, t.stride, None, false);
                let per_key = 3 * t.bits as usize;
                let mut w = BitWriter::default();
                for k in first..first + keys {
                    let base = t.data_offset as usize * 8 + k as usize * per_key;
                    for b in 0..per_key {
                        let bit = base + b;
                        w.put(((old[bit >> 3] >> (bit & 7)) & 1) as u32, 1);
                    }
                }
                data.extend_from_slice(&w.finish());
            } else {
                put_segment_header(&mut data, RAW_BITS, t.stride, None, false);
                let width = if t.desc.kind == TrackKind::Rotation {
                    16
                } else {
                    12
                };
                let start = t.data_offset as usize + first as usize * width;
                data.extend_from_slice(&old[start..start + keys as usize * width]);
            }
        }
    }
    let mut new_weights = Vec::with_capacity(weights.len());
    for w in &weights {
        let start = w.data_offset as usize;
        let len = w.width as usize * n as usize * 4;
        new_weights.push(WeightTrackDesc {
            data_offset: data.len() as u32,
            ..*w
        });
        data.extend_from_slice(&old[start..start + len]);
    }
    let descs: Vec<TrackDesc> = tracks.iter().map(|t| t.desc).collect();
    Ok(write_bytes(&Parts {
        name: &name,
        duration_secs: common.duration_secs,
        sample_rate_hz: common.sample_rate_hz,
        sample_count: n,
        joint_count: common.joint_count,
        segment_samples,
        tracks: &descs,
        weights: &new_weights,
        segment_offsets: &segment_offsets,
        data: &data,
    }))
}
