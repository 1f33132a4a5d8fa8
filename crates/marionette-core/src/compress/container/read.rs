//! The validating reader, for every container version this build reads.

use super::{
    checksum, invalid, CompressedAsset, ContainerClip, ContainerError, ContainerInfo,
    ContainerVersion, BUFFER_ALIGN, CONTAINER_MAGIC, CONTAINER_VERSION,
};
use crate::compress::{CompressedClip, SharedBytes};
use crate::model::MorphSlot;
use crate::skeleton::{JointDef, Skeleton, SkeletonError, NO_PARENT};
use crate::transform::Transform;
use glam::{Quat, Vec3};

/// Fixed bytes of a joint entry (parent, rest pose, name length).
const JOINT_FIXED: usize = 48;
/// Fixed bytes of a version-2 clip entry (name length, errors, sizes, offset, length).
const CLIP_FIXED: usize = 36;

/// Reads the container in `owner`; its clips read their buffers in place in `owner`.
pub(super) fn read(owner: &SharedBytes) -> Result<CompressedAsset, ContainerError> {
    let bytes = (**owner).as_ref();
    let mut r = Reader {
        bytes,
        at: 0,
        owner,
    };
    let head = r.take(16, "header")?;
    let magic = [head[0], head[1], head[2], head[3]];
    if magic != CONTAINER_MAGIC {
        return Err(ContainerError::BadMagic { found: magic });
    }
    let number = u16::from_le_bytes([head[4], head[5]]);
    let Some(version) = ContainerVersion::from_u16(number) else {
        return Err(ContainerError::Version {
            found: number,
            supported: CONTAINER_VERSION,
        });
    };
    if head[6..8] != [0, 0] {
        return Err(invalid("reserved bytes", 6, "not zero"));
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
    match version {
        ContainerVersion::V1 => read_v1(r),
        ContainerVersion::V2 => read_v2(r),
    }
}

/// Version 1: one clip, its figures in the header, the buffer last.
fn read_v1(mut r: Reader<'_>) -> Result<CompressedAsset, ContainerError> {
    let joint_count = r.u32("header")? as usize;
    let slot_count = r.u32("header")? as usize;
    let (shell, threshold, units) = r.settings()?;
    let max_error_cm = r.error_cm()?;
    let p99_error_cm = r.error_cm()?;
    let raw_bytes = r.u64("header")?;
    let name = r.string("clip name")?;
    let source_format = r.string("source format")?;
    let skeleton = r.skeleton(joint_count)?;
    let slots_at = r.at;
    let (morph_slots, rest_weights) = r.morph_slots(slot_count)?;
    let len = r.u32("clip buffer length")? as usize;
    let buffer_at = r.at;
    let buf = r.take(len, "clip buffer")?;
    r.end()?;
    let clip = ContainerClip {
        name,
        max_error_cm,
        p99_error_cm,
        raw_bytes,
        source_key_bytes: None,
        clip: buffer(r.owner, buffer_at, buf.len())?,
    };
    let info = info(source_format, (shell, threshold, units));
    let slots = (morph_slots, rest_weights);
    CompressedAsset::checked(skeleton, slots, info, vec![clip], (slots_at, &[buffer_at]))
}

fn info(source_format: String, (shell, threshold, units): (f32, f32, f32)) -> ContainerInfo {
    ContainerInfo {
        source_format,
        shell_distance_cm: shell,
        error_threshold_cm: threshold,
        units_per_cm: units,
    }
}

/// Version 2: shared tables, a clip table, then the aligned buffers.
fn read_v2(mut r: Reader<'_>) -> Result<CompressedAsset, ContainerError> {
    let joint_count = r.u32("header")? as usize;
    let slot_count = r.u32("header")? as usize;
    let clips_at = r.at;
    let clip_count = r.u32("header")? as usize;
    if clip_count == 0 {
        return Err(invalid("clip count", clips_at, "no clips"));
    }
    let (shell, threshold, units) = r.settings()?;
    let source_format = r.string("source format")?;
    let skeleton = r.skeleton(joint_count)?;
    let slots_at = r.at;
    let (morph_slots, rest_weights) = r.morph_slots(slot_count)?;
    r.room(
        clip_count,
        CLIP_FIXED,
        &format!("clip table ({clip_count} clips)"),
    )?;
    let mut entries = Vec::with_capacity(clip_count);
    for k in 0..clip_count {
        let what = format!("clip {k}");
        let name = r.string(&format!("clip {k} name"))?;
        let max_error_cm = r.error_cm()?;
        let p99_error_cm = r.error_cm()?;
        let raw_bytes = r.u64(&what)?;
        let source = r.u64(&what)?;
        let offset_at = r.at;
        let offset = r.u32(&what)? as usize;
        let len = r.u32(&what)? as usize;
        entries.push((
            name,
            max_error_cm,
            p99_error_cm,
            raw_bytes,
            source,
            offset_at,
            offset,
            len,
        ));
    }
    let mut clips = Vec::with_capacity(clip_count);
    let mut buffers_at = Vec::with_capacity(clip_count);
    for (k, (name, max_error_cm, p99_error_cm, raw_bytes, source, offset_at, offset, len)) in
        entries.into_iter().enumerate()
    {
        // Buffers follow each other in table order, each at the next aligned offset, with
        // zero bytes between: the one canonical layout, so nothing can overlap or hide.
        let expected = r.at.next_multiple_of(BUFFER_ALIGN);
        if offset != expected {
            return Err(invalid(
                format!("clip {k} buffer offset"),
                offset_at,
                format!("{offset} (expected {expected}: the next {BUFFER_ALIGN}-byte boundary)"),
            ));
        }
        let pad_at = r.at;
        let pad = r.take(expected - r.at, &format!("clip {k} buffer padding"))?;
        if pad.iter().any(|&b| b != 0) {
            return Err(invalid(
                format!("clip {k} buffer padding"),
                pad_at,
                "not zero",
            ));
        }
        let buf = r.take(len, &format!("clip {k} buffer"))?;
        clips.push(ContainerClip {
            name,
            max_error_cm,
            p99_error_cm,
            raw_bytes,
            source_key_bytes: (source != 0).then_some(source),
            clip: buffer(r.owner, offset, buf.len())?,
        });
        buffers_at.push(offset);
    }
    r.end()?;
    let info = info(source_format, (shell, threshold, units));
    let slots = (morph_slots, rest_weights);
    CompressedAsset::checked(skeleton, slots, info, clips, (slots_at, &buffers_at))
}

/// The clip buffer at `at`, `len` bytes, read in place.
fn buffer(owner: &SharedBytes, at: usize, len: usize) -> Result<CompressedClip, ContainerError> {
    CompressedClip::from_shared(owner.clone(), at..at + len)
        .map_err(|source| ContainerError::Buffer { at, source })
}

/// A bounds-checked little-endian reader whose errors carry the byte offset.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    /// The buffer `bytes` is, for the clips to share.
    owner: &'a SharedBytes,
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

    fn u64(&mut self, what: &str) -> Result<u64, ContainerError> {
        let s = self.take(8, what)?;
        Ok(u64::from_le_bytes(s.try_into().expect("8 bytes")))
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

    /// Refuses `count` entries of at least `each` bytes that the rest of the file cannot
    /// hold, before anything is allocated for them.
    fn room(&self, count: usize, each: usize, what: &str) -> Result<(), ContainerError> {
        let need = count.checked_mul(each);
        if need.is_none_or(|n| n > self.bytes.len() - self.at) {
            return Err(ContainerError::Truncated {
                what: what.to_string(),
                at: self.at,
                needed: self.at.saturating_add(need.unwrap_or(usize::MAX)),
                got: self.bytes.len(),
            });
        }
        Ok(())
    }

    fn end(&self) -> Result<(), ContainerError> {
        if self.at != self.bytes.len() {
            return Err(invalid(
                "end of file",
                self.at,
                format!("{} trailing bytes", self.bytes.len() - self.at),
            ));
        }
        Ok(())
    }

    /// Shell distance, error threshold and units per cm: finite and > 0.
    fn settings(&mut self) -> Result<(f32, f32, f32), ContainerError> {
        let mut v = [0.0f32; 3];
        for (x, name) in v
            .iter_mut()
            .zip(["shell distance", "error threshold", "units per cm"])
        {
            let at = self.at;
            *x = self.f32("header")?;
            if !(x.is_finite() && *x > 0.0) {
                return Err(invalid(name, at, format!("{x} is not finite and > 0")));
            }
        }
        Ok((v[0], v[1], v[2]))
    }

    /// A measured error, cm: finite and ≥ 0.
    fn error_cm(&mut self) -> Result<f32, ContainerError> {
        let at = self.at;
        let v = self.f32("measured error")?;
        if !(v.is_finite() && v >= 0.0) {
            return Err(invalid("measured error", at, format!("{v} cm")));
        }
        Ok(v)
    }

    fn skeleton(&mut self, joint_count: usize) -> Result<Skeleton, ContainerError> {
        let joints_at = self.at;
        self.room(
            joint_count,
            JOINT_FIXED,
            &format!("joint table ({joint_count} joints)"),
        )?;
        let mut defs = Vec::with_capacity(joint_count);
        for j in 0..joint_count {
            let at = self.at;
            let what = format!("joint {j}");
            let parent = self.u32(&what)?;
            let mut v = [0.0f32; 10];
            for x in &mut v {
                *x = self.f32(&what)?;
            }
            let name = self.string(&format!("joint {j} name"))?;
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
            defs.push(JointDef {
                name,
                parent,
                rest: Transform {
                    translation: Vec3::new(v[0], v[1], v[2]),
                    rotation: Quat::from_xyzw(v[3], v[4], v[5], v[6]),
                    scale: Vec3::new(v[7], v[8], v[9]),
                },
            });
        }
        let (skeleton, _) = Skeleton::new(&defs)
            .map_err(|e: SkeletonError| invalid("joint table", joints_at, e.to_string()))?;
        Ok(skeleton)
    }

    fn morph_slots(
        &mut self,
        slot_count: usize,
    ) -> Result<(Vec<MorphSlot>, Vec<f32>), ContainerError> {
        self.room(
            slot_count,
            8,
            &format!("morph slot table ({slot_count} slots)"),
        )?;
        let mut morph_slots = Vec::with_capacity(slot_count);
        let mut rest_weights = Vec::new();
        for s in 0..slot_count {
            let what = format!("morph slot {s}");
            let joint = self.u32(&what)?;
            let count = self.u32(&what)?;
            self.room(count as usize, 4, &format!("{what} rest weights ({count})"))?;
            let offset = rest_weights.len() as u32;
            for _ in 0..count {
                let at = self.at;
                let w = self.f32(&what)?;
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
        Ok((morph_slots, rest_weights))
    }
}
