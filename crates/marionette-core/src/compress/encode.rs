//! The compressor and ACL's error metric.

use super::buffer::{self, BitWriter, Parts, DATA_PADDING, MAX_SEGMENT_SAMPLES};
use super::{
    component_bits, components, interpolate, keyed_bytes, put_segment_header, sample_keyed,
    sample_segment, CompressError, CompressedClip, CompressionSettings, DecompressionJob, SegKeys,
    Segment, TrackDesc, TrackFormat, TrackKind, WeightTrackDesc, RAW_BITS, STEP_SNAP,
};
use crate::clip::{Clip, Interpolation};
use crate::local_to_model::local_to_model;
use crate::sampling::{SamplingContext, SamplingJob};
use crate::skeleton::{Skeleton, NO_PARENT};
use crate::transform::Transform;
use glam::{Mat4, Quat, Vec3, Vec4};

/// Most bits per quantized component (the decoder reads 32-bit words at any bit offset).
pub const MAX_BITS: u8 = 24;

/// Most grid samples a clip may have (about 9.7 hours at 120 Hz).
pub const MAX_SAMPLES: u64 = 1 << 22;

/// ACL-style error statistics over every `(time, joint)` pair, centimetres: the times are the
/// raw clip's key times, the grid samples and a quarter, half and three quarters of the way between consecutive
/// ones of each.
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
    /// The source clip's own key data (times and values of every track), bytes: the same as
    /// [`CompressionReport::source_key_bytes`].
    pub clip_key_bytes: usize,
    /// The source clip's own key data, bytes: 4 per key time and 4 per stored component
    /// (CUBICSPLINE tangents included), summed over its tracks.
    pub source_key_bytes: usize,
    /// Size of the compressed buffer, bytes.
    pub compressed_bytes: usize,
    /// `raw_bytes / compressed_bytes` (ACL's ratio).
    pub ratio: f64,
    /// `source_key_bytes / compressed_bytes`.
    pub ratio_vs_source: f64,
    /// Error measured through the decoder at the raw clip's key times, at every grid sample,
    /// and at a quarter, half and three quarters of the way between consecutive ones of each (see [`measure_error`]).
    pub error: ErrorStats,
    /// Grid samples.
    pub sample_count: u32,
    /// Grid sample rate, Hz.
    pub sample_rate_hz: f32,
    /// Grid samples per segment.
    pub segment_samples: u32,
    /// Joint tracks equal to the rest pose (not stored).
    pub default_tracks: usize,
    /// Joint tracks stored as one constant value.
    pub constant_tracks: usize,
    /// Joint tracks stored as quantized keys.
    pub quantized_tracks: usize,
    /// Joint tracks stored as raw `f32` keys.
    pub raw_tracks: usize,
    /// Joint tracks stored as the source's own keys (fewer bytes than the grid).
    pub keyed_tracks: usize,
    /// Mean bits per component over the quantized segments of quantized tracks.
    pub mean_bits: f32,
    /// Mean key stride over the same segments (key reduction: 1 = every sample kept).
    pub mean_stride: f32,
    /// Refinement steps the verification pass needed.
    pub repair_steps: usize,
    /// Trial encodings the relaxation pass measured.
    pub relax_steps: usize,
}

/// Raw clip data resampled on the uniform grid, and the raw clip at the evaluation times.
struct Grid {
    n: usize,
    joints: usize,
    rate_hz: f32,
    times: Vec<f32>,
    local: Vec<Transform>,
    /// Where the error is measured: every grid sample, every raw key time, and a quarter, half
    /// and three quarters of the way between consecutive ones of each (sorted).
    eval_times: Vec<f32>,
    /// Grid position of each evaluation time, as the decoder computes it.
    eval_pos: Vec<f32>,
    /// The raw clip at the evaluation times: local and model poses, `joints` per time.
    eval_local: Vec<Transform>,
    eval_model: Vec<Mat4>,
}

/// Where the error is measured between consecutive grid samples and between consecutive raw
/// keys, as fractions of the interval.
const EVAL_FRACTIONS: [f32; 3] = [0.25, 0.5, 0.75];

/// Most grid rate the key-lattice search tries, Hz.
const MAX_LATTICE_HZ: u32 = 240;
/// Resampling alone (the raw clip on the grid, linear between samples, no quantization)
/// may use this share of the threshold at the evaluation times; the grid rate is doubled
/// until it does.
const RESAMPLING_SHARE: f32 = 0.25;
/// Most doublings of the grid rate.
const MAX_DOUBLINGS: u32 = 9;
/// Most joint transforms a doubled grid may sample (its samples and evaluation times, every
/// joint): 2^22, about 200 MB, so that refining the grid of a long or hostile clip stays far
/// below the memory the clip itself justifies.
const MAX_DOUBLED_GRID_POSES: u64 = 1 << 22;
/// Pairs whose resampling error alone exceeds this share of the threshold cannot be repaired
/// by spending bits (a STEP key off every grid the search tried): they are reported, not
/// targeted.
const UNFIXABLE_SHARE: f32 = 0.5;

/// Every key time of the clip within `[0, duration]`, sorted, without duplicates.
fn key_times(clip: &Clip) -> Vec<f32> {
    let mut keys: Vec<f32> = clip
        .all_times()
        .flat_map(|t| t.iter().copied())
        .filter(|t| (0.0..=clip.duration).contains(t))
        .collect();
    keys.sort_by(f32::total_cmp);
    keys.dedup();
    keys
}

/// The smallest integer rate (≤ [`MAX_LATTICE_HZ`]) whose grid holds every key (to 1% of a
/// frame).
fn key_lattice_hz(keys: &[f32]) -> Option<f32> {
    (1..=MAX_LATTICE_HZ).map(|r| r as f32).find(|&r| {
        keys.iter().all(|&t| {
            let f = t as f64 * r as f64;
            (f - f.round()).abs() < 0.01
        })
    })
}

/// The first grid rate to try: the clip's frame rate, else the coarsest rate whose grid
/// holds every key, else [`CompressionSettings::resample_rate_hz`].
fn base_rate_hz(clip: &Clip, keys: &[f32], settings: &CompressionSettings) -> f64 {
    clip.frame_rate_hz
        .filter(|r| r.is_finite() && *r > 0.0)
        .or_else(|| key_lattice_hz(keys))
        .unwrap_or(settings.resample_rate_hz) as f64
}

/// Frames (grid intervals) for `rate` over the clip, refusing grids over [`MAX_SAMPLES`].
fn frames_for(clip: &Clip, rate: f64) -> Result<usize, CompressError> {
    let duration = clip.duration;
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(CompressError::Clip {
            clip: clip.name.clone(),
            reason: format!("duration {duration} s"),
        });
    }
    let frames = (duration as f64 * rate).round();
    if frames + 1.0 > MAX_SAMPLES as f64 {
        return Err(CompressError::Clip {
            clip: clip.name.clone(),
            reason: format!(
                "{frames} frames at {rate} Hz exceed the limit of {MAX_SAMPLES} samples"
            ),
        });
    }
    Ok(frames as usize)
}

/// Samples `clip` on a grid of `frames` intervals ending at the duration (rest pose
/// underneath), and at the evaluation times.
fn build_grid(
    clip: &Clip,
    skeleton: &Skeleton,
    frames: usize,
    fallback_rate: f64,
    keys: &[f32],
) -> Result<Grid, CompressError> {
    let duration = clip.duration;
    let n = frames + 1;
    // The grid ends exactly at the duration.
    let grid_rate = if frames > 0 {
        frames as f64 / duration as f64
    } else {
        fallback_rate
    };
    // Grid times, snapped onto a raw key within 1% of a frame (so that a STEP key on the grid
    // is sampled at its own time, not an f32 rounding before it).
    let snap = 0.01 / grid_rate;
    let times: Vec<f32> = (0..n)
        .map(|i| {
            if i == frames {
                return duration;
            }
            let t = i as f64 / grid_rate;
            let at = keys.partition_point(|&k| (k as f64) < t);
            [at.checked_sub(1), Some(at)]
                .into_iter()
                .flatten()
                .filter_map(|k| keys.get(k))
                .find(|&&k| (k as f64 - t).abs() < snap)
                .copied()
                .unwrap_or(t as f32)
        })
        .collect();
    // A quarter, half and three quarters of the way: a cubic's departure from the chord can
    // vanish at the midpoint (an S-shaped Hermite segment), not at all three.
    let between = |w: &[f32]| EVAL_FRACTIONS.map(|a| w[0] + (w[1] - w[0]) * a);
    let mut eval_times: Vec<f32> = times
        .iter()
        .chain(keys)
        .copied()
        .chain(times.windows(2).flat_map(between))
        .chain(keys.windows(2).flat_map(between))
        .collect();
    eval_times.sort_by(f32::total_cmp);
    let close = (1e-4 / grid_rate) as f32;
    eval_times.dedup_by(|b, a| *b - *a <= close);
    let rate_f32 = grid_rate as f32;
    let last = (n - 1) as f32;
    let eval_pos = eval_times
        .iter()
        .map(|&t| (t.clamp(0.0, duration) * rate_f32).clamp(0.0, last))
        .collect();
    let j = skeleton.joint_count();
    let mut context = SamplingContext::new(clip);
    let (offsets, mut weights) = weight_layout(clip)?;
    let mut pose = skeleton.rest_pose().to_vec();
    let mut sample = |t: f32, local: &mut Vec<Transform>| -> Result<(), CompressError> {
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
        local.extend_from_slice(&pose);
        Ok(())
    };
    let mut local = Vec::with_capacity(n * j);
    for &t in &times {
        sample(t, &mut local)?;
    }
    let mut eval_local = Vec::with_capacity(eval_times.len() * j);
    for &t in &eval_times {
        sample(t, &mut eval_local)?;
    }
    let mut eval_model = vec![Mat4::IDENTITY; eval_times.len() * j];
    for (pose, model) in eval_local
        .chunks(j.max(1))
        .zip(eval_model.chunks_mut(j.max(1)))
    {
        local_to_model(skeleton.parents(), pose, Mat4::IDENTITY, model);
    }
    Ok(Grid {
        n,
        joints: j,
        rate_hz: grid_rate as f32,
        times,
        local,
        eval_times,
        eval_pos,
        eval_local,
        eval_model,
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
pub(crate) fn shell(shell_units: f32) -> [Vec3; 3] {
    [
        Vec3::X * shell_units,
        Vec3::Y * shell_units,
        Vec3::Z * shell_units,
    ]
}

/// Error of one joint: largest distance between raw and lossy shell vertices.
#[inline]
pub(crate) fn vertex_error(raw: &Mat4, lossy: &Mat4, verts: &[Vec3; 3]) -> f32 {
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

/// Decompresses the clip at every evaluation time (grid samples, raw key times and the
/// midpoints between them) and returns the per-`(time, joint)` errors (asset units).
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
    let mut errors = Vec::with_capacity(grid.eval_times.len() * j);
    for (i, &t) in grid.eval_times.iter().enumerate() {
        pose.copy_from_slice(skeleton.rest_pose());
        clip.sample_kernel(t, &mut pose);
        local_to_model(skeleton.parents(), &pose, Mat4::IDENTITY, &mut model);
        let raw = &grid.eval_model[i * j..(i + 1) * j];
        errors.extend(
            raw.iter()
                .zip(&model)
                .map(|(r, l)| vertex_error(r, l, &verts)),
        );
    }
    errors
}

/// Measures a compressed clip against its source (ACL's metric) at the raw clip's key times,
/// the compressed clip's grid samples, and a quarter, half and three quarters of the way
/// between consecutive ones of each —
/// the times [`compress`] measures, so the result equals its report.
pub fn measure_error(
    clip: &Clip,
    skeleton: &Skeleton,
    compressed: &CompressedClip,
    settings: &CompressionSettings,
) -> Result<ErrorStats, CompressError> {
    settings.validate()?;
    check_fits(compressed, skeleton)?;
    let keys = key_times(clip);
    let grid = build_grid(
        clip,
        skeleton,
        compressed.sample_count().saturating_sub(1) as usize,
        compressed.sample_rate_hz() as f64,
        &keys,
    )?;
    let errors = grid_errors(&grid, skeleton, compressed, settings.shell_units());
    Ok(stats_from(
        errors,
        settings.threshold_units(),
        settings.units_per_cm,
        grid.joints,
        &grid.eval_times,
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
        self.sample_both(time)?;
        let max = self
            .raw_model
            .iter()
            .zip(&self.lossy_model)
            .map(|(r, l)| vertex_error(r, l, &self.verts))
            .fold(0.0, f32::max);
        Ok(max / self.units_per_cm)
    }

    /// Each joint's virtual-vertex error at `time` (seconds), centimetres, into `out` (at
    /// least one per joint); the largest is [`ErrorEvaluator::max_error_cm_at`].
    pub fn joint_errors_cm_at(&mut self, time: f32, out: &mut [f32]) -> Result<(), CompressError> {
        crate::animation::job::check_len("joint errors", self.skeleton.joint_count(), out.len())?;
        self.sample_both(time)?;
        for ((o, r), l) in out.iter_mut().zip(&self.raw_model).zip(&self.lossy_model) {
            *o = vertex_error(r, l, &self.verts) / self.units_per_cm;
        }
        Ok(())
    }

    /// Samples the raw and the compressed clip at `time` into the model matrices.
    fn sample_both(&mut self, time: f32) -> Result<(), CompressError> {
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
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Per-track encoding.

/// Grid samples per segment the encoder writes.
pub const SEGMENT_SAMPLES: u32 = 16;

/// One joint property's samples on the grid, as 4-vectors (rotations x, y, z, w).
struct TrackInput {
    kind: TrackKind,
    joint: u32,
    values: Vec<Vec4>,
    rest: Vec4,
    /// Farthest shell vertex below the joint (asset units), for rotation/scale errors.
    reach: f32,
    /// The track's table row when stored in segments (its range over every sample).
    desc: TrackDesc,
    /// The inverse of the row's basis: stored components to range coordinates.
    inverse: Quat,
}

/// One track's keys in one segment, as the encoder holds them.
#[derive(Clone)]
struct SegChoice {
    keys: SegKeys,
    /// Key bytes followed by [`DATA_PADDING`] zero bytes.
    bytes: Vec<u8>,
}

impl SegChoice {
    /// Stored size, bits (header, sub-range, keys).
    fn bits(&self) -> usize {
        let header =
            1 + usize::from(self.keys.stride != 1) + if self.keys.range.is_some() { 6 } else { 0 };
        (header + self.bytes.len() - DATA_PADDING) * 8
    }
}

/// A chosen encoding of one track.
#[derive(Clone)]
enum Choice {
    /// Equal to the rest pose: not stored.
    Default,
    Constant(Vec4),
    Segments(Vec<SegChoice>),
    /// The source's own keys: the track's row (offset 0) and its times and values with
    /// [`DATA_PADDING`] zero bytes after them.
    Keyed(TrackDesc, Vec<u8>),
}

/// Segment layout of the grid.
#[derive(Clone, Copy)]
struct Layout {
    samples: u32,
    segment_samples: u32,
    segments: u32,
}

impl Layout {
    fn new(samples: u32) -> Layout {
        let g = SEGMENT_SAMPLES;
        Layout {
            samples,
            segment_samples: g,
            segments: buffer::segment_count(samples, g),
        }
    }
    fn segment(&self, s: u32) -> Segment {
        Segment::new(s, self.segment_samples, self.segments, self.samples)
    }
    /// The segment that grid position `pos` reads, as the decoder computes it.
    fn segment_at(&self, pos: f32) -> u32 {
        ((pos / self.segment_samples as f32) as u32).min(self.segments - 1)
    }
}

/// The principal axes of a point set (eigenvectors of its covariance, cyclic Jacobi), as
/// the rotation whose columns they are; identity for fewer than two points.
fn principal_axes(points: &[Vec3]) -> Quat {
    if points.len() < 2 {
        return Quat::IDENTITY;
    }
    let n = points.len() as f64;
    let mean = points.iter().fold([0.0f64; 3], |m, p| {
        [m[0] + p.x as f64, m[1] + p.y as f64, m[2] + p.z as f64]
    });
    let mean = mean.map(|m| m / n);
    let mut a = [[0.0f64; 3]; 3];
    for p in points {
        let d = [
            p.x as f64 - mean[0],
            p.y as f64 - mean[1],
            p.z as f64 - mean[2],
        ];
        for r in 0..3 {
            for c in 0..3 {
                a[r][c] += d[r] * d[c] / n;
            }
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0f64]];
    for _sweep in 0..32 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off <= 1e-30 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() <= 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            a[p] = [0, 1, 2].map(|k| c * row_p[k] - s * row_q[k]);
            a[q] = [0, 1, 2].map(|k| s * row_p[k] + c * row_q[k]);
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let col = |k: usize| Vec3::new(v[0][k] as f32, v[1][k] as f32, v[2][k] as f32);
    let (x, y) = (col(0).normalize_or(Vec3::X), col(1).normalize_or(Vec3::Y));
    // A right-handed orthonormal frame from the first two axes.
    let z = x.cross(y).normalize_or(Vec3::Z);
    let y = z.cross(x);
    let q = Quat::from_mat3(&glam::Mat3::from_cols(x, y, z)).normalize();
    if q.is_finite() {
        q
    } else {
        Quat::IDENTITY
    }
}

fn quat_angle(a: Quat, b: Quat) -> f32 {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    2.0 * (Vec4::from(a) - Vec4::from(b))
        .length()
        .atan2((Vec4::from(a) + Vec4::from(b)).length())
}

impl TrackInput {
    fn new(
        kind: TrackKind,
        joint: u32,
        values: Vec<Vec4>,
        rest: Vec4,
        reach: f32,
        dropped: u8,
        step: bool,
    ) -> TrackInput {
        let mut t = TrackInput {
            kind,
            joint,
            values,
            rest,
            reach,
            desc: TrackDesc {
                kind,
                format: TrackFormat::Segmented,
                dropped,
                step,
                joint,
                min: [0.0; 4],
                extent: [0.0; 3],
                basis: Quat::IDENTITY,
                cubic: false,
                key_count: 0,
                key_offset: 0,
            },
            inverse: Quat::IDENTITY,
        };
        let stored: Vec<Vec3> = t
            .values
            .iter()
            .map(|&v| Vec3::from_array(t.stored(v)))
            .collect();
        t.desc.basis = principal_axes(&stored);
        t.inverse = t.desc.basis.inverse();
        let mut min = Vec3::INFINITY;
        let mut max = Vec3::NEG_INFINITY;
        for &c in &stored {
            let u = t.inverse * c;
            min = min.min(u);
            max = max.max(u);
        }
        t.desc.min = [min.x, min.y, min.z, 0.0];
        t.desc.extent = (max - min).max(Vec3::ZERO).to_array();
        t
    }

    /// Object-space displacement bound of replacing sample value `a` by `b`.
    fn contribution(&self, a: Vec4, b: Vec4) -> f32 {
        match self.kind {
            TrackKind::Rotation => quat_angle(Quat::from_vec4(a), Quat::from_vec4(b)) * self.reach,
            TrackKind::Translation => (a - b).truncate().length(),
            TrackKind::Scale => (a - b).truncate().length() * self.reach,
        }
    }

    /// This property of a raw pose, as a 4-vector.
    fn of(&self, pose: &Transform) -> Vec4 {
        match self.kind {
            TrackKind::Translation => pose.translation.extend(0.0),
            TrackKind::Rotation => Vec4::from(pose.rotation),
            TrackKind::Scale => pose.scale.extend(0.0),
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
            if c != self.desc.dropped as usize {
                out[o] = x;
                o += 1;
            }
        }
        out
    }

    /// Sample `p` normalized to the track's range, per stored component.
    fn normalized(&self, p: usize) -> [f32; 3] {
        let c = (self.inverse * Vec3::from_array(self.stored(self.values[p]))).to_array();
        [0, 1, 2].map(|i| {
            if self.desc.extent[i] > 0.0 {
                (c[i] - self.desc.min[i]) / self.desc.extent[i]
            } else {
                0.0
            }
        })
    }

    /// Keys of segment `seg` at `stride` and `bits` (with a sub-range or not).
    fn encode_segment(
        &self,
        seg: &Segment,
        stride: u32,
        bits: u8,
        with_range: bool,
        adaptive: bool,
    ) -> SegChoice {
        let key_count = seg.keys(stride);
        let positions = (0..key_count).map(|k| (seg.start + seg.key_offset(k, stride)) as usize);
        let mut bytes;
        let mut range = None;
        let mut comp_bits = [bits; 3];
        if bits == RAW_BITS {
            let width = components(self.kind, bits);
            bytes = Vec::with_capacity(key_count as usize * width * 4 + DATA_PADDING);
            for p in positions {
                for &x in &self.values[p].to_array()[..width] {
                    bytes.extend_from_slice(&x.to_le_bytes());
                }
            }
        } else {
            let keys: Vec<[f32; 3]> = positions.map(|p| self.normalized(p)).collect();
            let (mut lo, mut hi) = ([0.0f32; 3], [1.0f32; 3]);
            if with_range {
                let mut r = [0u8; 6];
                for c in 0..3 {
                    let mn = keys.iter().map(|k| k[c]).fold(f32::INFINITY, f32::min);
                    let mx = keys.iter().map(|k| k[c]).fold(f32::NEG_INFINITY, f32::max);
                    let q_lo = (mn * 255.0).floor().clamp(0.0, 255.0) as u32;
                    let q_hi = (mx * 255.0).ceil().clamp(q_lo as f32, 255.0) as u32;
                    r[c] = q_lo as u8;
                    r[3 + c] = (q_hi - q_lo) as u8;
                    lo[c] = r[c] as f32 / 255.0;
                    hi[c] = r[3 + c] as f32 / 255.0;
                }
                range = Some(r);
            }
            comp_bits = component_bits(&self.desc, bits, range, adaptive);
            let mut w = BitWriter::default();
            for k in &keys {
                for c in 0..3 {
                    let b = comp_bits[c] as u32;
                    if b == 0 {
                        continue;
                    }
                    let levels = ((1u32 << b) - 1) as f32;
                    // `hi` holds the sub-range's extent (or 1 without one).
                    let x = if range.is_some() {
                        if hi[c] > 0.0 {
                            (k[c] - lo[c]) / hi[c]
                        } else {
                            0.0
                        }
                    } else {
                        k[c]
                    };
                    let q = (x * levels).round().clamp(0.0, levels) as u32;
                    w.put(q, b);
                }
            }
            bytes = w.finish();
        }
        let len = bytes.len();
        bytes.reserve_exact(DATA_PADDING);
        bytes.extend_from_slice(&[0u8; DATA_PADDING]);
        SegChoice {
            keys: SegKeys {
                bits,
                comp_bits,
                adaptive: adaptive && bits != RAW_BITS,
                stride,
                range,
                key_count,
                keys_at: 0,
                end: len,
            },
            bytes,
        }
    }

    /// Decoded value at grid position `pos` under segment choices `segs`.
    fn decoded_segments(&self, layout: &Layout, segs: &[SegChoice], pos: f32) -> Vec4 {
        let s = layout.segment_at(pos);
        let seg = layout.segment(s);
        let cur = &segs[s as usize];
        let next = segs.get(s as usize + 1);
        sample_segment(
            &self.desc,
            &cur.bytes,
            &cur.keys,
            &seg,
            next.map(|n| &n.keys),
            next.map_or(&[][..], |n| &n.bytes),
            pos - seg.start as f32,
        )
    }

    /// Decoded value at grid position `pos` (time `time`) under `choice`.
    fn decoded(&self, layout: &Layout, choice: &Choice, pos: f32, time: f32) -> Vec4 {
        match choice {
            Choice::Default => self.rest,
            Choice::Constant(v) => *v,
            Choice::Segments(segs) => self.decoded_segments(layout, segs, pos),
            Choice::Keyed(desc, bytes) => sample_keyed(desc, bytes, time),
        }
    }

    /// The source's own keys for this property, if one source track drives it and its
    /// keys are fewer bytes than `than` (the track's segmented size).
    fn keyed(&self, clip: &Clip, than: usize) -> Option<Choice> {
        let mut desc = TrackDesc {
            format: TrackFormat::Keyed,
            basis: Quat::IDENTITY,
            dropped: 0,
            min: [0.0; 4],
            extent: [0.0; 3],
            ..self.desc
        };
        let mut bytes = Vec::new();
        let (interpolation, times) = match self.kind {
            TrackKind::Rotation => {
                let mut it = clip.rotations.iter().filter(|t| t.target == self.joint);
                let (Some(t), None) = (it.next(), it.next()) else {
                    return None;
                };
                for q in &t.values {
                    for x in q.to_array() {
                        bytes.extend_from_slice(&x.to_le_bytes());
                    }
                }
                (t.interpolation, &t.times)
            }
            kind => {
                let tracks = if kind == TrackKind::Translation {
                    &clip.translations
                } else {
                    &clip.scales
                };
                let mut it = tracks.iter().filter(|t| t.target == self.joint);
                let (Some(t), None) = (it.next(), it.next()) else {
                    return None;
                };
                for v in &t.values {
                    for x in v.to_array() {
                        bytes.extend_from_slice(&x.to_le_bytes());
                    }
                }
                (t.interpolation, &t.times)
            }
        };
        desc.step = interpolation == Interpolation::Step;
        desc.cubic = interpolation == Interpolation::CubicSpline;
        desc.key_count = times.len() as u32;
        let size = keyed_bytes(self.kind, desc.cubic, desc.key_count) + 8;
        if times.is_empty() || size >= than {
            return None;
        }
        let mut all: Vec<u8> = times.iter().flat_map(|t| t.to_le_bytes()).collect();
        all.extend_from_slice(&bytes);
        all.extend_from_slice(&[0u8; DATA_PADDING]);
        Some(Choice::Keyed(desc, all))
    }

    /// Largest contribution over the samples segment `s` owns, with `cur` as its keys and
    /// `next` as the next segment's.
    fn segment_error(
        &self,
        seg: &Segment,
        cur: &SegChoice,
        next: Option<&SegChoice>,
        limit: f32,
    ) -> f32 {
        let mut worst = 0.0f32;
        for o in 0..seg.owned {
            let v = sample_segment(
                &self.desc,
                &cur.bytes,
                &cur.keys,
                seg,
                next.map(|n| &n.keys),
                next.map_or(&[][..], |n| &n.bytes),
                o as f32,
            );
            worst = worst.max(self.contribution(self.values[(seg.start + o) as usize], v));
            if worst > limit {
                break;
            }
        }
        worst
    }

    /// The cheapest keys for segment `s` whose contribution stays within `budget` at its
    /// samples, given the next segment's keys.
    fn choose_segment(
        &self,
        layout: &Layout,
        s: u32,
        budget: f32,
        next: Option<&SegChoice>,
        max_stride: u32,
    ) -> SegChoice {
        let seg = layout.segment(s);
        let mut best: Option<SegChoice> = None;
        let top = max_stride.min(layout.segment_samples).min(seg.owned.max(1));
        let mut misses = 0;
        for stride in 1..=top {
            let mut any = false;
            for (with_range, adaptive) in
                [(false, false), (true, false), (false, true), (true, true)]
            {
                let try_bits = |bits: u8| {
                    let c = self.encode_segment(&seg, stride, bits, with_range, adaptive);
                    let ok = self.segment_error(&seg, &c, next, budget) <= budget;
                    (ok, c)
                };
                let (ok_max, at_max) = try_bits(MAX_BITS);
                if !ok_max {
                    continue;
                }
                any = true;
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
                if best.as_ref().is_none_or(|b| found.bits() < b.bits()) {
                    best = Some(found);
                }
            }
            // Past a few strides that no bit rate can meet, longer ones will not either.
            misses = if any { 0 } else { misses + 1 };
            if misses >= 4 {
                break;
            }
        }
        best.unwrap_or_else(|| self.encode_segment(&seg, 1, RAW_BITS, false, false))
    }

    /// The cheapest encoding whose contribution stays within each segment's budget.
    fn choose(&self, layout: &Layout, budgets: &[f32], max_stride: u32) -> Choice {
        let least = budgets.iter().copied().fold(f32::INFINITY, f32::min);
        if self.max_deviation_from(self.rest) <= least {
            return Choice::Default;
        }
        let mean = self.mean();
        if self.max_deviation_from(mean) <= least {
            return Choice::Constant(mean);
        }
        let mut segs: Vec<SegChoice> = Vec::with_capacity(layout.segments as usize);
        for s in (0..layout.segments).rev() {
            let c = self.choose_segment(layout, s, budgets[s as usize], segs.last(), max_stride);
            segs.push(c);
        }
        segs.reverse();
        Choice::Segments(segs)
    }

    /// Every grid sample stored as it is (lossless on the grid).
    fn raw(&self, layout: &Layout) -> Choice {
        Choice::Segments(
            (0..layout.segments)
                .map(|s| self.encode_segment(&layout.segment(s), 1, RAW_BITS, false, false))
                .collect(),
        )
    }
}

/// One [`TrackInput`] per joint property the clip animates, on `grid`, and for every joint
/// the most animated tracks on a root → leaf chain through it (for the budget split).
fn track_inputs(
    clip: &Clip,
    skeleton: &Skeleton,
    grid: &Grid,
    settings: &CompressionSettings,
) -> (Vec<TrackInput>, Vec<u32>) {
    let j = skeleton.joint_count();
    let shell_units = settings.shell_units();
    let verts = shell(shell_units);
    let parents = skeleton.parents();

    // Reach of every joint: the farthest shell vertex of it or of a descendant, over
    // samples. Exact (each vertex against each of its joint's ancestors) while that walk
    // costs at most `MAX_EXACT_REACH_WORK` distances per sample — every real rig. Past it
    // (chains thousands deep), a bound per sample, bottom-up (children come after their
    // parent): own vertices exactly, each child through the triangle inequality
    // |p − a| ≤ |c − a| + reach(c). Linear in joints, never below the exact value, so the
    // budgets derived from it stay conservative.
    let mut depth = vec![0usize; j];
    for k in 0..j {
        if parents[k] != NO_PARENT {
            depth[k] = depth[parents[k] as usize] + 1;
        }
    }
    let walk: usize = depth.iter().map(|d| d + 1).sum::<usize>() * verts.len();
    let mut reach = vec![shell_units; j];
    let mut reach_here = vec![0.0f32; j];
    for m in grid.eval_model.chunks(j.max(1)) {
        if walk <= MAX_EXACT_REACH_WORK {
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
            continue;
        }
        for (d, r) in reach_here.iter_mut().enumerate() {
            let origin = m[d].w_axis.truncate();
            *r = verts
                .iter()
                .map(|&v| m[d].transform_point3(v).distance(origin))
                .fold(0.0, f32::max);
        }
        for d in (0..j).rev() {
            let p = parents[d];
            if p != NO_PARENT {
                let via_child = m[d]
                    .w_axis
                    .truncate()
                    .distance(m[p as usize].w_axis.truncate())
                    + reach_here[d];
                if via_child > reach_here[p as usize] {
                    reach_here[p as usize] = via_child;
                }
            }
            reach[d] = reach[d].max(reach_here[d]);
        }
    }

    // The properties the clip animates, one compressed track each.
    let mut animated = vec![[false; 3]; j];
    // STEP: every source track of the property is STEP.
    let mut step = vec![[true; 3]; j];
    let mut mark = |target: u32, slot: usize, interpolation: Interpolation| {
        animated[target as usize][slot] = true;
        step[target as usize][slot] &= interpolation == Interpolation::Step;
    };
    for t in &clip.translations {
        mark(t.target, 0, t.interpolation);
    }
    for t in &clip.rotations {
        mark(t.target, 1, t.interpolation);
    }
    for t in &clip.scales {
        mark(t.target, 2, t.interpolation);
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
            inputs.push(TrackInput::new(
                kind,
                k as u32,
                values,
                rest,
                reach[k],
                dropped,
                step[k][slot],
            ));
        }
    }

    (inputs, deepest_below)
}

/// Per-`(evaluation time, joint)` error of resampling alone: every animated track as it is
/// at every grid sample, interpolated as the decoder interpolates (asset units). Computed
/// from the samples directly: no buffer, so that trying a fine grid costs no more than the
/// grid itself.
fn resampling_errors(
    skeleton: &Skeleton,
    grid: &Grid,
    inputs: &[TrackInput],
    shell_units: f32,
) -> Vec<f32> {
    let j = grid.joints;
    let verts = shell(shell_units);
    let mut pose = vec![Transform::IDENTITY; j];
    let mut model = vec![Mat4::IDENTITY; j];
    let mut errors = Vec::with_capacity(grid.eval_pos.len() * j);
    for (i, &pos) in grid.eval_pos.iter().enumerate() {
        pose.copy_from_slice(skeleton.rest_pose());
        for t in inputs {
            let last = t.values.len() - 1;
            let i0 = (pos as usize).min(last);
            let i1 = (i0 + 1).min(last);
            let mut alpha = pos - i0 as f32;
            if t.desc.step {
                alpha = if alpha >= 1.0 - STEP_SNAP { 1.0 } else { 0.0 };
            }
            let v = if alpha == 0.0 {
                t.values[i0]
            } else if alpha == 1.0 && t.desc.step {
                t.values[i1]
            } else {
                interpolate(t.kind, t.values[i0], t.values[i1], alpha)
            };
            let out = &mut pose[t.joint as usize];
            match t.kind {
                TrackKind::Rotation => out.rotation = Quat::from_vec4(v.normalize()),
                TrackKind::Translation => out.translation = v.truncate(),
                TrackKind::Scale => out.scale = v.truncate(),
            }
        }
        local_to_model(skeleton.parents(), &pose, Mat4::IDENTITY, &mut model);
        let raw = &grid.eval_model[i * j..(i + 1) * j];
        errors.extend(
            raw.iter()
                .zip(&model)
                .map(|(r, l)| vertex_error(r, l, &verts)),
        );
    }
    errors
}

/// Errors of the in-memory encoding at evaluation times `range`, written into `errors`;
/// returns the pairs measured. Decodes exactly as the buffer does.
struct Evaluator<'a> {
    grid: &'a Grid,
    skeleton: &'a Skeleton,
    layout: Layout,
    verts: [Vec3; 3],
    pose: Vec<Transform>,
    model: Vec<Mat4>,
}

impl Evaluator<'_> {
    fn run(
        &mut self,
        inputs: &[TrackInput],
        choices: &[Choice],
        range: std::ops::Range<usize>,
        errors: &mut [f32],
    ) -> usize {
        let j = self.grid.joints;
        for i in range.clone() {
            self.pose.copy_from_slice(self.skeleton.rest_pose());
            let pos = self.grid.eval_pos[i];
            for (t, c) in inputs.iter().zip(choices) {
                let v = t.decoded(&self.layout, c, pos, self.grid.eval_times[i]);
                let out = &mut self.pose[t.joint as usize];
                match t.kind {
                    TrackKind::Rotation => out.rotation = Quat::from_vec4(v),
                    TrackKind::Translation => out.translation = v.truncate(),
                    TrackKind::Scale => out.scale = v.truncate(),
                }
            }
            local_to_model(
                self.skeleton.parents(),
                &self.pose,
                Mat4::IDENTITY,
                &mut self.model,
            );
            let raw = &self.grid.eval_model[i * j..(i + 1) * j];
            for ((e, r), l) in errors[i * j..(i + 1) * j]
                .iter_mut()
                .zip(raw)
                .zip(&self.model)
            {
                *e = vertex_error(r, l, &self.verts);
            }
        }
        range.len() * j
    }

    /// Evaluation times a change to segment `s` of one track can move: from the start of
    /// the previous segment (whose last keys interpolate towards segment `s`) to the end
    /// of segment `s`.
    fn window(&self, s: u32) -> std::ops::Range<usize> {
        let g = self.layout.segment_samples as f32;
        let lo = (s as f32 - 1.0).max(0.0) * g;
        let hi = ((s + 1) as f32 * g).min((self.grid.n - 1) as f32);
        let pos = &self.grid.eval_pos;
        pos.partition_point(|&p| p < lo)..pos.partition_point(|&p| p <= hi)
    }
}

/// Compresses `clip` (of `skeleton`) to meet `settings.error_threshold_cm` at the raw clip's
/// key times, at every grid sample and between them (a quarter, half and three quarters of
/// the way between consecutive ones);
/// returns the clip and a report of its size and measured error.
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
    let keys = key_times(clip);
    let shell_units = settings.shell_units();
    let threshold = settings.threshold_units();
    let parents = skeleton.parents();

    // The grid: the clip's frame rate or the coarsest rate whose grid holds every key, doubled
    // while resampling alone (the raw clip on the grid, linear or STEP between samples) uses
    // more than a share of the threshold at the raw key times and between samples.
    let base = base_rate_hz(clip, &keys, settings);
    let (offsets, _) = weight_layout(clip)?;
    let mut grid = build_grid(clip, skeleton, frames_for(clip, base)?, base, &keys)?;
    let (mut inputs, mut deepest_below) = track_inputs(clip, skeleton, &grid, settings);
    let mut floor = resampling_errors(skeleton, &grid, &inputs, shell_units);
    let mut worst = floor.iter().copied().fold(0.0, f32::max);
    // Keep doubling while over the share; adopt a finer grid only where it cuts the worst
    // error by 5 % and by 5 % of the threshold (a STEP key off every grid never converges),
    // but look past a doubling that does not help: a cubic segment's worst point can need two.
    let mut candidate = base;
    for _ in 0..MAX_DOUBLINGS {
        if worst <= threshold * RESAMPLING_SHARE || clip.duration <= 0.0 {
            break;
        }
        candidate *= 2.0;
        let Ok(frames) = frames_for(clip, candidate) else {
            break;
        };
        // Samples, three evaluation times between each two and four around each raw key.
        let times = 4 * frames as u64 + 1 + 4 * keys.len() as u64;
        if times.saturating_mul(skeleton.joint_count() as u64) > MAX_DOUBLED_GRID_POSES {
            break;
        }
        let finer = build_grid(clip, skeleton, frames, candidate, &keys)?;
        let (finer_inputs, finer_deepest) = track_inputs(clip, skeleton, &finer, settings);
        let finer_floor = resampling_errors(skeleton, &finer, &finer_inputs, shell_units);
        let finer_worst = finer_floor.iter().copied().fold(0.0, f32::max);
        // Both a relative and an absolute gain: f32 noise (Fox's ~100-unit coordinates against
        // a 1e-4-unit threshold) moves the worst error by a few percent between grids.
        if finer_worst <= 0.95 * worst && worst - finer_worst >= 0.05 * threshold {
            (grid, inputs, deepest_below, floor) =
                (finer, finer_inputs, finer_deepest, finer_floor);
            worst = finer_worst;
        }
    }
    // Pairs that resampling alone puts over half the threshold: bits cannot fix them.
    let fixable: Vec<bool> = floor
        .iter()
        .map(|&e| e <= threshold * UNFIXABLE_SHARE)
        .collect();
    let layout = Layout::new(grid.n as u32);
    let segments = layout.segments as usize;

    // Initial choice: a share of the threshold per track on the longest chain through it,
    // the same in every segment.
    let mut budgets: Vec<Vec<f32>> = inputs
        .iter()
        .map(|t| {
            vec![threshold * 0.9 / (deepest_below[t.joint as usize].max(1) as f32).sqrt(); segments]
        })
        .collect();
    let max_stride = settings.max_key_stride;
    let mut choices: Vec<Choice> = inputs
        .iter()
        .zip(&budgets)
        .map(|(t, b)| t.choose(&layout, b, max_stride))
        .collect();
    let mut eval = Evaluator {
        grid: &grid,
        skeleton,
        layout,
        verts: shell(shell_units),
        pose: vec![Transform::IDENTITY; j],
        model: vec![Mat4::IDENTITY; j],
    };
    let all = 0..grid.eval_times.len();
    let mut errors = vec![0.0f32; grid.eval_times.len() * j];
    let mut work = eval.run(&inputs, &choices, all.clone(), &mut errors);
    // The tracks of each joint: `inputs` is in joint order, at most three per joint.
    let mut first_track = vec![inputs.len(); j + 1];
    for (ti, t) in inputs.iter().enumerate().rev() {
        first_track[t.joint as usize] = ti;
    }
    for k in (0..j).rev() {
        first_track[k] = first_track[k].min(first_track[k + 1]);
    }
    // Every search step measures the evaluation times it can change: the steps stop when
    // their total reaches `MAX_SEARCH_WORK` pair evaluations.
    let mut repair_steps = 0;
    let max_steps = 64 + 8 * inputs.len() * segments;
    while repair_steps < max_steps && work < MAX_SEARCH_WORK {
        let Some((worst, &max)) = errors
            .iter()
            .enumerate()
            .filter(|&(k, _)| fixable[k])
            .max_by(|a, b| a.1.total_cmp(b.1))
        else {
            break;
        };
        if max <= threshold {
            break;
        }
        let (i, joint) = (worst / j, (worst % j) as u32);
        // The track on the worst joint's chain that contributes most at that time.
        let raw_pose = &grid.eval_local[i * j..(i + 1) * j];
        let pos = grid.eval_pos[i];
        let s = layout.segment_at(pos);
        let mut pick: Option<(usize, f32)> = None;
        let mut a = joint;
        while a != NO_PARENT {
            let tracks = first_track[a as usize]..first_track[a as usize + 1];
            for (ti, t) in inputs[tracks.clone()].iter().enumerate() {
                let ti = tracks.start + ti;
                if let Choice::Segments(segs) = &choices[ti] {
                    let next_raw = segs
                        .get(s as usize + 1)
                        .is_none_or(|n| n.keys.bits == RAW_BITS);
                    if segs[s as usize].keys.bits == RAW_BITS && next_raw {
                        continue;
                    }
                }
                let c = t.contribution(
                    t.of(&raw_pose[a as usize]),
                    t.decoded(&layout, &choices[ti], pos, grid.eval_times[i]),
                );
                if pick.is_none_or(|(_, best)| c > best) {
                    pick = Some((ti, c));
                }
            }
            a = parents[a as usize];
        }
        let Some((ti, c)) = pick else {
            break;
        };
        let tf = 0.5;
        let tighten = |b: f32| (b * tf).min(c * tf).max(f32::MIN_POSITIVE);
        match &mut choices[ti] {
            Choice::Segments(segs) => {
                // The segment the time reads, and the next one when the time lies after
                // the segment's last key (it interpolates towards the next one's first).
                let seg = layout.segment(s);
                let last_key = seg.key_offset(
                    segs[s as usize].keys.key_count - 1,
                    segs[s as usize].keys.stride,
                );
                let tail = !seg.last && pos - seg.start as f32 > last_key as f32;
                let mut touched = vec![s];
                if tail {
                    touched.insert(0, s + 1);
                }
                for &u in &touched {
                    let b = &mut budgets[ti][u as usize];
                    *b = tighten(*b);
                    let next = segs.get(u as usize + 1).cloned();
                    segs[u as usize] = inputs[ti].choose_segment(
                        &layout,
                        u,
                        budgets[ti][u as usize],
                        next.as_ref(),
                        max_stride,
                    );
                }
                let lo = eval.window(s).start;
                let hi = eval.window(*touched.iter().max().unwrap_or(&s)).end;
                work += eval.run(&inputs, &choices, lo..hi, &mut errors);
            }
            _ => {
                for b in &mut budgets[ti] {
                    *b = tighten(*b);
                }
                choices[ti] = inputs[ti].choose(&layout, &budgets[ti], max_stride);
                work += eval.run(&inputs, &choices, all.clone(), &mut errors);
            }
        }
        repair_steps += 1;
    }

    let fits = |errors: &[f32]| {
        errors
            .iter()
            .zip(&fixable)
            .all(|(&e, &fix)| e <= threshold || !fix)
    };
    if !fits(&errors) {
        // The search ran out of work (only on skeletons of many thousands of joints): every
        // track on the chain of a pair still over the threshold is stored raw, which leaves
        // only the resampling error (fixable pairs are within half the threshold).
        let mut over = vec![false; j];
        for (k, &e) in errors.iter().enumerate() {
            if e > threshold && fixable[k] {
                over[k % j] = true;
            }
        }
        for k in (0..j).rev() {
            let p = parents[k];
            if over[k] && p != NO_PARENT {
                over[p as usize] = true;
            }
        }
        for (ti, t) in inputs.iter().enumerate() {
            if over[t.joint as usize] {
                choices[ti] = t.raw(&layout);
            }
        }
        work += eval.run(&inputs, &choices, all.clone(), &mut errors);
    }

    // Relaxation: where the measured error leaves room, give each track's segments (largest
    // first) twice their budget, then √2 and 1.19 times, and keep the cheaper keys if every
    // time they can move still meets the threshold.
    let mut relax_steps = 0;
    if fits(&errors) {
        let mut saved = Vec::new();
        let rounds = RELAX_FACTORS
            .iter()
            .flat_map(|&f| std::iter::repeat_n(f, RELAX_ROUNDS));
        let mut skip_factor = None;
        'relax: for factor in rounds {
            if skip_factor == Some(factor) {
                continue;
            }
            let mut order: Vec<(usize, usize, usize)> = Vec::new();
            for (ti, c) in choices.iter().enumerate() {
                if let Choice::Segments(segs) = c {
                    order.extend(segs.iter().enumerate().map(|(s, sc)| (sc.bits(), ti, s)));
                }
            }
            order.sort_by_key(|&(bits, ti, s)| (std::cmp::Reverse(bits), ti, s));
            let mut changed = false;
            for (_, ti, s) in order {
                if work >= MAX_SEARCH_WORK {
                    break 'relax;
                }
                let Choice::Segments(segs) = &mut choices[ti] else {
                    continue;
                };
                let trial_budget = budgets[ti][s] * factor;
                let next = segs.get(s + 1);
                let trial =
                    inputs[ti].choose_segment(&layout, s as u32, trial_budget, next, max_stride);
                if trial.bits() >= segs[s].bits() {
                    continue;
                }
                let previous = std::mem::replace(&mut segs[s], trial);
                let window = eval.window(s as u32);
                let pairs = window.start * j..window.end * j;
                saved.clear();
                saved.extend_from_slice(&errors[pairs.clone()]);
                work += eval.run(&inputs, &choices, window, &mut errors);
                relax_steps += 1;
                if fits_range(&errors, &fixable, threshold, pairs.clone()) {
                    budgets[ti][s] = trial_budget;
                    changed = true;
                } else {
                    if let Choice::Segments(segs) = &mut choices[ti] {
                        segs[s] = previous;
                    }
                    errors[pairs].copy_from_slice(&saved);
                }
            }
            if !changed {
                // No segment took this factor: on to the next, finer one.
                skip_factor = Some(factor);
            }
        }
    }

    // The source's own keys where they are fewer bytes than the track's segments, largest
    // saving first, each kept if the whole clip still meets the threshold (exact keys on one
    // track can undo an error that cancelled another's).
    let mut candidates: Vec<(usize, usize, Choice)> = Vec::new();
    for (ti, (t, c)) in inputs.iter().zip(&choices).enumerate() {
        if let Choice::Segments(segs) = c {
            let basis = if t.desc.basis == Quat::IDENTITY {
                0
            } else {
                16
            };
            let size = segs.iter().map(|s| s.bits().div_ceil(8)).sum::<usize>() + basis;
            if let Some(k) = t.keyed(clip, size) {
                let Choice::Keyed(desc, _) = &k else {
                    continue;
                };
                let saving = size - keyed_bytes(t.kind, desc.cubic, desc.key_count);
                candidates.push((saving, ti, k));
            }
        }
    }
    candidates.sort_by_key(|&(saving, ti, _)| (std::cmp::Reverse(saving), ti));
    if !candidates.is_empty() {
        let mut trial = vec![0.0f32; errors.len()];
        for (_, ti, k) in candidates {
            let previous = std::mem::replace(&mut choices[ti], k);
            eval.run(&inputs, &choices, all.clone(), &mut trial);
            if fits(&trial) {
                errors.copy_from_slice(&trial);
            } else {
                choices[ti] = previous;
            }
        }
    }
    let compressed = assemble(clip, &grid, &layout, &inputs, &choices, &offsets)?;
    let errors = grid_errors(&grid, skeleton, &compressed, shell_units);
    let stats = stats_from(
        errors,
        threshold,
        settings.units_per_cm,
        j,
        &grid.eval_times,
    );
    let source_key_bytes = source_key_bytes(clip);
    let mut report = CompressionReport {
        raw_bytes: j * grid.n * 40,
        clip_key_bytes: source_key_bytes,
        source_key_bytes,
        compressed_bytes: compressed.size_bytes(),
        ratio: (j * grid.n * 40) as f64 / compressed.size_bytes() as f64,
        ratio_vs_source: source_key_bytes as f64 / compressed.size_bytes() as f64,
        error: stats,
        sample_count: grid.n as u32,
        sample_rate_hz: grid.rate_hz,
        segment_samples: layout.segment_samples,
        default_tracks: 0,
        constant_tracks: 0,
        quantized_tracks: 0,
        raw_tracks: 0,
        keyed_tracks: 0,
        mean_bits: 0.0,
        mean_stride: 0.0,
        repair_steps,
        relax_steps,
    };
    let (mut bits, mut strides, mut quantized_segments) = (0.0f32, 0.0f32, 0usize);
    for c in &choices {
        match c {
            Choice::Default => report.default_tracks += 1,
            Choice::Constant(_) => report.constant_tracks += 1,
            Choice::Keyed(..) => report.keyed_tracks += 1,
            Choice::Segments(segs) if segs.iter().all(|s| s.keys.bits == RAW_BITS) => {
                report.raw_tracks += 1
            }
            Choice::Segments(segs) => {
                report.quantized_tracks += 1;
                for s in segs.iter().filter(|s| s.keys.bits != RAW_BITS) {
                    bits += s.keys.bits as f32;
                    strides += s.keys.stride as f32;
                    quantized_segments += 1;
                }
            }
        }
    }
    if quantized_segments > 0 {
        report.mean_bits = bits / quantized_segments as f32;
        report.mean_stride = strides / quantized_segments as f32;
    }
    Ok((compressed, report))
}

/// True when every fixable pair in `pairs` is within the threshold.
fn fits_range(
    errors: &[f32],
    fixable: &[bool],
    threshold: f32,
    pairs: std::ops::Range<usize>,
) -> bool {
    errors[pairs.clone()]
        .iter()
        .zip(&fixable[pairs])
        .all(|(&e, &fix)| e <= threshold || !fix)
}

/// The source clip's own key data: 4 bytes per key time and per stored component
/// (CUBICSPLINE tangents included), over every track.
fn source_key_bytes(clip: &Clip) -> usize {
    clip.translations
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
        .sum()
}

/// Most rounds of the relaxation pass per budget factor.
const RELAX_ROUNDS: usize = 3;
/// The budget factors the relaxation pass tries, coarse to fine.
const RELAX_FACTORS: [f32; 3] = [2.0, std::f32::consts::SQRT_2, 1.19];

/// Most distances per sample the exact reach pass may compute (vertices × ancestors, summed
/// over joints); deeper hierarchies use the linear bound (see `track_inputs`).
const MAX_EXACT_REACH_WORK: usize = 1 << 18;

/// Most `(sample, joint)` error evaluations the repair and relaxation searches may spend
/// together (≈ seconds): what keeps compression linear in joints on huge skeletons. Clips of
/// ordinary rigs (tens to hundreds of joints) never reach it.
const MAX_SEARCH_WORK: usize = 1 << 27;

/// Lays the chosen tracks, segment by segment, and the raw weight samples into one buffer.
fn assemble(
    clip: &Clip,
    grid: &Grid,
    layout: &Layout,
    inputs: &[TrackInput],
    choices: &[Choice],
    offsets: &[u32],
) -> Result<CompressedClip, CompressError> {
    // The data block's size, so that it is allocated once (raw encodings of long clips are
    // large).
    let size: usize = choices
        .iter()
        .map(|c| match c {
            Choice::Segments(segs) => segs.iter().map(|s| s.bits().div_ceil(8)).sum(),
            Choice::Keyed(_, bytes) => bytes.len() - DATA_PADDING,
            _ => 0,
        })
        .sum::<usize>()
        + clip
            .weights
            .iter()
            .map(|w| w.width * grid.n * 4)
            .sum::<usize>();
    let mut data = Vec::with_capacity(size);
    let mut tracks = Vec::new();
    for (t, c) in inputs.iter().zip(choices) {
        match c {
            Choice::Default => {}
            Choice::Constant(v) => tracks.push(TrackDesc {
                format: TrackFormat::Constant,
                dropped: 0,
                basis: Quat::IDENTITY,
                min: v.to_array(),
                extent: [0.0; 3],
                ..t.desc
            }),
            Choice::Segments(_) => tracks.push(t.desc),
            Choice::Keyed(desc, _) => tracks.push(*desc),
        }
    }
    // Without segmented tracks the segments are empty: as few as possible.
    let layout = if choices.iter().any(|c| matches!(c, Choice::Segments(_))) {
        *layout
    } else {
        Layout {
            segment_samples: MAX_SEGMENT_SAMPLES,
            segments: buffer::segment_count(layout.samples, MAX_SEGMENT_SAMPLES),
            ..*layout
        }
    };
    let mut segment_offsets = Vec::with_capacity(layout.segments as usize);
    for s in 0..layout.segments as usize {
        segment_offsets.push(data.len() as u32);
        for c in choices {
            if let Choice::Segments(segs) = c {
                let k = &segs[s];
                put_segment_header(
                    &mut data,
                    k.keys.bits,
                    k.keys.stride,
                    k.keys.range,
                    k.keys.adaptive,
                );
                data.extend_from_slice(&k.bytes[..k.bytes.len() - DATA_PADDING]);
            }
        }
    }
    // Keyed tracks' times and values, after the segments.
    let mut keyed = tracks.iter_mut().filter(|t| t.format == TrackFormat::Keyed);
    for c in choices {
        if let Choice::Keyed(_, bytes) = c {
            if let Some(t) = keyed.next() {
                t.key_offset = data.len() as u32;
            }
            data.extend_from_slice(&bytes[..bytes.len() - DATA_PADDING]);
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
        segment_samples: layout.segment_samples,
        tracks: &tracks,
        weights: &weights,
        segment_offsets: &segment_offsets,
        data: &data,
    })?)
}
