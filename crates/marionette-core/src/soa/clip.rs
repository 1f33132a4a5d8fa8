//! The runtime clip format: every joint's keys on one shared, frame-major timeline, in SoA.
//!
//! A [`SoaClip`] stores the clip's poses at the **union of its joint key times** (its
//! *samples*). Sample `s` holds, group after group, the rotation, translation and scale
//! lanes that change over the clip, so a forward player reads the keys it needs next from
//! the next bytes; channels that never change are stored once ([`SoaClip::constant`]),
//! joints the clip does not animate hold the skeleton's rest pose. Between two samples every
//! LINEAR track of the source is still linear (translations, scales) or on one great arc
//! (rotations), so sampling a `SoaClip` reproduces the source clip — within f32 rounding,
//! and 1e-6 rad where the source's slerp takes its nlerp shortcut. STEP lanes hold the
//! earlier sample. CUBICSPLINE intervals are split into as many linear pieces (a power of
//! two, at most [`MAX_CUBIC_PIECES`]) as keep them within [`CUBIC_TOLERANCE`] of the curve
//! (`tests/soa_fidelity.rs` in `marionette-gltf` measures the result).
//!
//! Finding the interval for a time uses one cursor per playing clip ([`SoaCursor`], 4
//! bytes): forward playback checks the current and next interval; any other jump reads a
//! coarse index of the sample at the start of each time segment (one segment per sample)
//! and walks forward from there, so a seek costs the same on a 1 s and a 1 h clip.
//!
//! Rotation keys are stored in the hemisphere of the previous sample (per lane), so the
//! interpolation never flips signs; each (interval, group) carries the cheapest rotation
//! interpolation that gives [`crate::sampling::slerp_shortest`]'s result.

use super::pose::{group_count, SoaQuat, SoaTransform, SoaVec3, LANES};
use crate::clip::{Clip, Interpolation, Track};
use crate::sampling::{sample_clip, sample_value, slerp_shortest, Interpolate};
use crate::skeleton::Skeleton;
use crate::transform::Transform;
use glam::{Quat, Vec3, Vec4};

/// Most linear pieces a CUBICSPLINE key interval is split into.
pub const MAX_CUBIC_PIECES: usize = 256;
/// How far the linear pieces may stray from a CUBICSPLINE curve, relative to the track's
/// largest component (1 for rotations), checked at a quarter, half and three quarters of
/// each piece.
pub const CUBIC_TOLERANCE: f32 = 1e-5;
/// Most samples a `SoaClip` may hold (as the compressed format: 2^22).
pub const MAX_SOA_SAMPLES: usize = 1 << 22;
/// Most bytes of poses a `SoaClip` may lay out (samples × joints × 40 bytes): 1 GiB, so that
/// a file with many distinct key times on a large skeleton is refused, not an out-of-memory
/// abort.
pub const MAX_SOA_BYTES: usize = 1 << 30;
/// Stored offset of a channel that does not change over the clip.
pub(crate) const CONSTANT: u32 = u32::MAX;

/// Why a clip could not be laid out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoaClipError {
    #[error("clip '{clip}': a track targets joint {joint}, past the skeleton's {joints} joints")]
    /// A track targets a joint the skeleton does not have.
    JointOutOfRange {
        /// The clip's name.
        clip: String,
        /// The joint index targeted.
        joint: u32,
        /// Joints in the skeleton.
        joints: usize,
    },
    #[error("clip '{clip}': {samples} samples exceed the limit of {MAX_SOA_SAMPLES}")]
    /// The union of key times gives more than [`MAX_SOA_SAMPLES`] samples.
    TooManySamples {
        /// The clip's name.
        clip: String,
        /// Samples the clip would need.
        samples: usize,
    },
    #[error("clip '{clip}': {samples} samples × {joints} joints need {bytes} bytes, over the limit of {MAX_SOA_BYTES}")]
    /// The laid-out poses would exceed [`MAX_SOA_BYTES`].
    TooLarge {
        /// The clip's name.
        clip: String,
        /// Samples the clip would need.
        samples: usize,
        /// Joints in the skeleton.
        joints: usize,
        /// Bytes the poses would take.
        bytes: usize,
    },
    #[error("clip '{clip}': duration {duration} s is not finite and non-negative")]
    /// The clip duration is NaN, infinite or negative.
    BadDuration {
        /// The clip's name.
        clip: String,
        /// The duration, seconds.
        duration: f32,
    },
}

/// How one group's rotations interpolate over one sample interval (same result as
/// `slerp_shortest` lane by lane).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum RotationPath {
    /// Every lane's keys are within ~3.6° (`cos > 0.9995`): normalized lerp.
    Nlerp = 0,
    /// Every lane within 90° (`cos ≥ 0.7071`), some farther than 3.6°: Eberly's polynomial
    /// on lanes past 3.6°, nlerp on the others.
    Polynomial = 1,
    /// Some lane farther than 90°: trigonometric slerp, lane by lane.
    Trigonometric = 2,
}

/// Where a channel of a group lives, and which of its lanes interpolate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Channel {
    /// Offset in a sample's keys — in `Vec4`s for `f32` keys, in `u16`s for quantized
    /// ones; [`CONSTANT`] when stored once.
    pub offset: u32,
    /// 1 on lanes that interpolate, 0 on STEP lanes (which hold the earlier sample).
    pub lerp_lanes: Vec4,
    /// Keys are 16-bit, `value = min + q · step` per lane and component.
    pub quantized: bool,
    /// Quantized: index of the channel's `width` minimum `Vec4`s in `ranges`, followed by
    /// its `width` step `Vec4`s.
    pub range: u32,
}

/// The three channels of one group of four joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GroupLayout {
    pub rotation: Channel,
    pub translation: Channel,
    pub scale: Channel,
}

/// Interval cursor of one playing clip (4 bytes): where the last sample fell.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SoaCursor {
    pub(crate) interval: u32,
}

/// A clip laid out for SoA sampling. Built once per clip and skeleton; `Send + Sync`, shared
/// by every character that plays it.
#[derive(Clone, Debug, PartialEq)]
pub struct SoaClip {
    pub(crate) name: String,
    pub(crate) duration: f32,
    pub(crate) joints: usize,
    /// Sample times, seconds, non-decreasing (a time appears twice at a jump).
    pub(crate) times: Vec<f32>,
    pub(crate) groups: Vec<GroupLayout>,
    /// Channels that never change, and the padding lanes, one per group.
    pub(crate) constant: Vec<SoaTransform>,
    /// `Vec4`s per sample.
    pub(crate) stride: usize,
    /// Frame-major keys: sample `s` is `keys[s * stride..(s + 1) * stride]`.
    pub(crate) keys: Vec<Vec4>,
    /// `u16`s per sample of the quantized channels.
    pub(crate) qstride: usize,
    /// Frame-major 16-bit keys: sample `s` is `qkeys[s * qstride..(s + 1) * qstride]`.
    pub(crate) qkeys: Vec<u16>,
    /// Per quantized channel: minimums then steps, one `Vec4` (four lanes) per component.
    pub(crate) ranges: Vec<Vec4>,
    /// Groups whose rotation changes over the clip.
    pub(crate) animated_rotations: Vec<u32>,
    /// Groups and channels (1 translation, 2 scale) whose vectors change over the clip.
    pub(crate) animated_vectors: Vec<(u32, u8)>,
    /// Rotation path per (interval, group): `paths[interval * groups + g]`.
    pub(crate) paths: Vec<RotationPath>,
    /// Segments per second of the seek index.
    pub(crate) index_rate: f32,
    /// Interval holding the start of each index segment.
    pub(crate) index: Vec<u32>,
}

/// Union of the joint tracks' key times in `[0, duration]`, sorted; a time where some
/// LINEAR/CUBICSPLINE track jumps (two keys at one time) appears twice. CUBICSPLINE
/// intervals gain the interior times of their linear pieces ([`cubic_pieces`]).
fn union_key_times(clip: &Clip) -> Vec<(f32, bool)> {
    fn add<V: Piecewise>(track: &Track<V>, out: &mut Vec<(f32, bool)>) {
        let t = &track.times;
        let scale = track
            .values
            .iter()
            .map(|v| v.magnitude())
            .fold(1.0f32, f32::max);
        let mut cursor = 0u32;
        for (k, &time) in t.iter().enumerate() {
            let jump = track.interpolation != Interpolation::Step && k > 0 && t[k - 1] == time;
            out.push((time, jump));
            if track.interpolation == Interpolation::CubicSpline && k + 1 < t.len() {
                let dt = t[k + 1] - time;
                let pieces = cubic_pieces(track, time, dt, CUBIC_TOLERANCE * scale, &mut cursor);
                for i in 1..pieces {
                    out.push((time + dt * i as f32 / pieces as f32, false));
                }
            }
        }
    }
    let mut all = Vec::new();
    clip.translations.iter().for_each(|t| add(t, &mut all));
    clip.rotations.iter().for_each(|t| add(t, &mut all));
    clip.scales.iter().for_each(|t| add(t, &mut all));
    all.retain(|(t, _)| (0.0..=clip.duration).contains(t));
    if all.is_empty() {
        all.push((0.0, false));
    }
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // One entry per time, marked as a jump if any track jumps there.
    all.dedup_by(|b, a| {
        if a.0 == b.0 {
            a.1 |= b.1;
            true
        } else {
            false
        }
    });
    let mut times = Vec::with_capacity(all.len());
    for (t, jump) in all {
        if jump {
            // The left limit first, then the value from the jump on.
            times.push((t, true));
        }
        times.push((t, false));
    }
    times
}

/// Track values the SoA kernels interpolate piecewise: `Vec3` linearly, `Quat` by slerp.
trait Piecewise: Interpolate {
    /// Largest component magnitude (rotations: 1).
    fn magnitude(&self) -> f32;
    /// The kernel's interpolation between two samples.
    fn between(a: Self, b: Self, alpha: f32) -> Self;
    /// Largest component difference (rotations: up to sign).
    fn deviation(a: Self, b: Self) -> f32;
}

impl Piecewise for Vec3 {
    fn magnitude(&self) -> f32 {
        self.abs().max_element()
    }
    fn between(a: Self, b: Self, alpha: f32) -> Self {
        a + (b - a) * alpha
    }
    fn deviation(a: Self, b: Self) -> f32 {
        (a - b).abs().max_element()
    }
}

impl Piecewise for Quat {
    fn magnitude(&self) -> f32 {
        1.0
    }
    fn between(a: Self, b: Self, alpha: f32) -> Self {
        slerp_shortest(a, b, alpha)
    }
    fn deviation(a: Self, b: Self) -> f32 {
        let (a, b) = (Vec4::from(a), Vec4::from(b));
        (a - b).abs().max_element().min((a + b).abs().max_element())
    }
}

/// The fewest linear pieces (1, 2, 4, … [`MAX_CUBIC_PIECES`]) that keep the interval
/// `[t0, t0 + dt]` of a CUBICSPLINE track within `tolerance` of the curve.
fn cubic_pieces<V: Piecewise>(
    track: &Track<V>,
    t0: f32,
    dt: f32,
    tolerance: f32,
    cursor: &mut u32,
) -> usize {
    let mut at = |t: f32| sample_value(track, t, cursor);
    let mut pieces = 1;
    while pieces < MAX_CUBIC_PIECES {
        let fits = (0..pieces).all(|i| {
            let (u0, u1) = (i as f32 / pieces as f32, (i + 1) as f32 / pieces as f32);
            let (a, b) = (at(t0 + dt * u0), at(t0 + dt * u1));
            [0.25f32, 0.5, 0.75].iter().all(|&f| {
                let exact = at(t0 + dt * (u0 + (u1 - u0) * f));
                V::deviation(V::between(a, b, f), exact) <= tolerance
            })
        });
        if fits {
            break;
        }
        pieces *= 2;
    }
    pieces
}

impl SoaClip {
    /// Lays out `clip`'s joint tracks (morph-weight tracks are not part of the SoA format)
    /// for `skeleton`; unanimated joints hold the skeleton's rest pose.
    pub fn from_clip(clip: &Clip, skeleton: &Skeleton) -> Result<SoaClip, SoaClipError> {
        let joints = skeleton.joint_count();
        if !(clip.duration.is_finite() && clip.duration >= 0.0) {
            return Err(SoaClipError::BadDuration {
                clip: clip.name.clone(),
                duration: clip.duration,
            });
        }
        let targets = (clip.translations.iter().map(|t| t.target))
            .chain(clip.rotations.iter().map(|t| t.target))
            .chain(clip.scales.iter().map(|t| t.target));
        if let Some(joint) = targets.clone().find(|&j| j as usize >= joints) {
            return Err(SoaClipError::JointOutOfRange {
                clip: clip.name.clone(),
                joint,
                joints,
            });
        }
        let times = union_key_times(clip);
        if times.len() > MAX_SOA_SAMPLES {
            return Err(SoaClipError::TooManySamples {
                clip: clip.name.clone(),
                samples: times.len(),
            });
        }
        let bytes = times
            .len()
            .saturating_mul(joints)
            .saturating_mul(std::mem::size_of::<Transform>());
        if bytes > MAX_SOA_BYTES {
            return Err(SoaClipError::TooLarge {
                clip: clip.name.clone(),
                samples: times.len(),
                joints,
                bytes,
            });
        }
        // Sample the joint tracks (not the weights) at every time, into AoS poses.
        let joint_clip = Clip {
            weights: Vec::new(),
            ..clip.clone()
        };
        let mut cursors = vec![0u32; joint_clip.track_count()];
        let mut pose = skeleton.rest_pose().to_vec();
        let mut poses: Vec<Transform> = Vec::with_capacity(times.len() * joints);
        for &(t, left_limit) in &times {
            let t = if left_limit && t > 0.0 {
                f32::from_bits(t.to_bits() - 1)
            } else {
                t
            };
            sample_clip(&joint_clip, &mut cursors, t, &mut pose, &mut [], &[]);
            poses.extend_from_slice(&pose);
        }
        let times: Vec<f32> = times.into_iter().map(|(t, _)| t).collect();
        // Keep every rotation in the previous sample's hemisphere.
        for s in 1..times.len() {
            for j in 0..joints {
                let prev = poses[(s - 1) * joints + j].rotation;
                let q = &mut poses[s * joints + j].rotation;
                if prev.dot(*q) < 0.0 {
                    *q = -*q;
                }
            }
        }
        // Per-joint interpolation of each channel (STEP holds).
        let mut step = vec![[false; 3]; joints];
        for t in &clip.translations {
            step[t.target as usize][1] = t.interpolation == Interpolation::Step;
        }
        for t in &clip.rotations {
            step[t.target as usize][0] = t.interpolation == Interpolation::Step;
        }
        for t in &clip.scales {
            step[t.target as usize][2] = t.interpolation == Interpolation::Step;
        }
        Ok(Self::lay_out(clip, joints, times, &poses, &step))
    }

    /// Builds the SoA layout from AoS poses at `times` (`times.len() × joints`).
    fn lay_out(
        clip: &Clip,
        joints: usize,
        times: Vec<f32>,
        poses: &[Transform],
        step: &[[bool; 3]],
    ) -> SoaClip {
        let samples = times.len();
        let groups = group_count(joints);
        let at = |s: usize, j: usize| &poses[s * joints + j];
        let lanes = |g: usize| g * LANES..(g * LANES + LANES).min(joints);
        let changes = |g: usize, get: &dyn Fn(&Transform) -> Vec4| {
            lanes(g).any(|j| (1..samples).any(|s| get(at(s, j)) != get(at(0, j))))
        };
        let rot = |t: &Transform| Vec4::from(t.rotation);
        let tra = |t: &Transform| t.translation.extend(0.0);
        let sca = |t: &Transform| t.scale.extend(0.0);
        let mut stride = 0usize;
        let mut layouts = Vec::with_capacity(groups);
        let mut constant = vec![SoaTransform::IDENTITY; groups];
        for (g, c) in constant.iter_mut().enumerate() {
            for (i, j) in lanes(g).enumerate() {
                c.set_lane(i, at(0, j));
            }
            let mut channel = |animated: bool, width: usize, which: usize| {
                let mut lerp = Vec4::ZERO;
                for (i, j) in lanes(g).enumerate() {
                    lerp[i] = if step[j][which] { 0.0 } else { 1.0 };
                }
                let offset = if animated {
                    stride += width;
                    (stride - width) as u32
                } else {
                    CONSTANT
                };
                Channel {
                    offset,
                    lerp_lanes: lerp,
                    quantized: false,
                    range: 0,
                }
            };
            layouts.push(GroupLayout {
                rotation: channel(changes(g, &rot), 4, 0),
                translation: channel(changes(g, &tra), 3, 1),
                scale: channel(changes(g, &sca), 3, 2),
            });
        }
        let mut keys = vec![Vec4::ZERO; samples * stride];
        for s in 0..samples {
            let frame = &mut keys[s * stride..(s + 1) * stride];
            for (g, layout) in layouts.iter().enumerate() {
                let mut group = SoaTransform::IDENTITY;
                for (i, j) in lanes(g).enumerate() {
                    group.set_lane(i, at(s, j));
                }
                let put = |frame: &mut [Vec4], offset: u32, values: &[Vec4]| {
                    if offset != CONSTANT {
                        frame[offset as usize..offset as usize + values.len()]
                            .copy_from_slice(values);
                    }
                };
                let r = group.rotation;
                put(frame, layout.rotation.offset, &[r.x, r.y, r.z, r.w]);
                let t = group.translation;
                put(frame, layout.translation.offset, &[t.x, t.y, t.z]);
                let sc = group.scale;
                put(frame, layout.scale.offset, &[sc.x, sc.y, sc.z]);
            }
        }
        let intervals = samples.saturating_sub(1);
        // Seek index: one segment per sample over [0, duration].
        let segments = samples.max(1);
        let index_rate = if clip.duration > 0.0 {
            segments as f32 / clip.duration
        } else {
            0.0
        };
        let index = (0..segments)
            .map(|b| {
                let start = b as f32 / index_rate.max(f32::MIN_POSITIVE);
                let at = times.partition_point(|&t| t <= start);
                at.saturating_sub(1).min(intervals.saturating_sub(1)) as u32
            })
            .collect();
        let layouts_ref = &layouts;
        let animated = |c: fn(&GroupLayout) -> &Channel| {
            (0..layouts_ref.len() as u32)
                .filter(move |&g| c(&layouts_ref[g as usize]).offset != CONSTANT)
        };
        let animated_rotations = animated(|l| &l.rotation).collect();
        let mut animated_vectors: Vec<(u32, u8)> = animated(|l| &l.translation)
            .map(|g| (g, 1))
            .chain(animated(|l| &l.scale).map(|g| (g, 2)))
            .collect();
        animated_vectors.sort_unstable();
        let mut soa = SoaClip {
            name: clip.name.clone(),
            duration: clip.duration,
            joints,
            times,
            groups: layouts,
            constant,
            stride,
            keys,
            qstride: 0,
            qkeys: Vec::new(),
            ranges: Vec::new(),
            animated_rotations,
            animated_vectors,
            paths: Vec::new(),
            index_rate,
            index,
        };
        soa.compute_paths();
        soa
    }

    /// Rotation path per (interval, group), from the cosines the kernel will see (of the
    /// stored, possibly quantized, keys). A single sample still gets a row (s0 = s1 = 0).
    pub(crate) fn compute_paths(&mut self) {
        let groups = self.groups.len();
        let intervals = self.times.len().saturating_sub(1);
        let mut paths = vec![RotationPath::Nlerp; intervals.max(1) * groups];
        for s in 0..intervals {
            let (k0, k1) = (self.sample_keys(s), self.sample_keys(s + 1));
            for (g, layout) in self.groups.iter().enumerate() {
                let r = &layout.rotation;
                if r.offset == CONSTANT {
                    continue;
                }
                let (a, b) = (self.load_quat(r, &k0), self.load_quat(r, &k1));
                let d = a.dot(&b).abs();
                let min = (0..LANES)
                    .filter(|&i| r.lerp_lanes[i] != 0.0)
                    .map(|i| d[i])
                    .fold(1.0f32, f32::min);
                paths[s * groups + g] = if min > NLERP_COS {
                    RotationPath::Nlerp
                } else if min >= POLY_COS {
                    RotationPath::Polynomial
                } else {
                    RotationPath::Trigonometric
                };
            }
        }
        self.paths = paths;
    }

    /// The `f32` and 16-bit keys of sample `s`.
    #[inline(always)]
    pub(crate) fn sample_keys(&self, s: usize) -> SampleKeys<'_> {
        SampleKeys {
            f32s: &self.keys[s * self.stride..(s + 1) * self.stride],
            u16s: &self.qkeys[s * self.qstride..(s + 1) * self.qstride],
        }
    }

    /// The `W` components (four lanes each) of an animated channel in one sample.
    #[inline(always)]
    pub(crate) fn load<const W: usize>(&self, ch: &Channel, keys: &SampleKeys) -> [Vec4; W] {
        let o = ch.offset as usize;
        if !ch.quantized {
            // One bounds check for the W loads.
            return *<&[Vec4; W]>::try_from(&keys.f32s[o..o + W]).expect("W components");
        }
        let q = &keys.u16s[o..o + 4 * W];
        let r = &self.ranges[ch.range as usize..ch.range as usize + 2 * W];
        std::array::from_fn(|c| {
            let lanes = Vec4::new(
                f32::from(q[4 * c]),
                f32::from(q[4 * c + 1]),
                f32::from(q[4 * c + 2]),
                f32::from(q[4 * c + 3]),
            );
            r[c] + lanes * r[W + c]
        })
    }

    /// Component `c` of lane `i` of a `width`-component animated channel at sample `s`,
    /// decoded one value at a time (the scalar reference's view of the keys).
    pub(crate) fn lane_component(
        &self,
        ch: &Channel,
        s: usize,
        c: usize,
        i: usize,
        width: usize,
    ) -> f32 {
        let o = ch.offset as usize;
        if !ch.quantized {
            return self.keys[s * self.stride + o + c][i];
        }
        let q = self.qkeys[s * self.qstride + o + 4 * c + i];
        let r = ch.range as usize;
        self.ranges[r + c][i] + f32::from(q) * self.ranges[r + width + c][i]
    }

    #[inline(always)]
    pub(crate) fn load_quat(&self, ch: &Channel, keys: &SampleKeys) -> SoaQuat {
        let [x, y, z, w] = self.load::<4>(ch, keys);
        SoaQuat { x, y, z, w }
    }

    #[inline(always)]
    pub(crate) fn load_vec3(&self, ch: &Channel, keys: &SampleKeys) -> SoaVec3 {
        let [x, y, z] = self.load::<3>(ch, keys);
        SoaVec3 { x, y, z }
    }

    /// The source clip's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Duration, seconds.
    #[must_use]
    pub fn duration(&self) -> f32 {
        self.duration
    }

    /// Joints of the skeleton it was laid out for.
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.joints
    }

    /// SoA groups (a sampled pose's length).
    #[must_use]
    pub fn group_count(&self) -> usize {
        self.groups.len()
    }

    /// Sample times, seconds.
    #[must_use]
    pub fn sample_times(&self) -> &[f32] {
        &self.times
    }

    /// Bytes of key data read per sample (both ends of an interval read twice this).
    #[must_use]
    pub fn bytes_per_sample(&self) -> usize {
        self.stride * std::mem::size_of::<Vec4>() + self.qstride * 2
    }

    /// Total bytes held (keys, constants, layout, paths, index, times).
    #[must_use]
    pub fn size_bytes(&self) -> usize {
        use std::mem::size_of;
        self.keys.len() * size_of::<Vec4>()
            + self.qkeys.len() * 2
            + self.ranges.len() * size_of::<Vec4>()
            + self.constant.len() * size_of::<SoaTransform>()
            + self.groups.len() * size_of::<GroupLayout>()
            + self.paths.len()
            + (self.index.len() + self.times.len()) * 4
    }

    /// The samples around `t` and the fraction between them: `times[s0] <= t < times[s1]`
    /// with `s1 = s0 + 1`, or `s0 = s1` (fraction 0) before the first and from the last
    /// sample on.
    #[inline]
    pub(crate) fn locate(&self, t: f32, cursor: &mut SoaCursor) -> Located {
        let times = &self.times;
        let n = times.len();
        if n < 2 || t <= times[0] {
            cursor.interval = 0;
            return Located::at(0);
        }
        if t >= times[n - 1] {
            cursor.interval = (n - 2) as u32;
            return Located::at(n - 1);
        }
        let mut k = (cursor.interval as usize).min(n - 2);
        if !(times[k] <= t && t < times[k + 1]) {
            if t >= times[k + 1] && k + 2 < n && t < times[k + 2] {
                k += 1;
            } else {
                // Seek: start at the index segment's interval and walk forward.
                let segment = ((t * self.index_rate) as usize).min(self.index.len() - 1);
                k = self.index[segment] as usize;
                while k + 2 < n && times[k + 1] <= t {
                    k += 1;
                }
            }
        }
        cursor.interval = k as u32;
        let (t0, t1) = (times[k], times[k + 1]);
        Located {
            s0: k,
            s1: k + 1,
            alpha: (t - t0) / (t1 - t0),
        }
    }

    /// The rotation paths of every group for the interval starting at sample `s0` (the
    /// last interval's from the last sample on).
    #[inline(always)]
    pub(crate) fn paths_from(&self, s0: usize) -> &[RotationPath] {
        let k = s0.min(self.times.len().saturating_sub(2));
        let g = self.groups.len();
        &self.paths[k * g..(k + 1) * g]
    }
}

/// Two samples and the fraction between them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Located {
    pub s0: usize,
    pub s1: usize,
    pub alpha: f32,
}

impl Located {
    fn at(s: usize) -> Located {
        Located {
            s0: s,
            s1: s,
            alpha: 0.0,
        }
    }
}

/// Rotations less than ~3.6° apart: nlerp (as `slerp_shortest`).
pub(crate) const NLERP_COS: f32 = 0.9995;
/// Rotations up to 90° apart: Eberly's polynomial (as `slerp_shortest`).
pub(crate) const POLY_COS: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// One sample's keys: `f32` channels and 16-bit channels.
pub(crate) struct SampleKeys<'a> {
    pub f32s: &'a [Vec4],
    pub u16s: &'a [u16],
}
