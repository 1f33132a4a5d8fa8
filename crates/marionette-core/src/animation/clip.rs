//! Animation clips: keyframed tracks on joints and morph-weight slots.
//!
//! A clip is built from tracks that are validated on construction (finite values,
//! non-decreasing non-negative times, value counts that match the interpolation), so the
//! sampler never meets bad data. Times are clip-local seconds (`f32`).

use glam::{Quat, Vec3};

/// How values between two keys are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Interpolation {
    /// Key k's value for `t_k <= t < t_{k+1}`.
    Step,
    /// Component-wise lerp; rotations by slerp along the shortest path.
    Linear,
    /// glTF cubic Hermite spline: each key stores (in-tangent, value, out-tangent), tangents
    /// are scaled by the key interval; rotations are normalized after.
    CubicSpline,
}

impl Interpolation {
    /// The glTF spelling: `STEP`, `LINEAR`, `CUBICSPLINE`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Interpolation::Step => "STEP",
            Interpolation::Linear => "LINEAR",
            Interpolation::CubicSpline => "CUBICSPLINE",
        }
    }

    fn values_per_key(self) -> usize {
        match self {
            Interpolation::CubicSpline => 3,
            _ => 1,
        }
    }
}

/// Why a track or clip was rejected. Messages name the track and key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClipError {
    #[error("{track}: has no keys")]
    /// A track has no keys.
    NoKeys {
        /// The track's label.
        track: String,
    },
    #[error("{track}: key {key} time {time} is not finite")]
    /// A key time is NaN or infinite.
    NonFiniteTime {
        /// The track's label.
        track: String,
        /// Key index.
        key: usize,
        /// The time given, seconds.
        time: f32,
    },
    #[error("{track}: key {key} time {time} is negative")]
    /// A key time is below 0.
    NegativeTime {
        /// The track's label.
        track: String,
        /// Key index.
        key: usize,
        /// The time given, seconds.
        time: f32,
    },
    #[error("{track}: key {key} time {time} is before key {prev} time {prev_time} (times must not decrease)")]
    /// A key time is earlier than the one before it.
    DecreasingTime {
        /// The track's label.
        track: String,
        /// Key index.
        key: usize,
        /// The key's time, seconds.
        time: f32,
        /// Index of the previous key.
        prev: usize,
        /// The previous key's time, seconds.
        prev_time: f32,
    },
    #[error("{track}: {keys} keys with {interpolation} need {expected} values, got {got}")]
    /// The value count does not match keys × width × values per key (3 for CUBICSPLINE).
    ValueCount {
        /// The track's label.
        track: String,
        /// Number of keys.
        keys: usize,
        /// The interpolation's glTF spelling.
        interpolation: &'static str,
        /// Values required.
        expected: usize,
        /// Values given.
        got: usize,
    },
    #[error("{track}: value {index} is not finite")]
    /// A value (or tangent) is NaN or infinite.
    NonFiniteValue {
        /// The track's label.
        track: String,
        /// Index into the track's values.
        index: usize,
    },
    #[error("{track}: rotation key {index} has zero length")]
    /// A rotation value has zero length and cannot be normalized.
    ZeroRotation {
        /// The track's label.
        track: String,
        /// Index into the track's values.
        index: usize,
    },
    #[error("{track}: targets {what} {target}, but there are only {count}")]
    /// A track targets a joint or morph slot that does not exist.
    TargetOutOfRange {
        /// The track's label.
        track: String,
        /// `"joint"` or `"morph slot"`.
        what: &'static str,
        /// The target index given.
        target: u32,
        /// How many joints or morph slots there are.
        count: usize,
    },
}

/// One animated property: key times and values.
///
/// `values` holds `width` values per key (1 for translation/rotation/scale, the target
/// count for morph weights); with [`Interpolation::CubicSpline`] each key stores
/// in-tangents, values, out-tangents (`3 * width` values per key, in that order, as glTF).
#[derive(Clone, Debug, PartialEq)]
pub struct Track<V> {
    /// Joint index (T/R/S tracks) or morph slot index (weight tracks).
    pub target: u32,
    /// How values between keys are computed.
    pub interpolation: Interpolation,
    /// Key times, clip-local seconds, non-negative and non-decreasing.
    pub times: Vec<f32>,
    /// `width` values per key (`3 * width` for CUBICSPLINE: in-tangents, values, out-tangents).
    pub values: Vec<V>,
    /// Values per key: 1 for translation/rotation/scale, the target count for morph weights.
    pub width: usize,
}

/// Translation or scale track.
pub type Vec3Track = Track<Vec3>;
/// Rotation track (unit quaternions).
pub type RotationTrack = Track<Quat>;
/// Morph-weight track: `width` weights per key.
pub type MorphWeightsTrack = Track<f32>;

/// Values that a track can hold.
pub trait TrackValue: Copy {
    /// True when every component is finite.
    fn is_finite_value(&self) -> bool;
}
impl TrackValue for Vec3 {
    fn is_finite_value(&self) -> bool {
        self.is_finite()
    }
}
impl TrackValue for Quat {
    fn is_finite_value(&self) -> bool {
        self.is_finite()
    }
}
impl TrackValue for f32 {
    fn is_finite_value(&self) -> bool {
        self.is_finite()
    }
}

impl<V: TrackValue> Track<V> {
    /// Validates and builds a track. `label` names it in errors
    /// (e.g. `"animation 2 channel 5"`).
    pub fn new(
        label: &str,
        target: u32,
        interpolation: Interpolation,
        times: Vec<f32>,
        values: Vec<V>,
        width: usize,
    ) -> Result<Self, ClipError> {
        let track = || label.to_string();
        if times.is_empty() {
            return Err(ClipError::NoKeys { track: track() });
        }
        for (k, &t) in times.iter().enumerate() {
            if !t.is_finite() {
                return Err(ClipError::NonFiniteTime {
                    track: track(),
                    key: k,
                    time: t,
                });
            }
            if t < 0.0 {
                return Err(ClipError::NegativeTime {
                    track: track(),
                    key: k,
                    time: t,
                });
            }
            if k > 0 && t < times[k - 1] {
                return Err(ClipError::DecreasingTime {
                    track: track(),
                    key: k,
                    time: t,
                    prev: k - 1,
                    prev_time: times[k - 1],
                });
            }
        }
        let expected = times.len() * width * interpolation.values_per_key();
        if values.len() != expected || width == 0 {
            return Err(ClipError::ValueCount {
                track: track(),
                keys: times.len(),
                interpolation: interpolation.as_str(),
                expected,
                got: values.len(),
            });
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite_value()) {
            return Err(ClipError::NonFiniteValue {
                track: track(),
                index,
            });
        }
        Ok(Track {
            target,
            interpolation,
            times,
            values,
            width,
        })
    }

    /// Time of the last key (seconds).
    #[must_use]
    pub fn end_time(&self) -> f32 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// Number of keys.
    #[must_use]
    pub fn key_count(&self) -> usize {
        self.times.len()
    }

    /// Value of key `k` (the spline vertex for cubic tracks), `width` values.
    #[must_use]
    pub fn key_values(&self, k: usize) -> &[V] {
        let w = self.width;
        match self.interpolation {
            Interpolation::CubicSpline => &self.values[(3 * k + 1) * w..(3 * k + 2) * w],
            _ => &self.values[k * w..(k + 1) * w],
        }
    }
}

impl RotationTrack {
    /// Like [`Track::new`], then normalizes every rotation key (not the cubic tangents).
    /// glTF requires unit rotations; real files (SimpleSkin) are off by up to 2e-4.
    pub fn new_rotation(
        label: &str,
        target: u32,
        interpolation: Interpolation,
        times: Vec<f32>,
        mut values: Vec<Quat>,
    ) -> Result<Self, ClipError> {
        let cubic = interpolation == Interpolation::CubicSpline;
        for (i, q) in values.iter_mut().enumerate() {
            if cubic && i % 3 != 1 {
                continue;
            }
            let len = q.length();
            if len.is_finite() && len <= 1e-12 {
                return Err(ClipError::ZeroRotation {
                    track: label.to_string(),
                    index: i,
                });
            }
            if len.is_finite() {
                *q /= len;
            }
        }
        Track::new(label, target, interpolation, times, values, 1)
    }
}

/// A keyframed clip: tracks for joint translation, rotation, scale and morph weights.
#[derive(Clone, Debug, Default)]
pub struct Clip {
    /// The clip's name (e.g. the glTF animation name; may be empty).
    pub name: String,
    /// The last key time over all tracks (seconds).
    pub duration: f32,
    /// Joint translation tracks (local space, model units).
    pub translations: Vec<Vec3Track>,
    /// Joint rotation tracks (local space, unit quaternions).
    pub rotations: Vec<RotationTrack>,
    /// Joint scale tracks (local space).
    pub scales: Vec<Vec3Track>,
    /// Morph-weight tracks, one per morph slot.
    pub weights: Vec<MorphWeightsTrack>,
    /// Frame rate where the clip has one (BVH, or uniformly spaced keys), Hz.
    pub frame_rate_hz: Option<f32>,
}

impl Clip {
    /// Builds a clip; its duration is the last key time over all tracks.
    #[must_use]
    pub fn new(
        name: impl Into<String>,
        translations: Vec<Vec3Track>,
        rotations: Vec<RotationTrack>,
        scales: Vec<Vec3Track>,
        weights: Vec<MorphWeightsTrack>,
    ) -> Clip {
        let mut clip = Clip {
            name: name.into(),
            duration: 0.0,
            translations,
            rotations,
            scales,
            weights,
            frame_rate_hz: None,
        };
        clip.duration = clip.all_times().fold(0.0f32, |d, times| {
            d.max(times.last().copied().unwrap_or(0.0))
        });
        clip.frame_rate_hz = crate::frames::detect_frame_rate(clip.all_times());
        clip
    }

    /// Total number of tracks (the size of a [`crate::SamplingContext`]).
    #[must_use]
    pub fn track_count(&self) -> usize {
        self.translations.len() + self.rotations.len() + self.scales.len() + self.weights.len()
    }

    /// Key-time arrays of every track, in sampling-context order.
    pub fn all_times(&self) -> impl Iterator<Item = &[f32]> + Clone {
        self.translations
            .iter()
            .map(|t| t.times.as_slice())
            .chain(self.rotations.iter().map(|t| t.times.as_slice()))
            .chain(self.scales.iter().map(|t| t.times.as_slice()))
            .chain(self.weights.iter().map(|t| t.times.as_slice()))
    }

    /// Interpolation of every track, in sampling-context order.
    pub fn all_interpolations(&self) -> impl Iterator<Item = Interpolation> + '_ {
        self.translations
            .iter()
            .map(|t| t.interpolation)
            .chain(self.rotations.iter().map(|t| t.interpolation))
            .chain(self.scales.iter().map(|t| t.interpolation))
            .chain(self.weights.iter().map(|t| t.interpolation))
    }

    /// True when every track ends where it starts (first and last key values agree to
    /// 1e-4, rotations to 1e-6 in |dot|): the clip loops, and its last sample is redundant.
    #[must_use]
    pub fn looks_looping(&self) -> bool {
        fn close(a: &[Vec3], b: &[Vec3]) -> bool {
            a.iter()
                .zip(b)
                .all(|(a, b)| (*a - *b).abs().max_element() <= 1e-4 * (1.0 + a.abs().max_element()))
        }
        let vec3_ok = |t: &Vec3Track| close(t.key_values(0), t.key_values(t.key_count() - 1));
        self.track_count() > 0
            && self.translations.iter().all(vec3_ok)
            && self.scales.iter().all(vec3_ok)
            && self.rotations.iter().all(|t| {
                let (a, b) = (t.key_values(0)[0], t.key_values(t.key_count() - 1)[0]);
                a.dot(b).abs() >= 1.0 - 1e-6
            })
            && self.weights.iter().all(|t| {
                let (a, b) = (t.key_values(0), t.key_values(t.key_count() - 1));
                a.iter().zip(b).all(|(a, b)| (a - b).abs() <= 1e-4)
            })
    }

    /// The clip's frame grid, where it has a frame rate; looping as [`Clip::looks_looping`].
    #[must_use]
    pub fn frame_timing(&self) -> Option<crate::FrameTiming> {
        self.frame_rate_hz.map(|rate| crate::FrameTiming {
            frame_rate_hz: rate,
            duration_secs: self.duration,
            looping: self.looks_looping(),
        })
    }

    /// Checks that every track targets an existing joint or morph slot with the right width.
    pub fn check_targets(
        &self,
        joint_count: usize,
        slot_widths: &[usize],
    ) -> Result<(), ClipError> {
        let joints = self
            .translations
            .iter()
            .map(|t| ("translation", t.target))
            .chain(self.rotations.iter().map(|t| ("rotation", t.target)))
            .chain(self.scales.iter().map(|t| ("scale", t.target)));
        for (kind, target) in joints {
            if target as usize >= joint_count {
                return Err(ClipError::TargetOutOfRange {
                    track: format!("clip '{}' {kind} track", self.name),
                    what: "joint",
                    target,
                    count: joint_count,
                });
            }
        }
        for w in &self.weights {
            match slot_widths.get(w.target as usize) {
                None => {
                    return Err(ClipError::TargetOutOfRange {
                        track: format!("clip '{}' weights track", self.name),
                        what: "morph slot",
                        target: w.target,
                        count: slot_widths.len(),
                    })
                }
                Some(&width) if width != w.width => {
                    return Err(ClipError::ValueCount {
                        track: format!(
                            "clip '{}' weights track for morph slot {}",
                            self.name, w.target
                        ),
                        keys: w.key_count(),
                        interpolation: w.interpolation.as_str(),
                        expected: w.key_count() * width * w.interpolation.values_per_key(),
                        got: w.values.len(),
                    })
                }
                Some(_) => {}
            }
        }
        Ok(())
    }
}
