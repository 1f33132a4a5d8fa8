//! The `.mcc` container ("marionette compressed clips"): one skeleton, its morph-weight
//! slots and any number of compressed clips of it, with everything needed to play them on
//! their own and the figures of their compression. Functions over byte slices; no I/O.
//!
//! All numbers are little-endian; strings are UTF-8 with a `u32` byte length in front.
//! Layout, version 2 ([`ContainerVersion::V2`], what this build writes):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `MCCF` |
//! | 4 | 2 | version (2) |
//! | 6 | 2 | reserved (0) |
//! | 8 | 4 | total length of the file, bytes |
//! | 12 | 4 | FNV-1a 32 checksum of bytes `16..total` |
//! | 16 | 4 | joint count `J` |
//! | 20 | 4 | morph slot count `M` |
//! | 24 | 4 | clip count `C` (≥ 1) |
//! | 28 | 4 | shell distance, cm (f32) |
//! | 32 | 4 | error threshold, cm (f32) |
//! | 36 | 4 | asset units per cm (f32) |
//! | 40 | 4 + n | source format (e.g. `BVH`, `glTF 2.0`) |
//! | … | J × (48 + n) | joints, parent-first: parent u32 (`u32::MAX` for a root), rest translation 3×f32, rotation 4×f32 (x, y, z, w), scale 3×f32, then the name (4 + n) |
//! | … | M × 8 + 4 × Σcount | morph slots: joint u32, weight count u32, then the slot's rest weights (f32 each) |
//! | … | C × (36 + n) | clips: name (4 + n), measured max error cm f32, p99 error cm f32, raw size as ACL counts it u64, the source's key bytes u64 (0: not recorded), buffer offset u32, buffer length u32 |
//! | … | | the compressed-clip buffers (`MRNC`, see [`super::CompressedClip::from_bytes`], each with its own version and checksum), in table order, each at the next multiple of [`BUFFER_ALIGN`] bytes from the start of the file, zero bytes between |
//!
//! The file ends right after the last buffer. Buffers start on 16-byte boundaries so that a
//! file read or memory-mapped at an aligned address holds every buffer aligned too.
//!
//! Version 1 ([`ContainerVersion::V1`], still read) held one clip: after the units per cm,
//! the max / p99 error (f32), the raw size (u64), the clip name and the source format, the
//! same joint and morph-slot tables, then the buffer's length (u32) and the buffer.
//!
//! The reader checks the magic, version, declared length and checksum before anything else,
//! then every count (against the bytes left, before allocating), string, index, offset and
//! value, and finally that every buffer fits the skeleton (joint count) and the morph slots
//! (slot indices and widths), so that a file that reads is one that samples. Errors name the
//! field and its byte offset. Committed files of every version are read back by
//! `tests/container_fixtures.rs`.

mod decode;
mod read;
#[cfg(test)]
mod tests;

pub use decode::MAX_DECODED_BYTES;

use super::buffer::checksum;
use super::{compress, CompressError, CompressionReport, CompressionSettings};
use super::{CompressedClip, FormatError, SharedBytes};
use crate::model::{Model, MorphSlot};
use crate::skeleton::Skeleton;

/// Magic bytes at the start of every `.mcc` file.
pub const CONTAINER_MAGIC: [u8; 4] = *b"MCCF";
/// The container version this build writes ([`ContainerVersion::LATEST`]).
pub const CONTAINER_VERSION: u16 = ContainerVersion::LATEST as u16;
/// The file extension of the container.
pub const CONTAINER_EXTENSION: &str = "mcc";
/// Every clip buffer starts at a multiple of this many bytes from the start of the file.
pub const BUFFER_ALIGN: usize = 16;

/// The container layouts, by the number at byte 4. A number is never reused or
/// renumbered: a new layout gets the next one, and the reader keeps reading the old ones
/// (a committed fixture per version proves it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u16)]
pub enum ContainerVersion {
    /// One clip per file.
    V1 = 1,
    /// Several clips sharing one skeleton; buffers 16-byte aligned.
    V2 = 2,
}

impl ContainerVersion {
    /// The version this build writes.
    pub const LATEST: ContainerVersion = ContainerVersion::V2;

    /// The version numbered `v`, if this build reads it.
    #[must_use]
    pub fn from_u16(v: u16) -> Option<ContainerVersion> {
        match v {
            1 => Some(ContainerVersion::V1),
            2 => Some(ContainerVersion::V2),
            _ => None,
        }
    }
}

/// Why a container was rejected (or could not be built). Offsets are bytes from the start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContainerError {
    #[error("compressed clip file: truncated in the {what} at byte {at}: needs {needed} bytes, the file has {got}")]
    /// The file ends before a part its header or table promises.
    Truncated {
        /// The part that does not fit (e.g. the joint or morph slot table).
        what: String,
        /// Byte offset where that part starts.
        at: usize,
        /// File length, bytes, needed to hold that part.
        needed: usize,
        /// Bytes the file has.
        got: usize,
    },
    #[error(
        "compressed clip file: bad magic {found:?} at byte 0 (expected \"MCCF\": not a .mcc file)"
    )]
    /// The file does not start with `MCCF` (not a `.mcc` file).
    BadMagic {
        /// The first four bytes.
        found: [u8; 4],
    },
    #[error("compressed clip file: version {found} at byte 4 is not supported (this build reads 1 to {supported})")]
    /// A container version this build does not read.
    Version {
        /// The version at byte 4.
        found: u16,
        /// The newest version this build reads.
        supported: u16,
    },
    #[error("compressed clip file: header (byte 8) says {declared} bytes, the file has {actual} (truncated or padded)")]
    /// The header's total length differs from the file's length (truncated or padded).
    Length {
        /// Length in the header, bytes.
        declared: usize,
        /// Length of the file, bytes.
        actual: usize,
    },
    #[error("compressed clip file: checksum {stored:#010x} (byte 12) does not match the contents ({computed:#010x}): the file is corrupted")]
    /// The stored checksum differs from the contents: the file is corrupted.
    Checksum {
        /// Checksum at byte 12.
        stored: u32,
        /// Checksum of the contents.
        computed: u32,
    },
    #[error("compressed clip file: {what} at byte {at}: {reason}")]
    /// A field is out of range or inconsistent (a skeleton, morph-slot or info entry).
    Invalid {
        /// The field concerned.
        what: String,
        /// Byte offset of the field.
        at: usize,
        /// What is wrong with it.
        reason: String,
    },
    #[error("compressed clip file: clip buffer at byte {at}: {source}")]
    /// The embedded clip buffer is invalid.
    Buffer {
        /// Byte offset of the clip buffer in the file.
        at: usize,
        #[source]
        /// Why the clip buffer was rejected.
        source: FormatError,
    },
}

/// How the clips were compressed (shared by every clip of a container).
#[derive(Clone, Debug, PartialEq)]
pub struct ContainerInfo {
    /// Format of the file the clips came from (`BVH`, `glTF 2.0`, …).
    pub source_format: String,
    /// Virtual-vertex shell distance, cm.
    pub shell_distance_cm: f32,
    /// Error bound the compressor enforced, cm.
    pub error_threshold_cm: f32,
    /// Asset units per cm (positions in the skeleton and clips are in asset units).
    pub units_per_cm: f32,
}

impl ContainerInfo {
    /// The figures of `settings`, for clips from a `source_format` file.
    #[must_use]
    pub fn new(settings: &CompressionSettings, source_format: &str) -> ContainerInfo {
        ContainerInfo {
            source_format: source_format.to_string(),
            shell_distance_cm: settings.shell_distance_cm,
            error_threshold_cm: settings.error_threshold_cm,
            units_per_cm: settings.units_per_cm,
        }
    }
}

/// One compressed clip of a container, with what the compressor measured (ACL's metric).
#[derive(Clone, Debug)]
pub struct ContainerClip {
    /// The clip's name (may be empty).
    pub name: String,
    /// Largest measured virtual-vertex error, cm.
    pub max_error_cm: f32,
    /// 99th percentile of the measured error, cm.
    pub p99_error_cm: f32,
    /// Uncompressed size as ACL counts it (40 bytes per joint per sample), bytes.
    pub raw_bytes: u64,
    /// Bytes of the source's own key times and values, where recorded (not in version 1).
    pub source_key_bytes: Option<u64>,
    /// The compressed clip.
    pub clip: CompressedClip,
}

impl ContainerClip {
    /// `compressed`, the compression of `source` described by `report`.
    #[must_use]
    pub fn new(
        source: &crate::Clip,
        compressed: CompressedClip,
        report: &CompressionReport,
    ) -> ContainerClip {
        ContainerClip {
            name: source.name.clone(),
            max_error_cm: report.error.max_cm,
            p99_error_cm: report.error.p99_cm,
            raw_bytes: report.raw_bytes as u64,
            source_key_bytes: Some(source_key_bytes(source)),
            clip: compressed,
        }
    }
}

/// A skeleton with its morph slots and compressed clips: what a `.mcc` file holds.
#[derive(Clone, Debug)]
pub struct CompressedAsset {
    /// The skeleton the clips animate.
    pub skeleton: Skeleton,
    /// Morph-weight slots (offsets contiguous from 0, as [`Model`] wants them).
    pub morph_slots: Vec<MorphSlot>,
    /// Rest weights, laid out by the slots.
    pub rest_weights: Vec<f32>,
    /// How the clips were compressed.
    pub info: ContainerInfo,
    /// The clips (at least one).
    pub clips: Vec<ContainerClip>,
}

/// Why [`CompressedAsset::compress_model`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompressModelError {
    #[error("clip {index} ('{name}'): {source}")]
    /// A clip could not be compressed.
    Clip {
        /// Index of the clip in the model.
        index: usize,
        /// The clip's name.
        name: String,
        #[source]
        /// Why.
        source: CompressError,
    },
    #[error("clip index {index} is out of range ({clips} clips)")]
    /// A clip index past the model's clips.
    NoClip {
        /// The index asked for.
        index: usize,
        /// Clips in the model.
        clips: usize,
    },
    #[error(transparent)]
    /// The parts do not fit together (no clip, or a clip that does not fit the model).
    Container(#[from] ContainerError),
}

pub(crate) fn invalid(
    what: impl Into<String>,
    at: usize,
    reason: impl Into<String>,
) -> ContainerError {
    ContainerError::Invalid {
        what: what.into(),
        at,
        reason: reason.into(),
    }
}

/// Bytes of a clip's own key data as its source stores it: 4 per key time and 4 per
/// component of every key value (CUBICSPLINE tangents included), over every track.
#[must_use]
pub fn source_key_bytes(clip: &crate::Clip) -> u64 {
    let track = |times: usize, values: usize| 4 * (times + values) as u64;
    clip.translations
        .iter()
        .chain(&clip.scales)
        .map(|t| track(t.times.len(), 3 * t.values.len()))
        .chain(
            clip.rotations
                .iter()
                .map(|t| track(t.times.len(), 4 * t.values.len())),
        )
        .chain(
            clip.weights
                .iter()
                .map(|t| track(t.times.len(), t.values.len())),
        )
        .sum()
}

impl CompressedAsset {
    /// Builds a container, checking that every clip fits the skeleton and the morph slots.
    pub fn new(
        skeleton: Skeleton,
        morph_slots: Vec<MorphSlot>,
        rest_weights: Vec<f32>,
        info: ContainerInfo,
        clips: Vec<ContainerClip>,
    ) -> Result<CompressedAsset, ContainerError> {
        Self::checked(skeleton, (morph_slots, rest_weights), info, clips, (0, &[]))
    }

    /// The asset from its parts, checked; `at` gives the morph slots' and the buffers'
    /// byte offsets that errors name (0 and none for an asset built in memory).
    pub(crate) fn checked(
        skeleton: Skeleton,
        (morph_slots, rest_weights): (Vec<MorphSlot>, Vec<f32>),
        info: ContainerInfo,
        clips: Vec<ContainerClip>,
        (slots_at, buffers_at): (usize, &[usize]),
    ) -> Result<CompressedAsset, ContainerError> {
        let asset = CompressedAsset {
            skeleton,
            morph_slots,
            rest_weights,
            info,
            clips,
        };
        asset.check(slots_at, buffers_at)?;
        Ok(asset)
    }

    /// Compresses clips `clips` of `model` (every clip when `None`) with `settings` into one
    /// container sharing the model's skeleton and morph slots; `source_format` names where the
    /// model came from. Returns the container and each clip's report, in order.
    pub fn compress_model(
        model: &Model,
        clips: Option<&[usize]>,
        settings: &CompressionSettings,
        source_format: &str,
    ) -> Result<(CompressedAsset, Vec<CompressionReport>), CompressModelError> {
        let all: Vec<usize> = (0..model.clips.len()).collect();
        let indices = clips.unwrap_or(&all);
        let mut out = Vec::with_capacity(indices.len());
        let mut reports = Vec::with_capacity(indices.len());
        for &index in indices {
            let clip = model.clips.get(index).ok_or(CompressModelError::NoClip {
                index,
                clips: model.clips.len(),
            })?;
            let (compressed, report) =
                compress(clip, &model.skeleton, settings).map_err(|source| {
                    CompressModelError::Clip {
                        index,
                        name: clip.name.clone(),
                        source,
                    }
                })?;
            out.push(ContainerClip::new(clip, compressed, &report));
            reports.push(report);
        }
        let info = ContainerInfo::new(settings, source_format);
        Ok((CompressedAsset::for_model(model, info, out)?, reports))
    }

    /// A container of `model`'s skeleton and morph slots holding `clips`.
    pub fn for_model(
        model: &Model,
        info: ContainerInfo,
        clips: Vec<ContainerClip>,
    ) -> Result<CompressedAsset, ContainerError> {
        CompressedAsset::new(
            model.skeleton.clone(),
            model.morph_slots.clone(),
            model.rest_weights().to_vec(),
            info,
            clips,
        )
    }

    /// Index of the clip named `name`, else of the clip numbered `name`.
    #[must_use]
    pub fn find_clip(&self, name: &str) -> Option<usize> {
        self.clips
            .iter()
            .position(|c| c.name == name)
            .or_else(|| name.parse().ok().filter(|&i: &usize| i < self.clips.len()))
    }

    /// Consistency of the parts; `slots_at` / `buffers_at` are the offsets named in errors.
    fn check(&self, slots_at: usize, buffers_at: &[usize]) -> Result<(), ContainerError> {
        let joints = self.skeleton.joint_count();
        if self.clips.is_empty() {
            return Err(invalid("clip table", 24, "no clips"));
        }
        let mut total = 0u32;
        for (i, s) in self.morph_slots.iter().enumerate() {
            if s.joint as usize >= joints {
                return Err(invalid(
                    format!("morph slot {i}"),
                    slots_at,
                    format!("joint {} ≥ joint count {joints}", s.joint),
                ));
            }
            if s.offset != total {
                return Err(invalid(
                    format!("morph slot {i}"),
                    slots_at,
                    format!("offset {} is not contiguous (expected {total})", s.offset),
                ));
            }
            total = total.checked_add(s.count).ok_or_else(|| {
                invalid(
                    format!("morph slot {i}"),
                    slots_at,
                    "weight count overflows",
                )
            })?;
        }
        if self.rest_weights.len() != total as usize {
            return Err(invalid(
                "rest weights",
                slots_at,
                format!("{} for {total} slot weights", self.rest_weights.len()),
            ));
        }
        for (k, c) in self.clips.iter().enumerate() {
            let at = buffers_at.get(k).copied().unwrap_or(0);
            let what = |field: String| format!("clip {k} buffer{field}");
            if c.clip.joint_count() as usize != joints {
                return Err(invalid(
                    what(String::new()),
                    at,
                    format!(
                        "compressed for {} joints, the skeleton has {joints}",
                        c.clip.joint_count()
                    ),
                ));
            }
            for (i, w) in c.clip.weight_tracks().iter().enumerate() {
                match self.morph_slots.get(w.slot as usize) {
                    None => {
                        return Err(invalid(
                            what(format!(" weight track {i}")),
                            at,
                            format!(
                                "morph slot {} out of range ({} slots)",
                                w.slot,
                                self.morph_slots.len()
                            ),
                        ))
                    }
                    Some(s) if s.count != w.width => {
                        return Err(invalid(
                            what(format!(" weight track {i}")),
                            at,
                            format!(
                                "{} weights for morph slot {} of {}",
                                w.width, w.slot, s.count
                            ),
                        ))
                    }
                    Some(_) => {}
                }
            }
        }
        Ok(())
    }

    /// Serializes the container in the latest layout ([`ContainerVersion::LATEST`]).
    #[must_use]
    pub fn to_bytes(&self) -> Vec<u8> {
        let buffers: usize = self
            .clips
            .iter()
            .map(|c| c.clip.as_bytes().len() + BUFFER_ALIGN)
            .sum();
        let mut out = Vec::with_capacity(64 + 64 * self.skeleton.joint_count() + buffers);
        out.extend_from_slice(&CONTAINER_MAGIC);
        out.extend_from_slice(&CONTAINER_VERSION.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        put_u32(&mut out, 0); // total length, patched below
        put_u32(&mut out, 0); // checksum, patched below
        put_u32(&mut out, self.skeleton.joint_count() as u32);
        put_u32(&mut out, self.morph_slots.len() as u32);
        put_u32(&mut out, self.clips.len() as u32);
        let i = &self.info;
        for v in [i.shell_distance_cm, i.error_threshold_cm, i.units_per_cm] {
            put_f32(&mut out, v);
        }
        put_str(&mut out, &i.source_format);
        let s = &self.skeleton;
        for ((&parent, rest), name) in s.parents().iter().zip(s.rest_pose()).zip(s.names()) {
            put_u32(&mut out, parent);
            for v in rest.translation.to_array() {
                put_f32(&mut out, v);
            }
            for v in rest.rotation.to_array() {
                put_f32(&mut out, v);
            }
            for v in rest.scale.to_array() {
                put_f32(&mut out, v);
            }
            put_str(&mut out, name);
        }
        for slot in &self.morph_slots {
            put_u32(&mut out, slot.joint);
            put_u32(&mut out, slot.count);
            let at = slot.offset as usize;
            for &w in &self.rest_weights[at..at + slot.count as usize] {
                put_f32(&mut out, w);
            }
        }
        // The clip table, with the buffer offsets patched in once they are known.
        let mut offset_at = Vec::with_capacity(self.clips.len());
        for c in &self.clips {
            put_str(&mut out, &c.name);
            put_f32(&mut out, c.max_error_cm);
            put_f32(&mut out, c.p99_error_cm);
            out.extend_from_slice(&c.raw_bytes.to_le_bytes());
            out.extend_from_slice(&c.source_key_bytes.unwrap_or(0).to_le_bytes());
            offset_at.push(out.len());
            put_u32(&mut out, 0);
            put_u32(&mut out, c.clip.as_bytes().len() as u32);
        }
        for (c, at) in self.clips.iter().zip(offset_at) {
            out.resize(out.len().next_multiple_of(BUFFER_ALIGN), 0);
            let start = out.len() as u32;
            out[at..at + 4].copy_from_slice(&start.to_le_bytes());
            out.extend_from_slice(c.clip.as_bytes());
        }
        let total = out.len() as u32;
        out[8..12].copy_from_slice(&total.to_le_bytes());
        let sum = checksum(&out[16..]);
        out[12..16].copy_from_slice(&sum.to_le_bytes());
        out
    }

    /// Reads and validates a container of any version this build reads (see the module
    /// docs for what is checked).
    pub fn from_bytes(bytes: &[u8]) -> Result<CompressedAsset, ContainerError> {
        CompressedAsset::from_shared(std::sync::Arc::new(bytes.to_vec()))
    }

    /// As [`CompressedAsset::from_bytes`], reading the clips in place in `bytes` (a file's
    /// contents, a memory map): the clips share the buffer and copy none of its keys, so a
    /// memory-mapped `.mcc` plays without being read into memory first.
    pub fn from_shared(bytes: SharedBytes) -> Result<CompressedAsset, ContainerError> {
        read::read(&bytes)
    }

    /// Size of the container file this asset serializes to, bytes.
    #[must_use]
    pub fn file_bytes(&self) -> usize {
        self.to_bytes().len()
    }
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}
fn put_f32(out: &mut Vec<u8>, v: f32) {
    out.extend_from_slice(&v.to_le_bytes());
}
fn put_str(out: &mut Vec<u8>, s: &str) {
    put_u32(out, s.len() as u32);
    out.extend_from_slice(s.as_bytes());
}
