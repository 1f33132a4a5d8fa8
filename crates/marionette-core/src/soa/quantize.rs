//! 16-bit keys where the error allows: [`SoaClip::quantized`].
//!
//! Every animated channel of a group (four joints) is range-reduced per lane and component
//! over the clip (`value = min + q · step`, `step = extent / 65535`) and stored as `u16`,
//! halving its bytes. The error is the compression module's own (ACL's) metric with the same
//! [`CompressionSettings`]: virtual vertices at the shell distance along each joint's axes,
//! through the hierarchy, at every sample and halfway between samples, against the lossless
//! layout. While some vertex is over the threshold, the quantized channel on that joint's
//! chain with the largest estimated contribution (step × lever arm) goes back to `f32`.

use super::clip::{SoaClip, SoaCursor, CONSTANT};
use super::local_to_model::soa_local_to_model;
use super::pose::{SoaTransform, LANES};
use super::sample::sample_soa;
use crate::compress::{shell, vertex_error, CompressError, CompressionSettings};
use crate::skeleton::{Skeleton, NO_PARENT};
use glam::{Mat4, Vec4};

/// What quantization kept, and what it cost.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantizationReport {
    /// Animated channels (rotation, translation or scale of a group of four joints).
    pub channels: usize,
    /// Of which stored as 16-bit keys.
    pub quantized: usize,
    /// Largest virtual-vertex error against the lossless layout, centimetres.
    pub max_error_cm: f32,
    /// Bytes of the lossless layout.
    pub lossless_bytes: usize,
    /// Bytes of the quantized layout.
    pub bytes: usize,
}

/// Which channel of a group: 0 rotation, 1 translation, 2 scale.
type ChannelId = (usize, usize);

/// Components of channel `c` (rotation 4, translation and scale 3).
fn channel_width(c: usize) -> usize {
    if c == 0 {
        4
    } else {
        3
    }
}

impl SoaClip {
    /// A copy with 16-bit keys wherever the error stays under `settings`' threshold, and
    /// the report. `self` must be a lossless layout ([`SoaClip::from_clip`]) of a clip of
    /// `skeleton`.
    pub fn quantized(
        &self,
        skeleton: &Skeleton,
        settings: &CompressionSettings,
    ) -> Result<(SoaClip, QuantizationReport), CompressError> {
        settings.validate()?;
        if skeleton.joint_count() != self.joints || self.qstride != 0 {
            return Err(CompressError::Clip {
                clip: self.name.clone(),
                reason: "needs the lossless layout of a clip of this skeleton".into(),
            });
        }
        let animated: Vec<ChannelId> = (0..self.groups.len())
            .flat_map(|g| (0..3).map(move |c| (g, c)))
            .filter(|&(g, c)| self.channel(g, c).offset != CONSTANT)
            .collect();
        let mut keep_f32 = vec![[false; 3]; self.groups.len()];
        let times = self.evaluation_times();
        let reference = self.model_matrices(skeleton, &times);
        let verts = shell(settings.shell_units());
        let threshold = settings.threshold_units();
        loop {
            let candidate = self.with_u16_channels(&keep_f32);
            let model = candidate.model_matrices(skeleton, &times);
            let n = self.joints;
            let (mut worst, mut at) = (0.0f32, (0, 0));
            for (s, (r, m)) in reference.chunks(n).zip(model.chunks(n)).enumerate() {
                for j in 0..n {
                    let e = vertex_error(&r[j], &m[j], &verts);
                    if e > worst {
                        (worst, at) = (e, (s, j));
                    }
                }
            }
            let quantized = animated.iter().filter(|&&(g, c)| !keep_f32[g][c]).count();
            if worst <= threshold || quantized == 0 {
                let report = QuantizationReport {
                    channels: animated.len(),
                    quantized,
                    max_error_cm: worst / settings.units_per_cm,
                    lossless_bytes: self.size_bytes(),
                    bytes: candidate.size_bytes(),
                };
                return Ok((candidate, report));
            }
            let (s, j) = at;
            let pose = &reference[s * n..(s + 1) * n];
            let (g, c) = self
                .largest_contributor(skeleton, &candidate, pose, j, settings.shell_units())
                .expect("a quantized channel exists");
            keep_f32[g][c] = true;
        }
    }

    fn channel(&self, g: usize, c: usize) -> &super::clip::Channel {
        let l = &self.groups[g];
        [&l.rotation, &l.translation, &l.scale][c]
    }

    /// Every sample time and the midpoint of every interval.
    fn evaluation_times(&self) -> Vec<f32> {
        let mut t: Vec<f32> = self.times.clone();
        t.extend(self.times.windows(2).map(|w| 0.5 * (w[0] + w[1])));
        t.sort_by(f32::total_cmp);
        t
    }

    /// Model matrices at `times`, `joints` per time.
    fn model_matrices(&self, skeleton: &Skeleton, times: &[f32]) -> Vec<Mat4> {
        let mut pose = vec![SoaTransform::IDENTITY; self.groups.len()];
        let mut out = vec![Mat4::IDENTITY; times.len() * self.joints];
        let mut cursor = SoaCursor::default();
        for (&t, m) in times.iter().zip(out.chunks_mut(self.joints.max(1))) {
            sample_soa(self, &mut cursor, t, &mut pose);
            soa_local_to_model(skeleton.parents(), &pose, Mat4::IDENTITY, m);
        }
        out
    }

    /// Among the quantized channels of `worst`'s ancestors (and its own), the one whose
    /// step, times its lever arm to `worst`'s shell, is largest.
    fn largest_contributor(
        &self,
        skeleton: &Skeleton,
        candidate: &SoaClip,
        pose: &[Mat4],
        worst: usize,
        shell: f32,
    ) -> Option<ChannelId> {
        let parents = skeleton.parents();
        let target = pose[worst].w_axis.truncate();
        let mut best: Option<(f32, ChannelId)> = None;
        let mut j = worst as u32;
        loop {
            let (g, lane) = (j as usize / LANES, j as usize % LANES);
            let lever = pose[j as usize].w_axis.truncate().distance(target) + shell;
            for c in 0..3 {
                let ch = candidate.channel(g, c);
                if ch.offset == CONSTANT || !ch.quantized {
                    continue;
                }
                let width = channel_width(c);
                let r = ch.range as usize;
                let step = (0..width)
                    .map(|k| candidate.ranges[r + width + k][lane])
                    .fold(0.0f32, f32::max);
                // A rotation component's step turns the joint by up to ~2·step radians.
                let contribution = match c {
                    0 => 2.0 * step * lever,
                    1 => step * 3f32.sqrt(),
                    _ => step * lever,
                };
                if best.is_none_or(|(b, _)| contribution > b) {
                    best = Some((contribution, (g, c)));
                }
            }
            j = parents[j as usize];
            if j == NO_PARENT {
                break;
            }
        }
        best.map(|(_, id)| id).or_else(|| {
            // The worst joint's chain has nothing quantized left: take any quantized channel.
            (0..self.groups.len())
                .flat_map(|g| (0..3).map(move |c| (g, c)))
                .find(|&(g, c)| {
                    let ch = candidate.channel(g, c);
                    ch.offset != CONSTANT && ch.quantized
                })
        })
    }

    /// A copy with every animated channel not marked in `keep_f32` stored as 16-bit keys.
    fn with_u16_channels(&self, keep_f32: &[[bool; 3]]) -> SoaClip {
        let samples = self.times.len();
        let mut out = self.clone();
        let (mut stride, mut qstride) = (0usize, 0usize);
        out.ranges.clear();
        // New offsets, and each quantized channel's range.
        for (g, keep) in keep_f32.iter().enumerate() {
            for (c, &keep) in keep.iter().enumerate() {
                let width = channel_width(c);
                let src = *self.channel(g, c);
                if src.offset == CONSTANT {
                    continue;
                }
                let dst = match c {
                    0 => &mut out.groups[g].rotation,
                    1 => &mut out.groups[g].translation,
                    _ => &mut out.groups[g].scale,
                };
                if keep {
                    dst.offset = stride as u32;
                    stride += width;
                    continue;
                }
                let values = |k: usize| {
                    (0..samples).map(move |s| self.keys[s * self.stride + src.offset as usize + k])
                };
                let (mut mins, mut steps) = (Vec::new(), Vec::new());
                for k in 0..width {
                    let min = values(k).fold(Vec4::splat(f32::INFINITY), Vec4::min);
                    let max = values(k).fold(Vec4::splat(f32::NEG_INFINITY), Vec4::max);
                    mins.push(min);
                    steps.push((max - min) / 65535.0);
                }
                dst.quantized = true;
                dst.offset = qstride as u32;
                dst.range = out.ranges.len() as u32;
                out.ranges.extend(mins);
                out.ranges.extend(steps);
                qstride += 4 * width;
            }
        }
        out.stride = stride;
        out.qstride = qstride;
        out.keys = vec![Vec4::ZERO; samples * stride];
        out.qkeys = vec![0; samples * qstride];
        for s in 0..samples {
            for g in 0..self.groups.len() {
                for c in 0..3 {
                    let width = channel_width(c);
                    let (src, dst) = (*self.channel(g, c), *out.channel(g, c));
                    if src.offset == CONSTANT {
                        continue;
                    }
                    for k in 0..width {
                        let v = self.keys[s * self.stride + src.offset as usize + k];
                        if !dst.quantized {
                            out.keys[s * stride + dst.offset as usize + k] = v;
                            continue;
                        }
                        let r = dst.range as usize;
                        let (min, step) = (out.ranges[r + k], out.ranges[r + width + k]);
                        for lane in 0..LANES {
                            let q = if step[lane] > 0.0 {
                                ((v[lane] - min[lane]) / step[lane])
                                    .round()
                                    .clamp(0.0, 65535.0)
                            } else {
                                0.0
                            };
                            out.qkeys[s * qstride + dst.offset as usize + 4 * k + lane] = q as u16;
                        }
                    }
                }
            }
        }
        out.compute_paths();
        out
    }
}
