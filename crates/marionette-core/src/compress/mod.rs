//! Error-bounded clip compression, measured the way ACL measures it.
//!
//! [`compress`] turns any [`Clip`](crate::Clip) of a [`Skeleton`](crate::Skeleton) into a
//! [`CompressedClip`]: one versioned, checksummed byte buffer that is the only thing shared
//! between the compressor and the decompressor ([`CompressedClip::as_bytes`] /
//! [`CompressedClip::from_bytes`]; layout in `buffer.rs`, versions in [`BufferVersion`]).
//! Sampling a compressed clip ([`DecompressionJob`]) reads it in place, costs the same
//! forward, backward and at random times (the segment index comes from the time: no
//! cursor, no key search, except over the own keys of a keyed track), and allocates nothing:
//! the caller owns the output pose.
//!
//! ## Pipeline
//! 1. **Uniform resampling on a grid that tracks the raw clip.** The grid rate is the clip's
//!    frame rate ([`Clip::frame_rate_hz`](crate::Clip::frame_rate_hz)), else the coarsest
//!    integer rate (≤ 240 Hz) whose grid holds every key time, else
//!    [`CompressionSettings::resample_rate_hz`], adjusted to end exactly at the duration; it is
//!    doubled while resampling alone errs by more than a quarter of the threshold at the
//!    evaluation times (below). LINEAR keys on the grid are exact between samples; STEP tracks
//!    are stored as STEP; CUBICSPLINE gets a finer grid. See docs/COMPRESSION.md.
//! 2. **Default and constant stripping.** A joint track whose every sample equals the rest
//!    pose (within a small share of the error budget) is dropped: like an absent track in a
//!    raw clip, the output keeps the rest pose the caller filled in. A track that never moves
//!    is stored once, in full precision.
//! 3. **Range reduction and quantization, per segment.** Every animated track has a range
//!    (per component, in its principal-axes basis) over the clip; the grid is cut into
//!    segments of [`SEGMENT_SAMPLES`] samples, and in each a track stores keys at its own
//!    bit rate (1–24 bits for the widest component, fewer for narrower ones, or raw `f32`),
//!    key stride (key removal: every `stride`-th sample, interpolated in between) and
//!    optional 8-bit sub-range. Rotations drop one component (the one with the largest
//!    minimum magnitude over the track, made non-negative by `q ≡ −q`, rebuilt as
//!    `sqrt(1 − x² − y² − z²)`).
//! 4. **Bit rate per track and segment against an error bound.** Each track gets a share of
//!    the threshold from the hierarchy (its contribution to the farthest virtual vertex below
//!    it: `angle × reach` for rotations, `|Δt|` for translations, `|Δs| × reach` for scales),
//!    and each segment the cheapest keys that keep the contribution within it.
//! 5. **Verification, repair and relaxation.** The full object-space error (below) is
//!    computed through the decoder's own arithmetic; while some vertex is over the threshold,
//!    the segment of the track on its chain with the largest contribution gets half the
//!    budget; then each segment's budget is doubled where the error allows. Where a track's
//!    source keys are fewer bytes than its segments, they are stored instead (a keyed track)
//!    if the clip still meets the threshold.
//!
//! ## Error metric (ACL's)
//! For every joint `j` and every evaluation time — the raw clip's key times, the grid
//! samples, and a quarter, half and three quarters of the way between consecutive ones of
//! each — three virtual vertices sit at
//! [`shell_distance_cm`](CompressionSettings::shell_distance_cm) along the joint's local
//! x, y and z axes. Both poses go through the whole hierarchy to object (model) space, and
//! the error of `(sample, joint)` is the largest distance between a vertex's raw and
//! compressed positions. [`ErrorStats`] reports the maximum, the 99th percentile and the
//! share of `(sample, joint)` pairs at or under the threshold, in centimetres. (ACL's
//! `qvvf_transform_error_metric` uses two vertices; three is at least as strict.)
//!
//! ## Units
//! Error and shell distances are given in **centimetres**; clips are in their asset's units.
//! [`CompressionSettings::units_per_cm`] says how many asset units make one centimetre:
//! [`UNITS_PER_CM_METRES`] (0.01) for glTF, [`UNITS_PER_CM_CENTIMETRES`] (1) for
//! centimetre BVH files such as `pirouette.bvh`, [`UNITS_PER_CM_CMU`] (`0.45 / 2.54` ≈
//! 0.177) for CMU BVH takes, whose unit is `inch / 0.45`.
//!
//! ## Limits
//! Morph-weight tracks are carried as raw `f32` at every sample (no vertex metric applies to
//! them). The decompressor writes only the tracks the clip animates, so fill the output with
//! the rest pose first ([`crate::Model::rest_local`]), as for [`crate::SamplingJob`].

mod buffer;
mod container;
mod encode;
mod lanes;
mod legacy;
mod sampler;
mod shared;
mod units;
pub(crate) use encode::{shell, vertex_error};
#[cfg(test)]
mod tests;

pub use buffer::{BufferVersion, FormatError, MAX_SEGMENT_SAMPLES};
pub use container::{
    source_key_bytes, CompressModelError, CompressedAsset, ContainerClip, ContainerError,
    ContainerInfo, ContainerVersion, BUFFER_ALIGN, CONTAINER_EXTENSION, CONTAINER_MAGIC,
    CONTAINER_VERSION, MAX_DECODED_BYTES,
};
pub use encode::{
    compress, measure_error, CompressionReport, ErrorEvaluator, ErrorStats, MAX_SAMPLES,
    SEGMENT_SAMPLES,
};
pub use sampler::{CompressedCursor, CompressedSampler, CompressedSamplingJob};
pub use shared::SharedBytes;
pub use units::{guess_units, UnitGuess, ASSUMED_FIGURE_CM, UNIT_CONVENTIONS};

use crate::local_to_model::{check_len, JobError};
use crate::transform::Transform;
use glam::{Quat, Vec3, Vec4};

/// Asset units per centimetre for assets in metres (glTF).
pub const UNITS_PER_CM_METRES: f32 = 0.01;
/// Asset units per centimetre for assets in centimetres.
pub const UNITS_PER_CM_CENTIMETRES: f32 = 1.0;
/// Asset units per centimetre for CMU motion-capture takes (unit = `inch / 0.45`).
pub const UNITS_PER_CM_CMU: f32 = 0.45 / 2.54;

/// Compression settings. Every field has a unit; [`Default`] is ACL's defaults for an asset
/// in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompressionSettings {
    /// Distance of the virtual vertices from every joint, **centimetres** (> 0; ACL: 3 cm).
    pub shell_distance_cm: f32,
    /// Largest allowed displacement of any virtual vertex, **centimetres** (> 0; ACL: 0.01 cm).
    pub error_threshold_cm: f32,
    /// How many of the asset's units make one centimetre (> 0): 0.01 for metres, 1 for
    /// centimetres, [`UNITS_PER_CM_CMU`] for CMU BVH takes.
    pub units_per_cm: f32,
    /// Sample rate for clips without a frame rate, **Hz** (> 0; default 30).
    pub resample_rate_hz: f32,
    /// Largest key stride key reduction may use, **samples** (1 to 64; 1 disables it;
    /// default 8).
    pub max_key_stride: u32,
}

impl Default for CompressionSettings {
    fn default() -> Self {
        CompressionSettings {
            shell_distance_cm: 3.0,
            error_threshold_cm: 0.01,
            units_per_cm: UNITS_PER_CM_METRES,
            resample_rate_hz: 30.0,
            max_key_stride: 8,
        }
    }
}

/// Why settings, input or a job were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompressError {
    #[error("compression settings: {field} = {value} is invalid ({rule})")]
    /// A [`CompressionSettings`] field is out of range.
    Settings {
        /// The field's name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    #[error("clip '{clip}': {reason}")]
    /// The clip cannot be compressed (bad duration, too many samples, inconsistent morph track widths).
    Clip {
        /// The clip's name.
        clip: String,
        /// What is wrong with it.
        reason: String,
    },
    #[error(transparent)]
    /// A buffer is too small or an argument is invalid.
    Job(#[from] JobError),
    #[error(transparent)]
    /// The compressed buffer is invalid.
    Format(#[from] FormatError),
}

impl CompressionSettings {
    /// True when every field is within its documented range.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.validate().is_ok()
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), CompressError> {
        let positive = |field, value: f32| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(CompressError::Settings {
                    field,
                    value: value as f64,
                    rule: "must be finite and > 0",
                })
            }
        };
        positive("shell_distance_cm", self.shell_distance_cm)?;
        positive("error_threshold_cm", self.error_threshold_cm)?;
        positive("units_per_cm", self.units_per_cm)?;
        positive("resample_rate_hz", self.resample_rate_hz)?;
        if !(1..=64).contains(&self.max_key_stride) {
            return Err(CompressError::Settings {
                field: "max_key_stride",
                value: self.max_key_stride as f64,
                rule: "must be 1 to 64",
            });
        }
        Ok(())
    }

    /// Shell distance in asset units.
    #[must_use]
    pub fn shell_units(&self) -> f32 {
        self.shell_distance_cm * self.units_per_cm
    }

    /// Error threshold in asset units.
    #[must_use]
    pub fn threshold_units(&self) -> f32 {
        self.error_threshold_cm * self.units_per_cm
    }
}

/// Which joint property a compressed track drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackKind {
    /// The joint's local translation.
    Translation = 0,
    /// The joint's local rotation.
    Rotation = 1,
    /// The joint's local scale.
    Scale = 2,
}

/// How a compressed track stores its values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackFormat {
    /// One full-precision value (`min` holds it; rotations as x, y, z, w).
    Constant = 0,
    /// Keys in every segment, each segment with its own bit rate (1–24 bits per component,
    /// or raw `f32`), key stride and optional sub-range of the track's range.
    Segmented = 1,
    /// The source's own keys, where they are smaller than the grid: `key_count` times and
    /// their values as `f32` (CUBICSPLINE: in-tangent, value, out-tangent per key), sampled as
    /// the source is (a binary search over the track's own key times).
    Keyed = 2,
}

/// One joint track of a compressed clip (a row of the buffer's track table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackDesc {
    /// Which joint property the track drives.
    pub kind: TrackKind,
    /// How the values are stored.
    pub format: TrackFormat,
    /// Rotation: the dropped component (0 = x … 3 = w), rebuilt as non-negative.
    pub dropped: u8,
    /// STEP track: each key holds until the next one (the source track was STEP and the grid
    /// holds all its keys); otherwise keys are interpolated (lerp, shortest-path slerp).
    pub step: bool,
    /// Joint index.
    pub joint: u32,
    /// Range minimum per stored component (constants: the value, rotations as x, y, z, w).
    pub min: [f32; 4],
    /// Range extent per stored component (`max − min`, ≥ 0).
    pub extent: [f32; 3],
    /// Rotation of the frame the range is measured in (identity: the components as they
    /// are): a key decodes to `basis · (min + extent ⊙ x)`, so that a track moving along one
    /// direction (a hinge) spends bits on that direction only.
    pub basis: Quat,
    /// [`TrackFormat::Keyed`]: the source's keys are CUBICSPLINE (else STEP when `step`,
    /// else LINEAR).
    pub cubic: bool,
    /// [`TrackFormat::Keyed`]: number of keys (≥ 1; 0 otherwise).
    pub key_count: u32,
    /// [`TrackFormat::Keyed`]: byte offset of the key times in the data block (the values
    /// follow them).
    pub key_offset: u32,
}

/// A morph-weight track of a compressed clip: raw `f32`, `width` values per sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightTrackDesc {
    /// Morph slot index.
    pub slot: u32,
    /// Weights per sample.
    pub width: u32,
    /// Byte offset of the samples in the data block.
    pub data_offset: u32,
}

/// A compressed clip: the validated buffer plus its decoded tables. Immutable, `Send + Sync`.
#[derive(Clone, Debug)]
pub struct CompressedClip {
    bytes: shared::ByteRange,
    name: String,
    duration_secs: f32,
    sample_rate_hz: f32,
    sample_count: u32,
    joint_count: u32,
    segment_samples: u32,
    segment_count: u32,
    tracks: Vec<TrackDesc>,
    weights: Vec<WeightTrackDesc>,
    /// Start of the segment offset table (`segment_count` × u32) in `bytes`.
    segment_table: usize,
    /// Start of the data block in `bytes`.
    data_start: usize,
    /// Length of the data block (including its read padding).
    data_len: usize,
}

impl CompressedClip {
    /// The clip's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Duration, seconds.
    #[must_use]
    pub fn duration_secs(&self) -> f32 {
        self.duration_secs
    }

    /// Rate of the uniform sample grid, Hz.
    #[must_use]
    pub fn sample_rate_hz(&self) -> f32 {
        self.sample_rate_hz
    }

    /// Samples on the grid (frames + 1).
    #[must_use]
    pub fn sample_count(&self) -> u32 {
        self.sample_count
    }

    /// Grid samples per segment (the last segment also holds the final sample).
    #[must_use]
    pub fn segment_samples(&self) -> u32 {
        self.segment_samples
    }

    /// Segments of the clip (≥ 1).
    #[must_use]
    pub fn segment_count(&self) -> u32 {
        self.segment_count
    }

    /// Joints of the skeleton the clip was compressed for (the output pose's minimum length).
    #[must_use]
    pub fn joint_count(&self) -> u32 {
        self.joint_count
    }

    /// The joint tracks (default-pose tracks are absent).
    #[must_use]
    pub fn tracks(&self) -> &[TrackDesc] {
        &self.tracks
    }

    /// The morph-weight tracks.
    #[must_use]
    pub fn weight_tracks(&self) -> &[WeightTrackDesc] {
        &self.weights
    }

    /// The whole versioned buffer (what [`CompressedClip::from_bytes`] reads back). Buffers
    /// of older versions are converted on read: this is always the current version.
    #[must_use]
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.as_slice()
    }

    /// Size of the buffer, bytes.
    #[must_use]
    pub fn size_bytes(&self) -> usize {
        self.as_bytes().len()
    }

    fn data(&self) -> &[u8] {
        &self.as_bytes()[self.data_start..self.data_start + self.data_len]
    }

    /// Byte offset of segment `s` in the data block.
    #[inline]
    fn segment_offset(&self, s: u32) -> usize {
        let at = self.segment_table + 4 * s as usize;
        let b = &self.as_bytes()[at..at + 4];
        u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize
    }

    /// Sampling position for `time`: `(sample index as f32)`, clamped to the grid.
    #[inline]
    fn grid_position(&self, time: f32) -> f32 {
        let last = (self.sample_count - 1) as f32;
        (time.clamp(0.0, self.duration_secs) * self.sample_rate_hz).clamp(0.0, last)
    }

    /// Geometry of segment `s`.
    #[inline]
    fn segment(&self, s: u32) -> Segment {
        Segment::new(
            s,
            self.segment_samples,
            self.segment_count,
            self.sample_count,
        )
    }

    /// Writes every joint track at `time` into `local` (no checks: see [`DecompressionJob`]).
    fn sample_kernel(&self, time: f32, local: &mut [Transform]) {
        let pos = self.grid_position(time);
        let data = self.data();
        let s = ((pos / self.segment_samples as f32) as u32).min(self.segment_count - 1);
        let here = self.segment(s);
        let offset = pos - here.start as f32;
        let next = (!here.last).then(|| self.segment(s + 1));
        let mut a = self.segment_offset(s);
        let mut b = if next.is_some() {
            self.segment_offset(s + 1)
        } else {
            0
        };
        for desc in &self.tracks {
            let out = &mut local[desc.joint as usize];
            let value = if desc.format == TrackFormat::Constant {
                Vec4::from_array(desc.min)
            } else if desc.format == TrackFormat::Keyed {
                sample_keyed(desc, data, time)
            } else {
                let cur = SegKeys::parse(desc, data, a, &here);
                a = cur.end;
                let following = next.as_ref().map(|n| {
                    let k = SegKeys::parse(desc, data, b, n);
                    b = k.end;
                    k
                });
                sample_segment(desc, data, &cur, &here, following.as_ref(), data, offset)
            };
            match desc.kind {
                TrackKind::Rotation => out.rotation = Quat::from_vec4(value),
                TrackKind::Translation => out.translation = value.truncate(),
                TrackKind::Scale => out.scale = value.truncate(),
            }
        }
    }

    fn sample_weights_kernel(&self, time: f32, weights: &mut [f32], offsets: &[u32]) {
        let pos = self.grid_position(time);
        let data = self.data();
        let i0 = pos.floor() as usize;
        let i1 = (i0 + 1).min(self.sample_count as usize - 1);
        let alpha = pos - i0 as f32;
        for w in &self.weights {
            let width = w.width as usize;
            let base = w.data_offset as usize;
            let out_at = offsets[w.slot as usize] as usize;
            for c in 0..width {
                let a = read_f32(data, base + 4 * (i0 * width + c));
                let b = read_f32(data, base + 4 * (i1 * width + c));
                weights[out_at + c] = a + (b - a) * alpha;
            }
        }
    }
}

/// Samples a [`CompressedClip`] at a clip-local time into a caller-owned pose (and morph
/// weights). Same cost forward, backward and at random; allocates nothing.
///
/// Joints the clip does not animate keep the values already in `local`: fill it with the
/// rest pose first. Times outside `[0, duration]` hold the first/last sample.
pub struct DecompressionJob<'a> {
    /// The compressed clip to sample.
    pub clip: &'a CompressedClip,
    /// Clip-local time, seconds. Must be finite.
    pub time: f32,
    /// Output local pose, at least [`CompressedClip::joint_count`] transforms.
    pub local: &'a mut [Transform],
    /// Output morph weights laid out by `weight_offsets` (may be empty when the clip has
    /// no weight tracks).
    pub weights: &'a mut [f32],
    /// Offset of each morph slot in `weights`.
    pub weight_offsets: &'a [u32],
}

impl DecompressionJob<'_> {
    /// Checks the time and the output sizes.
    pub fn validate(&self) -> Result<(), JobError> {
        if !self.time.is_finite() {
            return Err(JobError::Invalid {
                what: "decompression time",
                reason: format!("{} is not finite", self.time),
            });
        }
        check_len(
            "decompression output pose",
            self.clip.joint_count as usize,
            self.local.len(),
        )?;
        for w in &self.clip.weights {
            let Some(&offset) = self.weight_offsets.get(w.slot as usize) else {
                return Err(JobError::Invalid {
                    what: "decompression weight offsets",
                    reason: format!("no offset for morph slot {}", w.slot),
                });
            };
            check_len(
                "decompression output weights",
                offset as usize + w.width as usize,
                self.weights.len(),
            )?;
        }
        Ok(())
    }

    /// Validates, then samples.
    pub fn run(&mut self) -> Result<(), JobError> {
        self.validate()?;
        self.clip.sample_kernel(self.time, self.local);
        if !self.clip.weights.is_empty() {
            self.clip
                .sample_weights_kernel(self.time, self.weights, self.weight_offsets);
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Segments and key decoding, shared by the decompressor and the compressor.

/// Bits-per-component value that marks raw `f32` keys in a segment header.
pub(crate) const RAW_BITS: u8 = 31;
/// Flag in a segment header's first byte: a sub-range (6 bytes) follows the header.
pub(crate) const RANGE_FLAG: u8 = 0x80;
/// Flag in a segment header's first byte: the bit count is the widest component's; the
/// others have fewer bits, one less per halving of their extent (see [`component_bits`]).
pub(crate) const ADAPTIVE_FLAG: u8 = 0x40;
/// Flag in a segment header's first byte: a stride byte follows (else the stride is 1).
pub(crate) const STRIDE_FLAG: u8 = 0x20;
/// The bit count in a segment header's first byte.
pub(crate) const BITS_MASK: u8 = 0x1F;

/// Appends a segment header: flags and bit count, the stride if not 1, the sub-range.
pub(crate) fn put_segment_header(
    out: &mut Vec<u8>,
    bits: u8,
    stride: u32,
    range: Option<[u8; 6]>,
    adaptive: bool,
) {
    let mut flags = bits;
    if stride != 1 {
        flags |= STRIDE_FLAG;
    }
    if adaptive {
        flags |= ADAPTIVE_FLAG;
    }
    if range.is_some() {
        flags |= RANGE_FLAG;
    }
    out.push(flags);
    if stride != 1 {
        out.push(stride as u8);
    }
    if let Some(r) = range {
        out.extend_from_slice(&r);
    }
}

/// Which samples a segment owns: `[start, start + owned)`; the last one also owns the final
/// sample (its `owned` counts it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Segment {
    pub start: u32,
    pub owned: u32,
    pub last: bool,
}

impl Segment {
    #[inline]
    pub(crate) fn new(s: u32, segment_samples: u32, segment_count: u32, samples: u32) -> Segment {
        let start = s * segment_samples;
        let last = s + 1 >= segment_count;
        let owned = if last {
            samples - start
        } else {
            segment_samples
        };
        Segment { start, owned, last }
    }

    /// Keys a track with `stride` stores in this segment: every `stride`-th owned sample,
    /// plus the final sample in the last segment.
    #[inline]
    pub(crate) fn keys(&self, stride: u32) -> u32 {
        if self.last {
            buffer::keys_for_stride(self.owned, stride)
        } else {
            self.owned.div_ceil(stride)
        }
    }

    /// Segment-local sample index of key `k` at `stride`.
    #[inline]
    pub(crate) fn key_offset(&self, k: u32, stride: u32) -> u32 {
        (k * stride).min(self.owned - 1)
    }
}

/// One track's keys in one segment, as laid out in the data block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SegKeys {
    /// Bits of the widest component (1–24), or [`RAW_BITS`].
    pub bits: u8,
    /// Bits of each stored component (quantized keys; 0 = the middle of its range).
    pub comp_bits: [u8; 3],
    pub adaptive: bool,
    pub stride: u32,
    /// Sub-range in 1/255ths of the track range: min x, y, z, extent x, y, z (or none).
    pub range: Option<[u8; 6]>,
    pub key_count: u32,
    /// Byte offset of the first key.
    pub keys_at: usize,
    /// Byte offset just past the keys.
    pub end: usize,
}

/// Components stored per key: 3, or 4 for a raw rotation.
#[inline]
pub(crate) fn components(kind: TrackKind, bits: u8) -> usize {
    if bits == RAW_BITS && kind == TrackKind::Rotation {
        4
    } else {
        3
    }
}

/// Bits of each component: `bits` for all, or (adaptive) `bits` for the widest and one less
/// for every halving of a component's extent against the widest — the track's extent, times
/// the sub-range's share of it where there is one. About the same quantization step for
/// every component.
#[inline]
pub(crate) fn component_bits(
    desc: &TrackDesc,
    bits: u8,
    range: Option<[u8; 6]>,
    adaptive: bool,
) -> [u8; 3] {
    if !adaptive || bits == RAW_BITS {
        return [bits; 3];
    }
    // Each component's extent in the track's units: the sub-range's share of the track's
    // extent where there is one.
    // (Plain indexing, not `array::map`: this runs for every track of a segment a cursor
    // enters, and the maps were not inlined.)
    let mut e = desc.extent;
    if let Some(r) = range {
        for c in 0..3 {
            e[c] *= r[3 + c] as f32 / 255.0;
        }
    }
    let widest = e[0].max(e[1]).max(e[2]);
    let mut out = [0u8; 3];
    for c in 0..3 {
        out[c] = bits.saturating_sub(halvings(e[c], widest).min(255) as u8);
    }
    out
}

/// How many times `x` doubles and stays at or under `widest` (0–32; 32 for `x ≤ 0`): the
/// count of `j` in 1..=32 with `x · 2^j ≤ widest`. Doubling is exact in f32, so this is the
/// same number on every machine; read from the exponents for normal numbers (the loop
/// [`halvings_by_doubling`] is the reference and handles the rest).
#[inline]
pub(crate) fn halvings(x: f32, widest: f32) -> u32 {
    if x <= 0.0 {
        return 32;
    }
    if !(x.is_normal() && widest.is_normal() && widest > 0.0) {
        return halvings_by_doubling(x, widest);
    }
    let (bx, bw) = (x.to_bits(), widest.to_bits());
    let (ex, ew) = ((bx >> 23) as i32, (bw >> 23) as i32);
    let (mx, mw) = (bx & 0x7F_FFFF, bw & 0x7F_FFFF);
    // x · 2^j ≤ widest ⇔ (ex + j, mx) ≤ (ew, mw); `x · 2^j` overflows to infinity (never ≤
    // widest) past exponent 254, which `ew ≤ 254` already excludes.
    let j = ew - ex - i32::from(mx > mw);
    j.clamp(0, 32) as u32
}

/// The reference of [`halvings`]: doubling `x` until it passes `widest`.
pub(crate) fn halvings_by_doubling(x: f32, widest: f32) -> u32 {
    if x <= 0.0 {
        return 32;
    }
    let (mut k, mut y) = (0u32, x * 2.0);
    while k < 32 && y <= widest {
        k += 1;
        y *= 2.0;
    }
    k
}

/// Bytes of `keys` keys with `comp_bits` (or raw).
#[inline]
pub(crate) fn key_bytes(kind: TrackKind, bits: u8, comp_bits: [u8; 3], keys: u32) -> usize {
    if bits == RAW_BITS {
        keys as usize * components(kind, bits) * 4
    } else {
        let per_key: usize = comp_bits.iter().map(|&b| b as usize).sum();
        (keys as usize * per_key).div_ceil(8)
    }
}

impl SegKeys {
    /// Reads the header at `at` (validated when the buffer was read).
    #[inline]
    pub(crate) fn parse(desc: &TrackDesc, data: &[u8], at: usize, seg: &Segment) -> SegKeys {
        let flags = data[at];
        let bits = flags & BITS_MASK;
        let adaptive = flags & ADAPTIVE_FLAG != 0;
        let mut at = at + 1;
        let stride = if flags & STRIDE_FLAG != 0 {
            at += 1;
            data[at - 1] as u32
        } else {
            1
        };
        let (range, keys_at) = if flags & RANGE_FLAG != 0 {
            let mut r = [0u8; 6];
            r.copy_from_slice(&data[at..at + 6]);
            (Some(r), at + 6)
        } else {
            (None, at)
        };
        let key_count = seg.keys(stride);
        let comp_bits = component_bits(desc, bits, range, adaptive);
        SegKeys {
            bits,
            comp_bits,
            adaptive,
            stride,
            range,
            key_count,
            keys_at,
            end: keys_at + key_bytes(desc.kind, bits, comp_bits, key_count),
        }
    }
}

#[inline]
fn read_f32(data: &[u8], at: usize) -> f32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&data[at..at + 4]);
    f32::from_le_bytes(b)
}

/// Reads `bits` (≤ 25) bits at bit position `bit` (the data block has 4 bytes of padding).
#[inline]
fn read_bits(data: &[u8], bit: usize, bits: u32) -> u32 {
    let byte = bit >> 3;
    let mut b = [0u8; 4];
    b.copy_from_slice(&data[byte..byte + 4]);
    let word = u32::from_le_bytes(b);
    (word >> (bit & 7)) & ((1u32 << bits) - 1)
}

/// Key `k` of a track's segment: the value (rotations as a unit quaternion's x, y, z, w).
#[inline]
pub(crate) fn decode_key(desc: &TrackDesc, keys: &SegKeys, data: &[u8], k: u32) -> Vec4 {
    let comps = components(desc.kind, keys.bits);
    if keys.bits == RAW_BITS {
        let base = keys.keys_at + 4 * comps * k as usize;
        let mut v = [0.0f32; 4];
        for (c, out) in v.iter_mut().enumerate().take(comps) {
            *out = read_f32(data, base + 4 * c);
        }
        let v = Vec4::from_array(v);
        return if desc.kind == TrackKind::Rotation {
            v.normalize()
        } else {
            v
        };
    }
    let cb = keys.comp_bits;
    let per_key = cb[0] as usize + cb[1] as usize + cb[2] as usize;
    let mut bit = keys.keys_at * 8 + k as usize * per_key;
    let mut v = [0.0f32; 4];
    for (c, out) in v.iter_mut().enumerate().take(3) {
        let b = cb[c] as u32;
        let mut x = if b == 0 {
            0.5
        } else {
            read_bits(data, bit, b) as f32 * (1.0 / ((1u32 << b) - 1) as f32)
        };
        bit += b as usize;
        if let Some(r) = keys.range {
            x = r[c] as f32 / 255.0 + r[3 + c] as f32 / 255.0 * x;
        }
        *out = desc.min[c] + desc.extent[c] * x;
    }
    if desc.basis != Quat::IDENTITY {
        let c = desc.basis * Vec3::new(v[0], v[1], v[2]);
        v[0] = c.x;
        v[1] = c.y;
        v[2] = c.z;
    }
    if desc.kind != TrackKind::Rotation {
        return Vec4::from_array(v);
    }
    let (a, b, c) = (v[0], v[1], v[2]);
    let rebuilt = (1.0 - a * a - b * b - c * c).max(0.0).sqrt();
    let q = match desc.dropped {
        0 => Vec4::new(rebuilt, a, b, c),
        1 => Vec4::new(a, rebuilt, b, c),
        2 => Vec4::new(a, b, rebuilt, c),
        _ => Vec4::new(a, b, c, rebuilt),
    };
    q.normalize()
}

/// Components per value of a keyed track.
#[inline]
pub(crate) fn keyed_components(kind: TrackKind) -> usize {
    if kind == TrackKind::Rotation {
        4
    } else {
        3
    }
}

/// Bytes of a keyed track's times and values.
#[inline]
pub(crate) fn keyed_bytes(kind: TrackKind, cubic: bool, keys: u32) -> usize {
    let per_key = if cubic { 3 } else { 1 } * keyed_components(kind);
    keys as usize * 4 * (1 + per_key)
}

/// A keyed track at `time`: the source sampler's arithmetic (clamped to the first and last
/// key, the later key at equal times; lerp, shortest-path slerp or Hermite).
#[inline]
pub(crate) fn sample_keyed(desc: &TrackDesc, data: &[u8], time: f32) -> Vec4 {
    let n = desc.key_count as usize;
    let base = desc.key_offset as usize;
    let key_time = |k: usize| read_f32(data, base + 4 * k);
    let comps = keyed_components(desc.kind);
    let values = base + 4 * n;
    let value = |i: usize| {
        let at = values + 4 * comps * i;
        let mut v = [0.0f32; 4];
        for (c, out) in v.iter_mut().enumerate().take(comps) {
            *out = read_f32(data, at + 4 * c);
        }
        Vec4::from_array(v)
    };
    let (k, alpha) = if n < 2 || time <= key_time(0) {
        (0, 0.0)
    } else if time >= key_time(n - 1) {
        (n - 1, 0.0)
    } else {
        // key_time(lo) ≤ time < key_time(hi).
        let (mut lo, mut hi) = (0usize, n - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if key_time(mid) <= time {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (t0, t1) = (key_time(lo), key_time(lo + 1));
        (lo, (time - t0) / (t1 - t0))
    };
    if desc.step {
        return value(k);
    }
    if !desc.cubic {
        if alpha == 0.0 {
            return value(k);
        }
        return interpolate(desc.kind, value(k), value(k + 1), alpha);
    }
    if alpha == 0.0 {
        return value(3 * k + 1);
    }
    let dt = key_time(k + 1) - key_time(k);
    let s = alpha;
    let (s2, s3) = (s * s, s * s * s);
    let (h00, h10, h01, h11) = (
        2.0 * s3 - 3.0 * s2 + 1.0,
        s3 - 2.0 * s2 + s,
        -2.0 * s3 + 3.0 * s2,
        s3 - s2,
    );
    let v0 = value(3 * k + 1);
    let v = v0 * h00
        + value(3 * k + 2) * (h10 * dt)
        + value(3 * k + 4) * h01
        + value(3 * k + 3) * (h11 * dt);
    if desc.kind != TrackKind::Rotation {
        return v;
    }
    let len = v.length();
    if len > 0.0 && len.is_finite() {
        v / len
    } else {
        v0
    }
}

/// A STEP track holds key `k0` until the next key; a position within this share of a grid
/// interval before a key counts as on it (`time × rate` rounding).
pub(crate) const STEP_SNAP: f32 = 1e-4;

/// Interpolates two decoded values of a track (lerp, or the raw sampler's slerp: mocap has
/// keys far apart, where nlerp would leave the raw clip's path by centimetres).
#[inline]
pub(crate) fn interpolate(kind: TrackKind, a: Vec4, b: Vec4, alpha: f32) -> Vec4 {
    if kind == TrackKind::Rotation {
        Vec4::from(crate::sampling::slerp_shortest(
            Quat::from_vec4(a),
            Quat::from_vec4(b),
            alpha,
        ))
    } else {
        a + (b - a) * alpha
    }
}

/// A track's value at segment-local position `offset` of segment `seg` (keys `cur` in
/// `data`), interpolating towards the next segment's first key (`next` in `next_data`)
/// after the segment's last key.
#[inline]
pub(crate) fn sample_segment(
    desc: &TrackDesc,
    data: &[u8],
    cur: &SegKeys,
    seg: &Segment,
    next: Option<&SegKeys>,
    next_data: &[u8],
    offset: f32,
) -> Vec4 {
    let k0 = ((offset / cur.stride as f32) as u32).min(cur.key_count - 1);
    let p0 = seg.key_offset(k0, cur.stride) as f32;
    let (p1, in_next) = if k0 + 1 < cur.key_count {
        (seg.key_offset(k0 + 1, cur.stride) as f32, false)
    } else if let (false, Some(_)) = (seg.last, next) {
        (seg.owned as f32, true)
    } else {
        return decode_key(desc, cur, data, k0);
    };
    let mut alpha = ((offset - p0) / (p1 - p0)).clamp(0.0, 1.0);
    if desc.step {
        alpha = if alpha >= 1.0 - STEP_SNAP { 1.0 } else { 0.0 };
    }
    let second = || match (in_next, next) {
        (true, Some(n)) => decode_key(desc, n, next_data, 0),
        _ => decode_key(desc, cur, data, k0 + 1),
    };
    if alpha == 1.0 && desc.step {
        return second();
    }
    let a = decode_key(desc, cur, data, k0);
    if alpha == 0.0 {
        return a;
    }
    interpolate(desc.kind, a, second(), alpha)
}

#[cfg(test)]
mod unit_tests {
    use super::*;

    #[test]
    fn default_settings_are_acls_and_valid() {
        let s = CompressionSettings::default();
        assert!(s.is_valid());
        assert_eq!(s.shell_distance_cm, 3.0);
        assert_eq!(s.error_threshold_cm, 0.01);
        let bad = CompressionSettings {
            error_threshold_cm: 0.0,
            ..s
        };
        assert!(!bad.is_valid());
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("error_threshold_cm"));
        let bad = CompressionSettings {
            max_key_stride: 0,
            ..s
        };
        assert!(!bad.is_valid());
    }

    #[test]
    fn halvings_from_the_exponents_equal_the_doubling_loop() {
        let mut seed = 17u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            seed
        };
        let special = [
            0.0f32,
            -1.0,
            1e-40,
            f32::MIN_POSITIVE,
            1.0,
            2.0,
            3.0,
            0.5,
            f32::MAX,
            1e30,
            1e-30,
        ];
        for &x in &special {
            for &w in &special {
                assert_eq!(halvings(x, w), halvings_by_doubling(x, w), "{x} {w}");
            }
        }
        for _ in 0..200_000 {
            // Random bit patterns of positive finite floats, and near-equal pairs.
            let x = f32::from_bits(next() & 0x7F7F_FFFF);
            let w = if next() % 4 == 0 {
                f32::from_bits(x.to_bits().wrapping_add(next() % 5).min(0x7F7F_FFFF))
                    * [1.0, 2.0, 4.0, 0.5][(next() % 4) as usize]
            } else {
                f32::from_bits(next() & 0x7F7F_FFFF)
            };
            assert_eq!(halvings(x, w), halvings_by_doubling(x, w), "{x} {w}");
        }
    }

    #[test]
    fn segments_own_their_samples_and_the_last_one_the_final_sample() {
        // 10 samples in segments of 4: [0, 4), [4, 8), [8, 9] (the final sample 9 included).
        let segs: Vec<Segment> = (0..3).map(|s| Segment::new(s, 4, 3, 10)).collect();
        assert_eq!(
            segs[0],
            Segment {
                start: 0,
                owned: 4,
                last: false
            }
        );
        assert_eq!(
            segs[2],
            Segment {
                start: 8,
                owned: 2,
                last: true
            }
        );
        assert_eq!(segs[0].keys(4), 1);
        assert_eq!(segs[0].keys(3), 2); // offsets 0, 3
        assert_eq!(segs[2].keys(4), 2); // offsets 0 and the final 1
        assert_eq!(segs[2].key_offset(1, 4), 1);
        assert_eq!(Segment::new(0, 4, 1, 1).keys(1), 1);
    }
}
