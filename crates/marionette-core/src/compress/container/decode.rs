//! Decoding a container's clips into regular [`Clip`]s, for every tool that plays clips.

use super::{invalid, CompressedAsset, ContainerClip, ContainerError};
use crate::clip::{Clip, Interpolation, MorphWeightsTrack, RotationTrack, Vec3Track};
use crate::compress::{
    keyed_components, read_f32, DecompressionJob, TrackDesc, TrackFormat, TrackKind,
};
use crate::model::{Model, ModelError};
use crate::transform::Transform;

/// Most bytes [`CompressedAsset::decode_clip`] may allocate for one decoded clip: 1 GiB.
pub const MAX_DECODED_BYTES: u64 = 1 << 30;

impl CompressedAsset {
    /// Decodes clip `index` into a regular [`Clip`] with one LINEAR (STEP for STEP tracks)
    /// key per grid sample (a single key for constant tracks), every key computed by the
    /// decompressor ([`DecompressionJob`]), and the source's own keys for keyed tracks (their
    /// times, values and tangents, with their interpolation: STEP, LINEAR or CUBICSPLINE).
    /// The raw sampler interpolates between keys exactly as the compressed sampler does
    /// (lerp, shortest-path slerp, Hermite), so sampling the decoded clip at any time gives
    /// the compressed clip's pose (to `f32` rounding). Default (rest-pose) tracks stay
    /// absent, as in the compressed clip.
    pub fn decode_clip(&self, index: usize) -> Result<Clip, ContainerError> {
        let Some(entry) = self.clips.get(index) else {
            return Err(invalid(
                "decoded clip",
                0,
                format!("clip {index} out of range ({} clips)", self.clips.len()),
            ));
        };
        self.decode(entry)
            .map_err(|e| invalid(format!("decoded clip {index}"), 0, e.to_string()))
    }

    fn decode(&self, entry: &ContainerClip) -> Result<Clip, Box<dyn std::error::Error>> {
        let c = &entry.clip;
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
                Vec::with_capacity(match t.format {
                    TrackFormat::Constant => 1,
                    TrackFormat::Keyed => 0,
                    TrackFormat::Segmented => n,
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
                if t.format == TrackFormat::Segmented
                    || (t.format == TrackFormat::Constant && i == 0)
                {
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
            // Keyed tracks: the source's keys; the others: the decoded grid samples.
            let (key_times, keys, interpolation) = if t.format == TrackFormat::Keyed {
                let (key_times, keys) = keyed_keys(t, c.data());
                let interpolation = if t.step {
                    Interpolation::Step
                } else if t.cubic {
                    Interpolation::CubicSpline
                } else {
                    Interpolation::Linear
                };
                (key_times, keys, interpolation)
            } else {
                let keys = v
                    .iter()
                    .map(|x| match t.kind {
                        TrackKind::Translation => x.translation.extend(0.0),
                        TrackKind::Rotation => glam::Vec4::from(x.rotation),
                        TrackKind::Scale => x.scale.extend(0.0),
                    })
                    .collect();
                let interpolation = if t.step {
                    Interpolation::Step
                } else {
                    Interpolation::Linear
                };
                (times[..v.len()].to_vec(), keys, interpolation)
            };
            let label = format!("compressed track {k}");
            if t.kind == TrackKind::Rotation {
                rotations.push(RotationTrack::new_rotation(
                    &label,
                    t.joint,
                    interpolation,
                    key_times,
                    keys.iter().map(|&x| glam::Quat::from_vec4(x)).collect(),
                )?);
                continue;
            }
            let track = Vec3Track::new(
                &label,
                t.joint,
                interpolation,
                key_times,
                keys.iter().map(|x| x.truncate()).collect(),
                1,
            )?;
            if t.kind == TrackKind::Translation {
                translations.push(track);
            } else {
                scales.push(track);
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
        let mut clip = Clip::new(entry.name.clone(), translations, rotations, scales, morph);
        clip.duration = c.duration_secs();
        clip.frame_rate_hz = Some(rate);
        Ok(clip)
    }

    /// A [`Model`] with the skeleton, the morph slots and every decoded clip, in order (no
    /// meshes).
    pub fn to_model(&self) -> Result<Model, ContainerError> {
        let clips = (0..self.clips.len())
            .map(|i| self.decode_clip(i))
            .collect::<Result<Vec<_>, _>>()?;
        Model::new(
            self.skeleton.clone(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            self.morph_slots.clone(),
            self.rest_weights.clone(),
            clips,
        )
        .map_err(|e: ModelError| invalid("decoded model", 0, e.to_string()))
    }
}

/// A keyed track's key times and values (three per key for CUBICSPLINE: in-tangent, value,
/// out-tangent), as stored (validated when the buffer was read).
fn keyed_keys(desc: &TrackDesc, data: &[u8]) -> (Vec<f32>, Vec<glam::Vec4>) {
    let n = desc.key_count as usize;
    let base = desc.key_offset as usize;
    let comps = keyed_components(desc.kind);
    let times = (0..n).map(|k| read_f32(data, base + 4 * k)).collect();
    let count = if desc.cubic { 3 * n } else { n };
    let values_at = base + 4 * n;
    let values = (0..count)
        .map(|i| {
            let mut v = [0.0f32; 4];
            for (c, out) in v.iter_mut().enumerate().take(comps) {
                *out = read_f32(data, values_at + 4 * (comps * i + c));
            }
            glam::Vec4::from_array(v)
        })
        .collect();
    (times, values)
}
