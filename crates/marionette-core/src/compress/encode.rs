//! The compressor and ACL's error metric.

use super::buffer::{self, keys_for_stride, Parts, DATA_PADDING};
use super::{
    sample_rotation, sample_vec3, CompressError, CompressedClip, CompressionSettings,
    DecompressionJob, TrackDesc, TrackFormat, TrackKind, WeightTrackDesc,
};
use crate::clip::Clip;
use crate::local_to_model::local_to_model;
use crate::sampling::{SamplingContext, SamplingJob};
use crate::skeleton::{Skeleton, NO_PARENT};
use crate::transform::Transform;
use glam::{Mat4, Quat, Vec3, Vec4};

/// Most bits per quantized component (the decoder reads 32-bit words at any bit offset).
pub const MAX_BITS: u8 = 24;

/// Most grid samples a clip may have (about 9.7 hours at 120 Hz).
pub const MAX_SAMPLES: u64 = 1 << 22;

/// ACL-style error statistics over every `(sample, joint)` pair, centimetres.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorStats {
    /// Largest virtual-vertex displacement, cm.
    pub max_cm: f32,
    /// 99th percentile of the per-`(sample, joint)` error, cm.
    pub p99_cm: f32,
    /// Share of `(sample, joint)` pairs with error ≤ the threshold, in `[0, 1]`.
    pub share_under_threshold: f32,
    /// Number of `(sample, joint)` pairs measured.
    pub pairs: usize,
    /// Joint of the largest error.
    pub worst_joint: u32,
    /// Time of the largest error, seconds.
    pub worst_time_secs: f32,
}

/// What [`compress`] did and what it cost.
#[derive(Clone, Debug, PartialEq)]
pub struct CompressionReport {
    /// Uncompressed size as ACL counts it: every joint's full transform (rotation 4, translation
    /// 3, scale 3 `f32`) at every grid sample, bytes.
    pub raw_bytes: usize,
    /// The source clip's own key data (times and values of every track), bytes.
    pub clip_key_bytes: usize,
    /// Size of the compressed buffer, bytes.
    pub compressed_bytes: usize,
    /// `raw_bytes / compressed_bytes`.
    pub ratio: f64,
    /// Error measured at every grid sample through the decoder.
    pub error: ErrorStats,
    /// Grid samples and their rate (Hz).
    pub sample_count: u32,
    pub sample_rate_hz: f32,
    /// Joint tracks equal to the rest pose (not stored), constant, quantized, raw.
    pub default_tracks: usize,
    pub constant_tracks: usize,
    pub quantized_tracks: usize,
    pub raw_tracks: usize,
    /// Mean bits per component over quantized tracks.
    pub mean_bits: f32,
    /// Mean key stride over quantized tracks (key reduction: 1 = every sample kept).
    pub mean_stride: f32,
    /// Refinement steps the verification pass needed.
    pub repair_steps: usize,
    /// Trial encodings the relaxation pass measured.
    pub relax_steps: usize,
}

/// Raw clip data resampled on the uniform grid.
struct Grid {
    n: usize,
    joints: usize,
    rate_hz: f32,
    times: Vec<f32>,
    local: Vec<Transform>,
    model: Vec<Mat4>,
}

/// Samples `clip` on its grid (rest pose underneath).
fn resample(
    clip: &Clip,
    skeleton: &Skeleton,
    settings: &CompressionSettings,
) -> Result<Grid, CompressError> {
    let bad = |reason: String| CompressError::Clip {
        clip: clip.name.clone(),
        reason,
    };
    let duration = clip.duration;
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(bad(format!("duration {duration} s")));
    }
    let rate = clip
        .frame_rate_hz
        .filter(|r| r.is_finite() && *r > 0.0)
        .unwrap_or(settings.resample_rate_hz) as f64;
    let frames = (duration as f64 * rate).round();
    if frames + 1.0 > MAX_SAMPLES as f64 {
        return Err(bad(format!(
            "{frames} frames at {rate} Hz exceed the limit of {MAX_SAMPLES} samples"
        )));
    }
    let frames = frames as usize;
    let n = frames + 1;
    // The grid ends exactly at the duration.
    let grid_rate = if frames > 0 {
        frames as f64 / duration as f64
    } else {
        rate
    };
    let times: Vec<f32> = (0..n)
        .map(|i| {
            if i == frames {
                duration
            } else {
                (i as f64 / grid_rate) as f32
            }
        })
        .collect();
    let j = skeleton.joint_count();
    let mut local = Vec::with_capacity(n * j);
    let mut model = vec![Mat4::IDENTITY; n * j];
    let mut context = SamplingContext::new(clip);
    let mut pose = skeleton.rest_pose().to_vec();
    let (offsets, mut weights) = weight_layout(clip)?;
    for (i, &t) in times.iter().enumerate() {
        pose.copy_from_slice(skeleton.rest_pose());
        SamplingJob {
            clip,
            context: &mut context,
            time: t,
            local: &mut pose,
            weights: &mut weights,
            weight_offsets: &offsets,
        }
        .run()?;
        local_to_model(
            skeleton.parents(),
            &pose,
            Mat4::IDENTITY,
            &mut model[i * j..(i + 1) * j],
        );
        local.extend_from_slice(&pose);
    }
    Ok(Grid {
        n,
        joints: j,
        rate_hz: grid_rate as f32,
        times,
        local,
        model,
    })
}

/// A dense weight layout for the clip's weight tracks: offsets by slot, zeroed buffer.
fn weight_layout(clip: &Clip) -> Result<(Vec<u32>, Vec<f32>), CompressError> {
    let slots = clip
        .weights
        .iter()
        .map(|w| w.target as usize + 1)
        .max()
        .unwrap_or(0);
    let mut widths = vec![0usize; slots];
    for w in &clip.weights {
        let at = &mut widths[w.target as usize];
        if *at != 0 && *at != w.width {
            return Err(CompressError::Clip {
                clip: clip.name.clone(),
                reason: format!(
                    "morph slot {} has tracks of widths {} and {}",
                    w.target, at, w.width
                ),
            });
        }
        *at = w.width;
    }
    let mut offsets = Vec::with_capacity(slots);
    let mut total = 0u32;
    for w in widths {
        offsets.push(total);
        total += w as u32;
    }
    Ok((offsets, vec![0.0; total as usize]))
}

/// The three virtual vertices of a joint, in its local frame.
fn shell(shell_units: f32) -> [Vec3; 3] {
    [
        Vec3::X * shell_units,
        Vec3::Y * shell_units,
        Vec3::Z * shell_units,
    ]
}

/// Error of one joint: largest distance between raw and lossy shell vertices.
#[inline]
fn vertex_error(raw: &Mat4, lossy: &Mat4, verts: &[Vec3; 3]) -> f32 {
    verts
        .iter()
        .map(|&v| raw.transform_point3(v).distance(lossy.transform_point3(v)))
        .fold(0.0, f32::max)
}

fn stats_from(
    mut errors: Vec<f32>,
    threshold_units: f32,
    units_per_cm: f32,
    joints: usize,
    times: &[f32],
) -> ErrorStats {
    if errors.is_empty() {
        return ErrorStats {
            share_under_threshold: 1.0,
            ..ErrorStats::default()
        };
    }
    let (worst, &max) = errors
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap_or((0, &0.0));
    let under = errors.iter().filter(|&&e| e <= threshold_units).count();
    let pairs = errors.len();
    errors.sort_unstable_by(f32::total_cmp);
    let p99 = errors[((pairs as f64 * 0.99).ceil() as usize).clamp(1, pairs) - 1];
    ErrorStats {
        max_cm: max / units_per_cm,
        p99_cm: p99 / units_per_cm,
        share_under_threshold: under as f32 / pairs as f32,
        pairs,
        worst_joint: (worst % joints.max(1)) as u32,
        worst_time_secs: times.get(worst / joints.max(1)).copied().unwrap_or(0.0),
    }
}

/// Decompresses every grid sample and returns the per-`(sample, joint)` errors (asset units).
fn grid_errors(
    grid: &Grid,
    skeleton: &Skeleton,
    clip: &CompressedClip,
    shell_units: f32,
) -> Vec<f32> {
    let j = grid.joints;
    let verts = shell(shell_units);
    let mut pose = vec![Transform::IDENTITY; j];
    let mut model = vec![Mat4::IDENTITY; j];
    let mut errors = Vec::with_capacity(grid.n * j);
    for i in 0..grid.n {
        pose.copy_from_slice(skeleton.rest_pose());
        clip.sample_kernel(grid.times[i], &mut pose);
        local_to_model(skeleton.parents(), &pose, Mat4::IDENTITY, &mut model);
        let raw = &grid.model[i * j..(i + 1) * j];
        errors.extend(
            raw.iter()
                .zip(&model)
                .map(|(r, l)| vertex_error(r, l, &verts)),
        );
    }
    errors
}

/// Measures a compressed clip against its source at every grid sample (ACL's metric).
pub fn measure_error(
    clip: &Clip,
    skeleton: &Skeleton,
    compressed: &CompressedClip,
    settings: &CompressionSettings,
) -> Result<ErrorStats, CompressError> {
    settings.validate()?;
    check_fits(compressed, skeleton)?;
    let grid = resample(clip, skeleton, settings)?;
    let errors = grid_errors(&grid, skeleton, compressed, settings.shell_units());
    Ok(stats_from(
        errors,
        settings.threshold_units(),
        settings.units_per_cm,
        grid.joints,
        &grid.times,
    ))
}

fn check_fits(compressed: &CompressedClip, skeleton: &Skeleton) -> Result<(), CompressError> {
    if compressed.joint_count() as usize != skeleton.joint_count() {
        return Err(CompressError::Clip {
            clip: compressed.name().to_string(),
            reason: format!(
                "compressed for {} joints, skeleton has {}",
                compressed.joint_count(),
                skeleton.joint_count()
            ),
        });
    }
    Ok(())
}

/// Measures the error at arbitrary times (for tests and tools): raw clip sampled exactly,
/// compressed clip decoded, both through the hierarchy.
pub struct ErrorEvaluator<'a> {
    clip: &'a Clip,
    skeleton: &'a Skeleton,
    compressed: &'a CompressedClip,
    verts: [Vec3; 3],
    units_per_cm: f32,
    context: SamplingContext,
    offsets: Vec<u32>,
    weights: Vec<f32>,
    lossy_weights: Vec<f32>,
    raw_pose: Vec<Transform>,
    lossy_pose: Vec<Transform>,
    raw_model: Vec<Mat4>,
    lossy_model: Vec<Mat4>,
}

impl<'a> ErrorEvaluator<'a> {
    /// An evaluator for `compressed`, made from `clip` for `skeleton`.
    pub fn new(
        clip: &'a Clip,
        skeleton: &'a Skeleton,
        compressed: &'a CompressedClip,
        settings: &CompressionSettings,
    ) -> Result<Self, CompressError> {
        settings.validate()?;
        check_fits(compressed, skeleton)?;
        let (offsets, weights) = weight_layout(clip)?;
        let j = skeleton.joint_count();
        Ok(ErrorEvaluator {
            clip,
            skeleton,
            compressed,
            verts: shell(settings.shell_units()),
            units_per_cm: settings.units_per_cm,
            context: SamplingContext::new(clip),
            offsets,
            lossy_weights: weights.clone(),
            weights,
            raw_pose: vec![Transform::IDENTITY; j],
            lossy_pose: vec![Transform::IDENTITY; j],
            raw_model: vec![Mat4::IDENTITY; j],
            lossy_model: vec![Mat4::IDENTITY; j],
        })
    }

    /// Largest virtual-vertex error over all joints at `time` (seconds), centimetres.
    pub fn max_error_cm_at(&mut self, time: f32) -> Result<f32, CompressError> {
        let rest = self.skeleton.rest_pose();
        self.raw_pose.copy_from_slice(rest);
        self.lossy_pose.copy_from_slice(rest);
        SamplingJob {
            clip: self.clip,
            context: &mut self.context,
            time,
            local: &mut self.raw_pose,
            weights: &mut self.weights,
            weight_offsets: &self.offsets,
        }
        .run()?;
        DecompressionJob {
            clip: self.compressed,
            time,
            local: &mut self.lossy_pose,
            weights: &mut self.lossy_weights,
            weight_offsets: &self.offsets,
        }
        .run()?;
        let parents = self.skeleton.parents();
        local_to_model(parents, &self.raw_pose, Mat4::IDENTITY, &mut self.raw_model);
        local_to_model(
            parents,
            &self.lossy_pose,
            Mat4::IDENTITY,
            &mut self.lossy_model,
        );
        let max = self
            .raw_model
            .iter()
            .zip(&self.lossy_model)
            .map(|(r, l)| vertex_error(r, l, &self.verts))
            .fold(0.0, f32::max);
        Ok(max / self.units_per_cm)
    }
}

// ---------------------------------------------------------------------------------------
// Per-track encoding.

/// One joint property's samples on the grid, as 4-vectors (rotations x, y, z, w).
struct TrackInput {
    kind: TrackKind,
    joint: u32,
    values: Vec<Vec4>,
    rest: Vec4,
    /// Farthest shell vertex below the joint (asset units), for rotation/scale errors.
    reach: f32,
    /// Rotation: the component to drop, with values flipped so that it is ≥ 0.
    dropped: u8,
}

/// A chosen encoding of one track.
#[derive(Clone)]
enum Choice {
    /// Equal to the rest pose: not stored.
    Default,
    Constant(Vec4),
    Keys {
        desc: TrackDesc,
        bytes: Vec<u8>,
    },
}

fn quat_angle(a: Quat, b: Quat) -> f32 {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    2.0 * (Vec4::from(a) - Vec4::from(b))
        .length()
        .atan2((Vec4::from(a) + Vec4::from(b)).length())
}

impl TrackInput {
    /// Object-space displacement bound of replacing sample value `a` by `b`.
    fn contribution(&self, a: Vec4, b: Vec4) -> f32 {
        match self.kind {
            TrackKind::Rotation => quat_angle(Quat::from_vec4(a), Quat::from_vec4(b)) * self.reach,
            TrackKind::Translation => (a - b).truncate().length(),
            TrackKind::Scale => (a - b).truncate().length() * self.reach,
        }
    }

    fn max_deviation_from(&self, v: Vec4) -> f32 {
        self.values
            .iter()
            .map(|&s| self.contribution(s, v))
            .fold(0.0, f32::max)
    }

    fn mean(&self) -> Vec4 {
        let sum: Vec4 = self.values.iter().copied().sum();
        let m = sum / self.values.len().max(1) as f32;
        if self.kind == TrackKind::Rotation {
            m.normalize_or(self.values[0])
        } else {
            m
        }
    }

    /// The stored components of sample `v` (rotations: the three that are kept).
    fn stored(&self, v: Vec4) -> [f32; 3] {
        if self.kind != TrackKind::Rotation {
            return [v.x, v.y, v.z];
        }
        let a = v.to_array();
        let mut out = [0.0; 3];
        let mut o = 0;
        for (c, &x) in a.iter().enumerate() {
            if c != self.dropped as usize {
                out[o] = x;
                o += 1;
            }
        }
        out
    }

    fn key_positions(&self, stride: u32) -> impl Iterator<Item = usize> + '_ {
        let n = self.values.len() as u32;
        (0..keys_for_stride(n, stride)).map(move |k| (k * stride).min(n - 1) as usize)
    }

    fn encode_quantized(&self, stride: u32, bits: u8) -> (TrackDesc, Vec<u8>) {
        let keys: Vec<[f32; 3]> = self
            .key_positions(stride)
            .map(|p| self.stored(self.values[p]))
            .collect();
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for k in &keys {
            for c in 0..3 {
                min[c] = min[c].min(k[c]);
                max[c] = max[c].max(k[c]);
            }
        }
        let extent = [0, 1, 2].map(|c| (max[c] - min[c]).max(0.0));
        let levels = ((1u32 << bits) - 1) as f32;
        let mut w = BitWriter::default();
        for k in &keys {
            for c in 0..3 {
                let q = if extent[c] > 0.0 {
                    ((k[c] - min[c]) / extent[c] * levels)
                        .round()
                        .clamp(0.0, levels) as u32
                } else {
                    0
                };
                w.put(q, bits as u32);
            }
        }
        let desc = TrackDesc {
            kind: self.kind,
            format: TrackFormat::Quantized,
            bits,
            dropped: self.dropped,
            joint: self.joint,
            stride,
            key_count: keys.len() as u32,
            data_offset: 0,
            min: [min[0], min[1], min[2], 0.0],
            extent,
        };
        (desc, w.finish())
    }

    fn encode_raw(&self) -> (TrackDesc, Vec<u8>) {
        let mut bytes = Vec::new();
        for v in &self.values {
            let width = if self.kind == TrackKind::Rotation {
                4
            } else {
                3
            };
            for &x in &v.to_array()[..width] {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        let desc = TrackDesc {
            kind: self.kind,
            format: TrackFormat::Raw,
            bits: 32,
            dropped: 0,
            joint: self.joint,
            stride: 1,
            key_count: self.values.len() as u32,
            data_offset: 0,
            min: [0.0; 4],
            extent: [0.0; 3],
        };
        (desc, bytes)
    }

    /// Decoded value at grid sample `i` under `choice`.
    fn decoded(&self, choice: &Choice, i: usize) -> Vec4 {
        match choice {
            Choice::Default => self.rest,
            Choice::Constant(v) => *v,
            Choice::Keys { desc, bytes } => {
                let last = (self.values.len() - 1) as u32;
                match self.kind {
                    TrackKind::Rotation => Vec4::from(sample_rotation(desc, bytes, i as f32, last)),
                    _ => sample_vec3(desc, bytes, i as f32, last).extend(0.0),
                }
            }
        }
    }

    fn max_error(&self, choice: &Choice) -> f32 {
        (0..self.values.len())
            .map(|i| self.contribution(self.values[i], self.decoded(choice, i)))
            .fold(0.0, f32::max)
    }

    /// The cheapest encoding whose contribution stays within `budget` (asset units).
    fn choose(&self, budget: f32, max_stride: u32) -> Choice {
        if self.max_deviation_from(self.rest) <= budget {
            return Choice::Default;
        }
        let mean = self.mean();
        if self.max_deviation_from(mean) <= budget {
            return Choice::Constant(mean);
        }
        let mut best: Option<(usize, Choice)> = None;
        let n = self.values.len() as u32;
        let mut stride = 1u32;
        while stride <= max_stride && (stride == 1 || stride < n) {
            let try_bits = |bits: u8| {
                let (desc, mut bytes) = self.encode_quantized(stride, bits);
                bytes.extend_from_slice(&[0u8; DATA_PADDING]);
                let choice = Choice::Keys { desc, bytes };
                (self.max_error(&choice) <= budget, choice)
            };
            let (ok_max, at_max) = try_bits(MAX_BITS);
            if !ok_max {
                break;
            }
            let (mut lo, mut hi, mut found) = (1u8, MAX_BITS, at_max);
            while lo < hi {
                let mid = (lo + hi) / 2;
                let (ok, c) = try_bits(mid);
                if ok {
                    hi = mid;
                    found = c;
                } else {
                    lo = mid + 1;
                }
            }
            let size = keys_for_stride(n, stride) as usize * 3 * hi as usize;
            if best.as_ref().is_none_or(|(s, _)| size < *s) {
                best = Some((size, found));
            }
            stride *= 2;
        }
        match best {
            Some((_, c)) => c,
            None => {
                let (desc, mut bytes) = self.encode_raw();
                bytes.extend_from_slice(&[0u8; DATA_PADDING]);
                Choice::Keys { desc, bytes }
            }
        }
    }
}

#[derive(Default)]
struct BitWriter {
    bytes: Vec<u8>,
    bit: usize,
}

impl BitWriter {
    fn put(&mut self, value: u32, bits: u32) {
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
    fn finish(self) -> Vec<u8> {
        self.bytes
    }
}

/// Compresses `clip` (of `skeleton`) to meet `settings.error_threshold_cm` at every grid
/// sample; returns the clip and a report of its size and measured error.
pub fn compress(
    clip: &Clip,
    skeleton: &Skeleton,
    settings: &CompressionSettings,
) -> Result<(CompressedClip, CompressionReport), CompressError> {
    settings.validate()?;
    let j = skeleton.joint_count();
    weight_layout(clip)?; // rejects a morph slot driven with two widths
    let widths: Vec<usize> = {
        let slots = clip
            .weights
            .iter()
            .map(|w| w.target as usize + 1)
            .max()
            .unwrap_or(0);
        let mut widths = vec![0; slots];
        for w in &clip.weights {
            widths[w.target as usize] = w.width;
        }
        widths
    };
    clip.check_targets(j, &widths)
        .map_err(|e| CompressError::Clip {
            clip: clip.name.clone(),
            reason: e.to_string(),
        })?;
    let grid = resample(clip, skeleton, settings)?;
    let shell_units = settings.shell_units();
    let threshold = settings.threshold_units();
    let verts = shell(shell_units);
    let parents = skeleton.parents();

    // Reach of every joint: the farthest shell vertex of it or any descendant, over samples.
    let mut reach = vec![shell_units; j];
    for i in 0..grid.n {
        let m = &grid.model[i * j..(i + 1) * j];
        for d in 0..j {
            for v in verts {
                let p = m[d].transform_point3(v);
                let mut a = d as u32;
                while a != NO_PARENT {
                    let r = p.distance(m[a as usize].w_axis.truncate());
                    if r > reach[a as usize] {
                        reach[a as usize] = r;
                    }
                    a = parents[a as usize];
                }
            }
        }
    }

    // The properties the clip animates, one compressed track each.
    let mut animated = vec![[false; 3]; j];
    for t in &clip.translations {
        animated[t.target as usize][0] = true;
    }
    for t in &clip.rotations {
        animated[t.target as usize][1] = true;
    }
    for t in &clip.scales {
        animated[t.target as usize][2] = true;
    }
    // Tracks on the path root → joint, for the budget split.
    let mut on_path = vec![0u32; j];
    for k in 0..j {
        let own = animated[k].iter().filter(|&&a| a).count() as u32;
        let p = parents[k];
        on_path[k] = own
            + if p == NO_PARENT {
                0
            } else {
                on_path[p as usize]
            };
    }
    let mut deepest_below = on_path.clone();
    for k in (0..j).rev() {
        let p = parents[k];
        if p != NO_PARENT {
            deepest_below[p as usize] = deepest_below[p as usize].max(deepest_below[k]);
        }
    }

    let mut inputs = Vec::new();
    for k in 0..j {
        let rest = skeleton.rest_pose()[k];
        for (slot, kind) in [
            TrackKind::Translation,
            TrackKind::Rotation,
            TrackKind::Scale,
        ]
        .into_iter()
        .enumerate()
        {
            if !animated[k][slot] {
                continue;
            }
            let samples = (0..grid.n).map(|i| grid.local[i * j + k]);
            let (mut values, rest): (Vec<Vec4>, Vec4) = match kind {
                TrackKind::Translation => (
                    samples.map(|t| t.translation.extend(0.0)).collect(),
                    rest.translation.extend(0.0),
                ),
                TrackKind::Rotation => (
                    samples.map(|t| Vec4::from(t.rotation)).collect(),
                    Vec4::from(rest.rotation),
                ),
                TrackKind::Scale => (
                    samples.map(|t| t.scale.extend(0.0)).collect(),
                    rest.scale.extend(0.0),
                ),
            };
            let mut dropped = 0u8;
            if kind == TrackKind::Rotation {
                let best = (0..4)
                    .max_by(|&a, &b| {
                        let min_abs = |c: usize| {
                            values
                                .iter()
                                .map(|v| v[c].abs())
                                .fold(f32::INFINITY, f32::min)
                        };
                        min_abs(a).total_cmp(&min_abs(b))
                    })
                    .unwrap_or(3);
                dropped = best as u8;
                for v in &mut values {
                    if v[best] < 0.0 {
                        *v = -*v;
                    }
                }
            }
            inputs.push(TrackInput {
                kind,
                joint: k as u32,
                values,
                rest,
                reach: reach[k],
                dropped,
            });
        }
    }

    // Initial choice: a share of the threshold per track on the longest chain through it.
    let mut budgets: Vec<f32> = inputs
        .iter()
        .map(|t| threshold * 0.9 / (deepest_below[t.joint as usize].max(1) as f32).sqrt())
        .collect();
    let max_stride = settings.max_key_stride;
    let mut choices: Vec<Choice> = inputs
        .iter()
        .zip(&budgets)
        .map(|(t, &b)| t.choose(b, max_stride))
        .collect();

    let (offsets, _) = weight_layout(clip)?;
    let build = |choices: &[Choice]| -> Result<CompressedClip, CompressError> {
        assemble(clip, &grid, &inputs, choices, &offsets)
    };
    let mut compressed = build(&choices)?;
    let mut errors = grid_errors(&grid, skeleton, &compressed, shell_units);
    let mut repair_steps = 0;
    let max_steps = 64 + 8 * inputs.len();
    while repair_steps < max_steps {
        let Some((worst, &max)) = errors.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))
        else {
            break;
        };
        if max <= threshold {
            break;
        }
        let (i, joint) = (worst / j, (worst % j) as u32);
        // The track on the worst joint's chain that contributes most at that sample.
        let mut pick: Option<(usize, f32)> = None;
        let mut a = joint;
        while a != NO_PARENT {
            for (ti, t) in inputs.iter().enumerate() {
                if t.joint != a {
                    continue;
                }
                if let Choice::Keys { desc, .. } = &choices[ti] {
                    if desc.format == TrackFormat::Raw {
                        continue;
                    }
                }
                let c = t.contribution(t.values[i], t.decoded(&choices[ti], i));
                if pick.is_none_or(|(_, best)| c > best) {
                    pick = Some((ti, c));
                }
            }
            a = parents[a as usize];
        }
        let Some((ti, c)) = pick else {
            break;
        };
        budgets[ti] = (budgets[ti] * 0.5).min(c * 0.5).max(f32::MIN_POSITIVE);
        choices[ti] = inputs[ti].choose(budgets[ti], max_stride);
        compressed = build(&choices)?;
        errors = grid_errors(&grid, skeleton, &compressed, shell_units);
        repair_steps += 1;
    }

    // Relaxation: where the measured error leaves room, give tracks (largest first) twice
    // their budget and keep the cheaper encoding if the whole clip still meets the threshold.
    let fits = |errors: &[f32]| errors.iter().all(|&e| e <= threshold);
    let mut relax_steps = 0;
    if fits(&errors) {
        for _round in 0..RELAX_ROUNDS {
            let mut order: Vec<usize> = (0..inputs.len()).collect();
            order.sort_by_key(|&ti| std::cmp::Reverse(choice_bits(&choices[ti])));
            let mut changed = false;
            for ti in order {
                if choice_bits(&choices[ti]) == 0 {
                    continue;
                }
                let trial_budget = budgets[ti] * 2.0;
                let trial = inputs[ti].choose(trial_budget, max_stride);
                if choice_bits(&trial) >= choice_bits(&choices[ti]) {
                    continue;
                }
                let previous = std::mem::replace(&mut choices[ti], trial);
                let candidate = build(&choices)?;
                let trial_errors = grid_errors(&grid, skeleton, &candidate, shell_units);
                relax_steps += 1;
                if fits(&trial_errors) {
                    budgets[ti] = trial_budget;
                    compressed = candidate;
                    errors = trial_errors;
                    changed = true;
                } else {
                    choices[ti] = previous;
                }
            }
            if !changed {
                break;
            }
        }
    }

    let stats = stats_from(errors, threshold, settings.units_per_cm, j, &grid.times);
    let mut report = CompressionReport {
        raw_bytes: j * grid.n * 40,
        clip_key_bytes: clip
            .translations
            .iter()
            .chain(&clip.scales)
            .map(|t| t.times.len() * 4 + t.values.len() * 12)
            .chain(
                clip.rotations
                    .iter()
                    .map(|t| t.times.len() * 4 + t.values.len() * 16),
            )
            .chain(
                clip.weights
                    .iter()
                    .map(|t| t.times.len() * 4 + t.values.len() * 4),
            )
            .sum(),
        compressed_bytes: compressed.size_bytes(),
        ratio: (j * grid.n * 40) as f64 / compressed.size_bytes() as f64,
        error: stats,
        sample_count: grid.n as u32,
        sample_rate_hz: grid.rate_hz,
        default_tracks: 0,
        constant_tracks: 0,
        quantized_tracks: 0,
        raw_tracks: 0,
        mean_bits: 0.0,
        mean_stride: 0.0,
        repair_steps,
        relax_steps,
    };
    let (mut bits, mut strides) = (0.0f32, 0.0f32);
    for c in &choices {
        match c {
            Choice::Default => report.default_tracks += 1,
            Choice::Constant(_) => report.constant_tracks += 1,
            Choice::Keys { desc, .. } if desc.format == TrackFormat::Raw => report.raw_tracks += 1,
            Choice::Keys { desc, .. } => {
                report.quantized_tracks += 1;
                bits += desc.bits as f32;
                strides += desc.stride as f32;
            }
        }
    }
    if report.quantized_tracks > 0 {
        report.mean_bits = bits / report.quantized_tracks as f32;
        report.mean_stride = strides / report.quantized_tracks as f32;
    }
    Ok((compressed, report))
}

/// Rounds of the relaxation pass.
const RELAX_ROUNDS: usize = 3;

/// Stored size of a choice, bits.
fn choice_bits(c: &Choice) -> usize {
    match c {
        Choice::Default => 0,
        Choice::Constant(_) => 128,
        Choice::Keys { desc, bytes } => match desc.format {
            TrackFormat::Quantized => desc.key_count as usize * 3 * desc.bits as usize,
            _ => (bytes.len() - DATA_PADDING) * 8,
        },
    }
}

/// Lays the chosen tracks and the raw weight samples into one buffer.
fn assemble(
    clip: &Clip,
    grid: &Grid,
    inputs: &[TrackInput],
    choices: &[Choice],
    offsets: &[u32],
) -> Result<CompressedClip, CompressError> {
    let mut data = Vec::new();
    let mut tracks = Vec::new();
    for (t, c) in inputs.iter().zip(choices) {
        match c {
            Choice::Default => {}
            Choice::Constant(v) => tracks.push(TrackDesc {
                kind: t.kind,
                format: TrackFormat::Constant,
                bits: 0,
                dropped: 0,
                joint: t.joint,
                stride: 1,
                key_count: 1,
                data_offset: 0,
                min: v.to_array(),
                extent: [0.0; 3],
            }),
            Choice::Keys { desc, bytes } => {
                let mut desc = *desc;
                desc.data_offset = data.len() as u32;
                data.extend_from_slice(&bytes[..bytes.len() - DATA_PADDING]);
                tracks.push(desc);
            }
        }
    }
    // Morph weights: raw f32 at every grid sample.
    let mut weights = Vec::new();
    if !clip.weights.is_empty() {
        let mut context = SamplingContext::new(clip);
        let (_, mut buffer) = weight_layout(clip)?;
        let mut pose = vec![Transform::IDENTITY; grid.joints];
        let mut per_track: Vec<Vec<u8>> = vec![Vec::new(); clip.weights.len()];
        for &t in &grid.times {
            SamplingJob {
                clip,
                context: &mut context,
                time: t,
                local: &mut pose,
                weights: &mut buffer,
                weight_offsets: offsets,
            }
            .run()?;
            for (w, out) in clip.weights.iter().zip(&mut per_track) {
                let at = offsets[w.target as usize] as usize;
                for &x in &buffer[at..at + w.width] {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
        for (w, bytes) in clip.weights.iter().zip(per_track) {
            weights.push(WeightTrackDesc {
                slot: w.target,
                width: w.width as u32,
                data_offset: data.len() as u32,
            });
            data.extend_from_slice(&bytes);
        }
    }
    Ok(buffer::write(&Parts {
        name: &clip.name,
        duration_secs: clip.duration,
        sample_rate_hz: grid.rate_hz,
        sample_count: grid.n as u32,
        joint_count: grid.joints as u32,
        tracks: &tracks,
        weights: &weights,
        data: &data,
    })?)
}
