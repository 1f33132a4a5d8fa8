//! Error-bounded clip compression, measured the way ACL measures it.
//!
//! [`compress`] turns any [`Clip`](crate::Clip) of a [`Skeleton`](crate::Skeleton) into a
//! [`CompressedClip`]: one versioned, checksummed byte buffer that is the only thing shared
//! between the compressor and the decompressor ([`CompressedClip::as_bytes`] /
//! [`CompressedClip::from_bytes`]). Sampling a compressed clip ([`DecompressionJob`]) costs
//! the same forward, backward and at random times (no cursor, no key search), and allocates
//! nothing: the caller owns the output pose.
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
//! 3. **Range reduction and quantization.** Every animated track is normalized to its own
//!    per-component `[min, min + extent]` and quantized to `bits` per component (1–24), or
//!    kept as raw `f32` where 24 bits are not enough. Rotations drop one component (a
//!    per-track *smallest-three*: the component with the largest minimum magnitude over the
//!    track is dropped, made non-negative by the `q ≡ −q` symmetry, and rebuilt as
//!    `sqrt(1 − x² − y² − z²)`); fixing it per track keeps range reduction possible, which
//!    per-sample smallest-three (a 2-bit index per key) would defeat.
//! 4. **Bit rate per track against an error bound.** Each track gets a share of the budget
//!    from the hierarchy (its contribution to the farthest virtual vertex below it:
//!    `angle × reach` for rotations, `|Δt|` for translations, `|Δs| × reach` for scales),
//!    and the cheapest (key stride, bit rate) that keeps its contribution under that share is
//!    chosen. **Key reduction**: a track may keep only every 2nd, 4th, … sample (`stride`),
//!    interpolating linearly between kept ones, when that is smaller at the same error.
//! 5. **Verification and repair.** The full object-space error (below) is computed at every
//!    sample through the decoder itself; while some vertex is over the threshold, the track
//!    on its chain with the largest contribution is refined (halved stride, then one more bit,
//!    then raw).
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
mod units;
pub(crate) use encode::{shell, vertex_error};
#[cfg(test)]
mod tests;

pub use buffer::FormatError;
pub use container::{
    source_key_bytes, CompressModelError, CompressedAsset, ContainerClip, ContainerError,
    ContainerInfo, ContainerVersion, BUFFER_ALIGN, CONTAINER_EXTENSION, CONTAINER_MAGIC,
    CONTAINER_VERSION, MAX_DECODED_BYTES,
};
pub use encode::{
    compress, measure_error, CompressionReport, ErrorEvaluator, ErrorStats, MAX_SAMPLES,
};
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
    /// Range-reduced fixed point, `bits` per component, 3 components per key.
    Quantized = 1,
    /// Raw `f32` keys (3 per vector, 4 per rotation).
    Raw = 2,
}

/// One joint track of a compressed clip (a row of the buffer's track table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackDesc {
    /// Which joint property the track drives.
    pub kind: TrackKind,
    /// How the values are stored.
    pub format: TrackFormat,
    /// Bits per component (1–24) for [`TrackFormat::Quantized`]; 32 for raw; 0 for constant.
    pub bits: u8,
    /// Rotation: the dropped component (0 = x … 3 = w), rebuilt as non-negative.
    pub dropped: u8,
    /// STEP track: each key holds until the next one (the source track was STEP and the grid
    /// holds all its keys); otherwise keys are interpolated (lerp, shortest-path slerp).
    pub step: bool,
    /// Joint index.
    pub joint: u32,
    /// Samples per key (≥ 1): key `k` holds sample `min(k × stride, sample_count − 1)`.
    pub stride: u32,
    /// Stored keys: `ceil((sample_count − 1) / stride) + 1` (1 for constants).
    pub key_count: u32,
    /// Byte offset of the track's keys in the data block.
    pub data_offset: u32,
    /// Range minimum per stored component (constants: the value).
    pub min: [f32; 4],
    /// Range extent per stored component (`max − min`, ≥ 0).
    pub extent: [f32; 3],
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
    bytes: Vec<u8>,
    name: String,
    duration_secs: f32,
    sample_rate_hz: f32,
    sample_count: u32,
    joint_count: u32,
    tracks: Vec<TrackDesc>,
    weights: Vec<WeightTrackDesc>,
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

    /// The whole versioned buffer (what [`CompressedClip::from_bytes`] reads back).
    #[must_use]
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Size of the buffer, bytes.
    #[must_use]
    pub fn size_bytes(&self) -> usize {
        self.bytes.len()
    }

    fn data(&self) -> &[u8] {
        &self.bytes[self.data_start..self.data_start + self.data_len]
    }

    /// Sampling position for `time`: `(sample index as f32)`, clamped to the grid.
    #[inline]
    fn grid_position(&self, time: f32) -> f32 {
        let last = (self.sample_count - 1) as f32;
        (time.clamp(0.0, self.duration_secs) * self.sample_rate_hz).clamp(0.0, last)
    }

    /// Writes every joint track at `time` into `local` (no checks: see [`DecompressionJob`]).
    fn sample_kernel(&self, time: f32, local: &mut [Transform]) {
        let pos = self.grid_position(time);
        let data = self.data();
        let last = self.sample_count - 1;
        for desc in &self.tracks {
            let out = &mut local[desc.joint as usize];
            match desc.kind {
                TrackKind::Rotation => out.rotation = sample_rotation(desc, data, pos, last),
                TrackKind::Translation => out.translation = sample_vec3(desc, data, pos, last),
                TrackKind::Scale => out.scale = sample_vec3(desc, data, pos, last),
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
// Key decoding, shared by the decompressor and the compressor's error evaluation.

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

/// The three stored components of key `k` (range-expanded), or the raw floats.
#[inline]
fn decode_components(desc: &TrackDesc, data: &[u8], k: usize) -> Vec4 {
    match desc.format {
        TrackFormat::Constant => Vec4::from_array(desc.min),
        TrackFormat::Raw => {
            let width = if desc.kind == TrackKind::Rotation {
                4
            } else {
                3
            };
            let base = desc.data_offset as usize + 4 * width * k;
            let mut v = [0.0f32; 4];
            for (c, out) in v.iter_mut().enumerate().take(width) {
                *out = read_f32(data, base + 4 * c);
            }
            Vec4::from_array(v)
        }
        TrackFormat::Quantized => {
            let bits = desc.bits as u32;
            let scale = 1.0 / ((1u32 << bits) - 1) as f32;
            let base = desc.data_offset as usize * 8 + k * 3 * bits as usize;
            let mut v = [0.0f32; 4];
            for (c, out) in v.iter_mut().enumerate().take(3) {
                let q = read_bits(data, base + c * bits as usize, bits);
                *out = desc.min[c] + desc.extent[c] * (q as f32 * scale);
            }
            Vec4::from_array(v)
        }
    }
}

/// Key `k` of a rotation track as a unit quaternion.
#[inline]
fn decode_rotation(desc: &TrackDesc, data: &[u8], k: usize) -> Quat {
    let v = decode_components(desc, data, k);
    if desc.format != TrackFormat::Quantized {
        return Quat::from_vec4(v).normalize();
    }
    let (a, b, c) = (v.x, v.y, v.z);
    let rebuilt = (1.0 - a * a - b * b - c * c).max(0.0).sqrt();
    let q = match desc.dropped {
        0 => Vec4::new(rebuilt, a, b, c),
        1 => Vec4::new(a, rebuilt, b, c),
        2 => Vec4::new(a, b, rebuilt, c),
        _ => Vec4::new(a, b, c, rebuilt),
    };
    Quat::from_vec4(q.normalize())
}

/// Keys around grid position `pos` for a track: `(k0, k1, alpha)`.
#[inline]
fn bracket(desc: &TrackDesc, pos: f32, last: u32) -> (usize, usize, f32) {
    if desc.key_count <= 1 {
        return (0, 0, 0.0);
    }
    let stride = desc.stride as f32;
    let k0 = ((pos / stride) as u32).min(desc.key_count - 1);
    if k0 + 1 >= desc.key_count {
        return (k0 as usize, k0 as usize, 0.0);
    }
    let p0 = (k0 * desc.stride) as f32;
    let p1 = ((k0 + 1) * desc.stride).min(last) as f32;
    let alpha = ((pos - p0) / (p1 - p0)).clamp(0.0, 1.0);
    (k0 as usize, k0 as usize + 1, alpha)
}

/// A STEP track holds key `k0` until the next key; a position within this share of a grid
/// interval before a key counts as on it (`time × rate` rounding).
const STEP_SNAP: f32 = 1e-4;

/// Keys and weight for a track at `pos`: STEP tracks take the earlier key (or the later one
/// at its own position, to `f32` rounding).
#[inline]
fn keys_at(desc: &TrackDesc, pos: f32, last: u32) -> (usize, usize, f32) {
    let (k0, k1, alpha) = bracket(desc, pos, last);
    if desc.step {
        (k0, k1, if alpha >= 1.0 - STEP_SNAP { 1.0 } else { 0.0 })
    } else {
        (k0, k1, alpha)
    }
}

#[inline]
fn sample_rotation(desc: &TrackDesc, data: &[u8], pos: f32, last: u32) -> Quat {
    let (k0, k1, alpha) = keys_at(desc, pos, last);
    if alpha == 1.0 && desc.step {
        return decode_rotation(desc, data, k1);
    }
    let a = decode_rotation(desc, data, k0);
    if alpha == 0.0 {
        return a;
    }
    let b = decode_rotation(desc, data, k1);
    // The raw sampler's interpolation (slerp, nlerp below ~1.8°): mocap has keys far apart
    // (gimbal flips), where nlerp would leave the raw clip's path by centimetres.
    crate::sampling::slerp_shortest(a, b, alpha)
}

#[inline]
fn sample_vec3(desc: &TrackDesc, data: &[u8], pos: f32, last: u32) -> Vec3 {
    let (k0, k1, alpha) = keys_at(desc, pos, last);
    if alpha == 1.0 && desc.step {
        return decode_components(desc, data, k1).truncate();
    }
    let a = decode_components(desc, data, k0).truncate();
    if alpha == 0.0 {
        return a;
    }
    let b = decode_components(desc, data, k1).truncate();
    a + (b - a) * alpha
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
    fn bracket_handles_a_short_last_interval() {
        let desc = TrackDesc {
            kind: TrackKind::Translation,
            format: TrackFormat::Quantized,
            bits: 8,
            dropped: 0,
            step: false,
            joint: 0,
            stride: 4,
            key_count: 4, // samples 0, 4, 8, 9 of 10
            data_offset: 0,
            min: [0.0; 4],
            extent: [0.0; 3],
        };
        assert_eq!(bracket(&desc, 0.0, 9), (0, 1, 0.0));
        assert_eq!(bracket(&desc, 6.0, 9), (1, 2, 0.5));
        assert_eq!(bracket(&desc, 8.5, 9), (2, 3, 0.5));
        assert_eq!(bracket(&desc, 9.0, 9), (2, 3, 1.0));
        assert_eq!(bracket(&desc, 20.0, 9), (3, 3, 0.0));
    }
}
