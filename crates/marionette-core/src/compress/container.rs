//! The `.mcc` container ("marionette compressed clip"): a compressed clip with everything
//! needed to play it on its own — the skeleton, the morph-weight slots, the clip name — and
//! the figures of its compression. Functions over byte slices; no I/O.
//!
//! All numbers are little-endian; strings are UTF-8 with a `u32` byte length in front.
//! Layout, version 1:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `MCCF` |
//! | 4 | 2 | version (1) |
//! | 6 | 2 | reserved (0) |
//! | 8 | 4 | total length of the file, bytes |
//! | 12 | 4 | FNV-1a 32 checksum of bytes `16..total` |
//! | 16 | 4 | joint count `J` |
//! | 20 | 4 | morph slot count `M` |
//! | 24 | 4 | shell distance, cm (f32) |
//! | 28 | 4 | error threshold, cm (f32) |
//! | 32 | 4 | asset units per cm (f32) |
//! | 36 | 4 | measured max error, cm (f32) |
//! | 40 | 4 | measured p99 error, cm (f32) |
//! | 44 | 8 | raw size as ACL counts it, bytes (u64) |
//! | 52 | 4 + n | clip name |
//! | … | 4 + n | source format (e.g. `BVH`, `glTF 2.0`) |
//! | … | J × (48 + n) | joints, parent-first: parent u32 (`u32::MAX` for a root), rest translation 3×f32, rotation 4×f32 (x, y, z, w), scale 3×f32, then the name (4 + n) |
//! | … | M × 8 + 4 × Σcount | morph slots: joint u32, weight count u32, then the slot's rest weights (f32 each) |
//! | … | 4 + B | the compressed-clip buffer (`MRNC`, see [`super::CompressedClip::from_bytes`]), with its own version and checksum |
//!
//! The file ends right after the buffer. The reader checks the magic, version, declared
//! length and checksum before anything else, then every count, string, index and value,
//! and finally that the buffer fits the skeleton (joint count) and the morph slots (slot
//! indices and widths), so that a file that reads is one that samples. Errors name the
//! field and its byte offset.

use super::buffer::checksum;
use super::{CompressedClip, DecompressionJob, FormatError, TrackFormat, TrackKind};
use crate::clip::{Clip, Interpolation, MorphWeightsTrack, RotationTrack, Vec3Track};
use crate::model::{Model, ModelError, MorphSlot};
use crate::skeleton::{JointDef, Skeleton, SkeletonError, NO_PARENT};
use crate::transform::Transform;
use glam::{Quat, Vec3};

/// Magic bytes at the start of every `.mcc` file.
pub const CONTAINER_MAGIC: [u8; 4] = *b"MCCF";
/// The container version this build writes and reads.
pub const CONTAINER_VERSION: u16 = 1;
/// The file extension of the container.
pub const CONTAINER_EXTENSION: &str = "mcc";
const HEADER: usize = 52;
const JOINT_FIXED: usize = 44;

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
    #[error("compressed clip file: version {found} at byte 4 is not supported (this build reads {supported})")]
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

/// How the clip was compressed and what the compressor measured (ACL's metric).
#[derive(Clone, Debug, PartialEq)]
pub struct ContainerInfo {
    /// Format of the file the clip came from (`BVH`, `glTF 2.0`, …).
    pub source_format: String,
    /// Virtual-vertex shell distance, cm.
    pub shell_distance_cm: f32,
    /// Error bound the compressor enforced, cm.
    pub error_threshold_cm: f32,
    /// Asset units per cm (positions in the skeleton and clip are in asset units).
    pub units_per_cm: f32,
    /// Largest measured virtual-vertex error at the grid samples, cm.
    pub max_error_cm: f32,
    /// 99th percentile of the measured error, cm.
    pub p99_error_cm: f32,
    /// Uncompressed size as ACL counts it (40 bytes per joint per sample), bytes.
    pub raw_bytes: u64,
}

/// A compressed clip with its skeleton and morph slots: what a `.mcc` file holds.
#[derive(Clone, Debug)]
pub struct CompressedAsset {
    /// The skeleton the clip animates.
    pub skeleton: Skeleton,
    /// Morph-weight slots (offsets contiguous from 0, as [`Model`] wants them).
    pub morph_slots: Vec<MorphSlot>,
    /// Rest weights, laid out by the slots.
    pub rest_weights: Vec<f32>,
    /// The clip's name.
    pub clip_name: String,
    /// How the clip was compressed and the measured error.
    pub info: ContainerInfo,
    /// The compressed clip.
    pub clip: CompressedClip,
}

fn invalid(what: impl Into<String>, at: usize, reason: impl Into<String>) -> ContainerError {
    ContainerError::Invalid {
        what: what.into(),
        at,
        reason: reason.into(),
    }
}

impl CompressedAsset {
    /// Builds a container, checking that the clip fits the skeleton and the morph slots.
    pub fn new(
        skeleton: Skeleton,
        morph_slots: Vec<MorphSlot>,
        rest_weights: Vec<f32>,
        clip_name: String,
        info: ContainerInfo,
        clip: CompressedClip,
    ) -> Result<CompressedAsset, ContainerError> {
        let asset = CompressedAsset {
            skeleton,
            morph_slots,
            rest_weights,
            clip_name,
            info,
            clip,
        };
        asset.check(0, 0)?;
        Ok(asset)
    }

    /// Consistency of the parts; `slots_at` / `buffer_at` are the offsets named in errors.
    fn check(&self, slots_at: usize, buffer_at: usize) -> Result<(), ContainerError> {
        let joints = self.skeleton.joint_count();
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
        if self.clip.joint_count() as usize != joints {
            return Err(invalid(
                "clip buffer",
                buffer_at,
                format!(
                    "compressed for {} joints, the skeleton has {joints}",
                    self.clip.joint_count()
                ),
            ));
        }
        for (i, w) in self.clip.weight_tracks().iter().enumerate() {
            match self.morph_slots.get(w.slot as usize) {
                None => {
                    return Err(invalid(
                        format!("clip buffer weight track {i}"),
                        buffer_at,
                        format!(
                            "morph slot {} out of range ({} slots)",
                            w.slot,
                            self.morph_slots.len()
                        ),
                    ))
                }
                Some(s) if s.count != w.width => {
                    return Err(invalid(
                        format!("clip buffer weight track {i}"),
                        buffer_at,
                        format!(
                            "{} weights for morph slot {} of {}",
                            w.width, w.slot, s.count
                        ),
                    ))
                }
                Some(_) => {}
            }
        }
        Ok(())
    }

    /// Serializes the container.
    #[must_use]
    pub fn to_bytes(&self) -> Vec<u8> {
        let buf = self.clip.as_bytes();
        let mut out = Vec::with_capacity(HEADER + 64 * self.skeleton.joint_count() + buf.len());
        out.extend_from_slice(&CONTAINER_MAGIC);
        out.extend_from_slice(&CONTAINER_VERSION.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        put_u32(&mut out, 0); // total length, patched below
        put_u32(&mut out, 0); // checksum, patched below
        put_u32(&mut out, self.skeleton.joint_count() as u32);
        put_u32(&mut out, self.morph_slots.len() as u32);
        let i = &self.info;
        for v in [
            i.shell_distance_cm,
            i.error_threshold_cm,
            i.units_per_cm,
            i.max_error_cm,
            i.p99_error_cm,
        ] {
            put_f32(&mut out, v);
        }
        out.extend_from_slice(&i.raw_bytes.to_le_bytes());
        put_str(&mut out, &self.clip_name);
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
        put_u32(&mut out, buf.len() as u32);
        out.extend_from_slice(buf);
        let total = out.len() as u32;
        out[8..12].copy_from_slice(&total.to_le_bytes());
        let sum = checksum(&out[16..]);
        out[12..16].copy_from_slice(&sum.to_le_bytes());
        out
    }

    /// Reads and validates a container (see the module docs for what is checked).
    pub fn from_bytes(bytes: &[u8]) -> Result<CompressedAsset, ContainerError> {
        let mut r = Reader { bytes, at: 0 };
        let head = r.take(16, "header")?;
        let magic = [head[0], head[1], head[2], head[3]];
        if magic != CONTAINER_MAGIC {
            return Err(ContainerError::BadMagic { found: magic });
        }
        let version = u16::from_le_bytes([head[4], head[5]]);
        if version != CONTAINER_VERSION {
            return Err(ContainerError::Version {
                found: version,
                supported: CONTAINER_VERSION,
            });
        }
        let declared = u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize;
        if declared != bytes.len() {
            return Err(ContainerError::Length {
                declared,
                actual: bytes.len(),
            });
        }
        let stored = u32::from_le_bytes([head[12], head[13], head[14], head[15]]);
        let computed = checksum(&bytes[16..]);
        if stored != computed {
            return Err(ContainerError::Checksum { stored, computed });
        }
        let joint_count = r.u32("header")? as usize;
        let slot_count = r.u32("header")? as usize;
        let mut floats = [0.0f32; 5];
        for (k, v) in floats.iter_mut().enumerate() {
            let at = r.at;
            *v = r.f32("header")?;
            let name = ["shell distance", "error threshold", "units per cm"];
            if k < 3 && !(v.is_finite() && *v > 0.0) {
                return Err(invalid(name[k], at, format!("{v} is not finite and > 0")));
            }
            if k >= 3 && !(v.is_finite() && *v >= 0.0) {
                return Err(invalid("measured error", at, format!("{v} cm")));
            }
        }
        let raw = r.take(8, "header")?;
        let raw_bytes = u64::from_le_bytes(raw.try_into().expect("8 bytes"));
        let clip_name = r.string("clip name")?;
        let source_format = r.string("source format")?;
        // Every joint takes at least 48 bytes: refuse counts the file cannot hold before
        // allocating for them.
        let joints_at = r.at;
        let min_joints = joint_count.checked_mul(JOINT_FIXED + 4);
        if min_joints.is_none_or(|n| n > bytes.len() - r.at) {
            return Err(ContainerError::Truncated {
                what: format!("joint table ({joint_count} joints)"),
                at: joints_at,
                needed: joints_at.saturating_add(min_joints.unwrap_or(usize::MAX)),
                got: bytes.len(),
            });
        }
        let mut defs = Vec::with_capacity(joint_count);
        for j in 0..joint_count {
            let at = r.at;
            let what = format!("joint {j}");
            let parent = r.u32(&what)?;
            let mut v = [0.0f32; 10];
            for x in &mut v {
                *x = r.f32(&what)?;
            }
            let name = r.string(&format!("joint {j} name"))?;
            let parent = if parent == NO_PARENT {
                None
            } else if (parent as usize) < j {
                Some(parent as usize)
            } else {
                return Err(invalid(
                    what,
                    at,
                    format!("parent {parent} does not come before the joint"),
                ));
            };
            if !v.iter().all(|x| x.is_finite()) {
                return Err(invalid(what, at + 4, "rest pose is not finite"));
            }
            let rotation = Quat::from_xyzw(v[3], v[4], v[5], v[6]);
            defs.push(JointDef {
                name,
                parent,
                rest: Transform {
                    translation: Vec3::new(v[0], v[1], v[2]),
                    rotation,
                    scale: Vec3::new(v[7], v[8], v[9]),
                },
            });
        }
        let (skeleton, _) = Skeleton::new(&defs)
            .map_err(|e: SkeletonError| invalid("joint table", joints_at, e.to_string()))?;
        let slots_at = r.at;
        if slot_count
            .checked_mul(8)
            .is_none_or(|n| n > bytes.len() - r.at)
        {
            return Err(ContainerError::Truncated {
                what: format!("morph slot table ({slot_count} slots)"),
                at: slots_at,
                needed: slots_at.saturating_add(slot_count.saturating_mul(8)),
                got: bytes.len(),
            });
        }
        let mut morph_slots = Vec::with_capacity(slot_count);
        let mut rest_weights = Vec::new();
        for s in 0..slot_count {
            let what = format!("morph slot {s}");
            let joint = r.u32(&what)?;
            let count_at = r.at;
            let count = r.u32(&what)?;
            if (count as usize)
                .checked_mul(4)
                .is_none_or(|n| n > bytes.len() - r.at)
            {
                return Err(ContainerError::Truncated {
                    what: format!("{what} rest weights ({count})"),
                    at: count_at + 4,
                    needed: (count_at + 4).saturating_add((count as usize).saturating_mul(4)),
                    got: bytes.len(),
                });
            }
            let offset = rest_weights.len() as u32;
            for _ in 0..count {
                let at = r.at;
                let w = r.f32(&what)?;
                if !w.is_finite() {
                    return Err(invalid(format!("{what} rest weight"), at, "not finite"));
                }
                rest_weights.push(w);
            }
            morph_slots.push(MorphSlot {
                joint,
                offset,
                count,
            });
        }
        let len = r.u32("clip buffer length")? as usize;
        let buffer_at = r.at;
        let buf = r.take(len, "clip buffer")?;
        if r.at != bytes.len() {
            return Err(invalid(
                "end of file",
                r.at,
                format!("{} trailing bytes", bytes.len() - r.at),
            ));
        }
        let clip =
            CompressedClip::from_bytes(buf.to_vec()).map_err(|source| ContainerError::Buffer {
                at: buffer_at,
                source,
            })?;
        let asset = CompressedAsset {
            skeleton,
            morph_slots,
            rest_weights,
            clip_name,
            info: ContainerInfo {
                source_format,
                shell_distance_cm: floats[0],
                error_threshold_cm: floats[1],
                units_per_cm: floats[2],
                max_error_cm: floats[3],
                p99_error_cm: floats[4],
                raw_bytes,
            },
            clip,
        };
        asset.check(slots_at, buffer_at)?;
        Ok(asset)
    }

    /// Decodes the compressed clip into a regular [`Clip`] with one LINEAR (STEP for STEP
    /// tracks) key per grid sample (a single key for constant tracks), every key computed by
    /// the decompressor
    /// ([`DecompressionJob`]). The raw sampler interpolates between grid samples exactly as
    /// the compressed sampler does (lerp, shortest-path slerp), so sampling the decoded
    /// clip at any time gives the compressed clip's pose (to `f32` rounding). Default
    /// (rest-pose) tracks stay absent, as in the compressed clip.
    pub fn decode_clip(&self) -> Result<Clip, ContainerError> {
        self.decode()
            .map_err(|e| invalid("decoded clip", 0, e.to_string()))
    }

    fn decode(&self) -> Result<Clip, Box<dyn std::error::Error>> {
        let c = &self.clip;
        let n = c.sample_count() as usize;
        // What decoding allocates, before allocating it: one time per sample, one transform
        // per sample of each animated track, `width` floats per sample of each weight track.
        let per_sample = 4u64
            + c.tracks()
                .iter()
                .filter(|t| t.format != TrackFormat::Constant)
                .count() as u64
                * std::mem::size_of::<Transform>() as u64
            + c.weight_tracks()
                .iter()
                .map(|w| u64::from(w.width) * 4)
                .sum::<u64>();
        let total = per_sample.saturating_mul(n as u64);
        if total > MAX_DECODED_BYTES {
            return Err(format!(
                "{n} samples would decode to {total} bytes, over the limit of {MAX_DECODED_BYTES}"
            )
            .into());
        }
        let rate = c.sample_rate_hz();
        let times: Vec<f32> = (0..n)
            .map(|i| {
                if i + 1 == n {
                    c.duration_secs()
                } else {
                    (i as f32 / rate).min(c.duration_secs())
                }
            })
            .collect();
        let tracks = c.tracks();
        let mut values: Vec<Vec<Transform>> = tracks
            .iter()
            .map(|t| {
                Vec::with_capacity(if t.format == TrackFormat::Constant {
                    1
                } else {
                    n
                })
            })
            .collect();
        let offsets: Vec<u32> = self.morph_slots.iter().map(|s| s.offset).collect();
        let mut weight_values: Vec<Vec<f32>> = c
            .weight_tracks()
            .iter()
            .map(|w| Vec::with_capacity(n * w.width as usize))
            .collect();
        let mut local = self.skeleton.rest_pose().to_vec();
        let mut weights = self.rest_weights.clone();
        for (i, &time) in times.iter().enumerate() {
            DecompressionJob {
                clip: c,
                // The grid position of sample i, exactly (the last one at the duration).
                time: if i + 1 == n { time } else { i as f32 / rate },
                local: &mut local,
                weights: &mut weights,
                weight_offsets: &offsets,
            }
            .run()
            .map_err(|e| format!("decompression: {e}"))?;
            for (t, out) in tracks.iter().zip(&mut values) {
                if t.format != TrackFormat::Constant || i == 0 {
                    out.push(local[t.joint as usize]);
                }
            }
            for (w, out) in c.weight_tracks().iter().zip(&mut weight_values) {
                let at = offsets[w.slot as usize] as usize;
                out.extend_from_slice(&weights[at..at + w.width as usize]);
            }
        }
        let mut translations = Vec::new();
        let mut rotations = Vec::new();
        let mut scales = Vec::new();
        for (k, (t, v)) in tracks.iter().zip(values).enumerate() {
            let key_times = times[..v.len()].to_vec();
            let label = format!("compressed track {k}");
            let interpolation = if t.step {
                Interpolation::Step
            } else {
                Interpolation::Linear
            };
            match t.kind {
                TrackKind::Translation => translations.push(Vec3Track::new(
                    &label,
                    t.joint,
                    interpolation,
                    key_times,
                    v.iter().map(|x| x.translation).collect(),
                    1,
                )?),
                TrackKind::Rotation => rotations.push(RotationTrack::new_rotation(
                    &label,
                    t.joint,
                    interpolation,
                    key_times,
                    v.iter().map(|x| x.rotation).collect(),
                )?),
                TrackKind::Scale => scales.push(Vec3Track::new(
                    &label,
                    t.joint,
                    interpolation,
                    key_times,
                    v.iter().map(|x| x.scale).collect(),
                    1,
                )?),
            }
        }
        let mut morph = Vec::new();
        for (k, (w, v)) in c.weight_tracks().iter().zip(weight_values).enumerate() {
            morph.push(MorphWeightsTrack::new(
                &format!("compressed weight track {k}"),
                w.slot,
                Interpolation::Linear,
                times.clone(),
                v,
                w.width as usize,
            )?);
        }
        let mut clip = Clip::new(
            self.clip_name.clone(),
            translations,
            rotations,
            scales,
            morph,
        );
        clip.duration = c.duration_secs();
        clip.frame_rate_hz = Some(rate);
        Ok(clip)
    }

    /// A [`Model`] with the skeleton, the morph slots and the decoded clip (no meshes).
    pub fn to_model(&self) -> Result<Model, ContainerError> {
        let clip = self.decode_clip()?;
        Model::new(
            self.skeleton.clone(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            self.morph_slots.clone(),
            self.rest_weights.clone(),
            vec![clip],
        )
        .map_err(|e: ModelError| invalid("decoded model", 0, e.to_string()))
    }

    /// Size of the container file this asset serializes to, bytes.
    #[must_use]
    pub fn file_bytes(&self) -> usize {
        self.to_bytes().len()
    }
}

/// Most bytes [`CompressedAsset::decode_clip`] may allocate for the decoded clip: 1 GiB.
pub const MAX_DECODED_BYTES: u64 = 1 << 30;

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

/// A bounds-checked little-endian reader whose errors carry the byte offset.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ContainerError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(ContainerError::Truncated {
                what: what.to_string(),
                at: self.at,
                needed: self.at.saturating_add(n),
                got: self.bytes.len(),
            });
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, ContainerError> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn f32(&mut self, what: &str) -> Result<f32, ContainerError> {
        Ok(f32::from_bits(self.u32(what)?))
    }
    fn string(&mut self, what: &str) -> Result<String, ContainerError> {
        let len = self.u32(what)? as usize;
        let at = self.at;
        let s = self.take(len, what)?;
        std::str::from_utf8(s)
            .map(str::to_string)
            .map_err(|_| invalid(what, at, "not UTF-8"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compress::{compress, CompressionSettings};
    use proptest::prelude::*;

    /// A 3-joint chain with a morph slot on the tip, a clip driving all of it.
    fn sample_asset() -> CompressedAsset {
        let joint = |name: &str, parent, y| JointDef {
            name: name.into(),
            parent,
            rest: Transform {
                translation: Vec3::new(0.0, y, 0.0),
                ..Transform::default()
            },
        };
        let (skeleton, _) = Skeleton::new(&[
            joint("root", None, 0.0),
            joint("mid", Some(0), 0.3),
            joint("tip", Some(1), 0.3),
        ])
        .unwrap();
        let n = 31;
        let times: Vec<f32> = (0..n).map(|i| i as f32 / 30.0).collect();
        let rot = RotationTrack::new_rotation(
            "r",
            1,
            Interpolation::Linear,
            times.clone(),
            times
                .iter()
                .map(|t| Quat::from_rotation_z(t * 2.0))
                .collect(),
        )
        .unwrap();
        let tr = Vec3Track::new(
            "t",
            0,
            Interpolation::Linear,
            times.clone(),
            times.iter().map(|t| Vec3::new(t.sin(), 0.0, *t)).collect(),
            1,
        )
        .unwrap();
        let w = MorphWeightsTrack::new(
            "w",
            0,
            Interpolation::Linear,
            times.clone(),
            times.iter().flat_map(|t| [*t, 1.0 - t]).collect(),
            2,
        )
        .unwrap();
        let clip = Clip::new("wave", vec![tr], vec![rot], vec![], vec![w]);
        let settings = CompressionSettings::default();
        let (compressed, report) = compress(&clip, &skeleton, &settings).unwrap();
        CompressedAsset::new(
            skeleton,
            vec![MorphSlot {
                joint: 2,
                offset: 0,
                count: 2,
            }],
            vec![0.25, 0.5],
            "wave".into(),
            ContainerInfo {
                source_format: "test".into(),
                shell_distance_cm: settings.shell_distance_cm,
                error_threshold_cm: settings.error_threshold_cm,
                units_per_cm: settings.units_per_cm,
                max_error_cm: report.error.max_cm,
                p99_error_cm: report.error.p99_cm,
                raw_bytes: report.raw_bytes as u64,
            },
            compressed,
        )
        .unwrap()
    }

    #[test]
    fn round_trips() {
        let a = sample_asset();
        let bytes = a.to_bytes();
        let b = CompressedAsset::from_bytes(&bytes).unwrap();
        assert_eq!(b.to_bytes(), bytes);
        assert_eq!(b.skeleton.names(), a.skeleton.names());
        assert_eq!(b.skeleton.parents(), a.skeleton.parents());
        assert_eq!(b.skeleton.rest_pose(), a.skeleton.rest_pose());
        assert_eq!(b.morph_slots, a.morph_slots);
        assert_eq!(b.rest_weights, a.rest_weights);
        assert_eq!(b.clip_name, "wave");
        assert_eq!(b.info, a.info);
        assert_eq!(b.clip.as_bytes(), a.clip.as_bytes());
    }

    #[test]
    fn decoded_clip_matches_the_compressed_sampler() {
        let a = sample_asset();
        let model = a.to_model().unwrap();
        let clip = &model.clips[0];
        assert_eq!(clip.duration, a.clip.duration_secs());
        let mut buffers = model.pose_buffers();
        let mut ctx = crate::SamplingContext::new(clip);
        let mut local = a.skeleton.rest_pose().to_vec();
        let mut weights = a.rest_weights.clone();
        for k in 0..=97 {
            let t = k as f32 * clip.duration / 97.0;
            model.evaluate_clip(0, &mut ctx, t, &mut buffers).unwrap();
            DecompressionJob {
                clip: &a.clip,
                time: t,
                local: &mut local,
                weights: &mut weights,
                weight_offsets: &[0],
            }
            .run()
            .unwrap();
            for (x, y) in buffers.local.iter().zip(&local) {
                assert!((x.translation - y.translation).length() < 1e-5, "t {t}");
                assert!(x.rotation.dot(y.rotation).abs() > 1.0 - 1e-6, "t {t}");
            }
            for (x, y) in buffers.weights.iter().zip(&weights) {
                assert!((x - y).abs() < 1e-5, "t {t}");
            }
        }
    }

    #[test]
    fn errors_name_the_problem() {
        let bytes = sample_asset().to_bytes();
        let e = CompressedAsset::from_bytes(&bytes[..bytes.len() - 10]).unwrap_err();
        assert!(matches!(e, ContainerError::Length { .. }), "{e}");
        let e = CompressedAsset::from_bytes(&bytes[..10]).unwrap_err();
        assert!(e.to_string().contains("truncated in the header"), "{e}");
        let mut bad = bytes.clone();
        bad[60] ^= 0x40;
        let e = CompressedAsset::from_bytes(&bad).unwrap_err();
        assert!(e.to_string().contains("corrupted"), "{e}");
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(matches!(
            CompressedAsset::from_bytes(&bad).unwrap_err(),
            ContainerError::BadMagic { .. }
        ));
        // A structurally bad file with a valid checksum: the joint count says 1000.
        let mut bad = bytes.clone();
        bad[16..20].copy_from_slice(&1000u32.to_le_bytes());
        let sum = checksum(&bad[16..]);
        bad[12..16].copy_from_slice(&sum.to_le_bytes());
        let e = CompressedAsset::from_bytes(&bad).unwrap_err();
        assert!(e.to_string().contains("joint table"), "{e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

        /// Truncating or corrupting a file anywhere gives an error (or, for a corruption
        /// the checksum happens to miss, a valid asset), never a panic.
        #[test]
        fn truncation_and_corruption_never_panic(
            edits in proptest::collection::vec((0usize..4096, any::<u8>()), 0..6),
            cut in proptest::option::of(0usize..4096),
            fix_header in any::<bool>(),
        ) {
            let mut bytes = sample_asset().to_bytes();
            for (at, v) in edits {
                let n = bytes.len();
                bytes[at % n] ^= v | 1;
            }
            if let Some(cut) = cut {
                bytes.truncate(cut % (bytes.len() + 1));
            }
            if fix_header && bytes.len() >= 16 {
                // Make length and checksum agree so that the structural checks run too.
                let n = bytes.len() as u32;
                bytes[8..12].copy_from_slice(&n.to_le_bytes());
                let sum = checksum(&bytes[16..]);
                bytes[12..16].copy_from_slice(&sum.to_le_bytes());
            }
            if let Ok(asset) = CompressedAsset::from_bytes(&bytes) {
                // What reads also decodes (or says why not), without panicking.
                let _ = asset.to_model();
            } else {
                let e = CompressedAsset::from_bytes(&bytes).unwrap_err().to_string();
                prop_assert!(e.starts_with("compressed clip file:"));
                prop_assert!(!e.contains('\n'));
            }
        }
    }
}
