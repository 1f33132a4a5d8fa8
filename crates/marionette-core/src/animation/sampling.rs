//! Sampling clips at any time into a local pose.
//!
//! Key lookup is separate from interpolation. A caller-owned [`SamplingContext`] keeps one
//! key cursor per track: playing forward checks the cursor's interval and the next one
//! (O(1) amortized per track); any other jump falls back to a binary search (O(log keys)).
//!
//! **LINEAR rotations use slerp** along the shortest path (glTF's definition; keys less than
//! about 1.8° apart — dot > 0.9995 — use normalized lerp, where the two differ by < 1e-6 rad).
//! nlerp would be cheaper; `tests/interpolation_error.rs` in `marionette-gltf` measures what
//! it would cost on the bundled assets (see ARCHITECTURE.md).

use crate::clip::{Clip, Interpolation, Track};
use crate::local_to_model::{check_len, JobError};
use crate::transform::Transform;
use glam::{Quat, Vec3, Vec4};

/// Where a time falls among a track's keys.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyLocation {
    /// Key at or before the time (clamped to the first/last key).
    pub key: usize,
    /// Fraction in `[0, 1)` between `key` and `key + 1`; 0 when clamped or exactly on a key.
    pub alpha: f32,
}

/// Finds `k` with `times[k] <= t < times[k + 1]`, starting from `cursor` and updating it.
///
/// Before the first key the first key holds; at or after the last, the last key holds.
/// Equal consecutive times make a jump: the later key wins at that time.
#[inline]
pub fn locate_key(times: &[f32], t: f32, cursor: &mut u32) -> KeyLocation {
    let n = times.len();
    if n < 2 || t <= times[0] {
        *cursor = 0;
        return KeyLocation { key: 0, alpha: 0.0 };
    }
    if t >= times[n - 1] {
        *cursor = (n - 1) as u32;
        return KeyLocation {
            key: n - 1,
            alpha: 0.0,
        };
    }
    // Here times[0] < t < times[n-1], so a k in 0..n-1 exists.
    let mut k = (*cursor as usize).min(n - 2);
    if !(times[k] <= t && t < times[k + 1]) {
        if t >= times[k + 1] && k + 2 < n && t < times[k + 2] {
            k += 1;
        } else {
            k = times.partition_point(|&x| x <= t) - 1;
        }
    }
    *cursor = k as u32;
    let (t0, t1) = (times[k], times[k + 1]);
    KeyLocation {
        key: k,
        alpha: (t - t0) / (t1 - t0),
    }
}

/// Per-track key cursors for one clip, owned by the caller (one per playing clip instance).
#[derive(Clone, Debug, Default)]
pub struct SamplingContext {
    cursors: Vec<u32>,
}

impl SamplingContext {
    /// A context sized for `clip`.
    #[must_use]
    pub fn new(clip: &Clip) -> Self {
        SamplingContext {
            cursors: vec![0; clip.track_count()],
        }
    }

    /// Resizes for `clip` (allocates only when it grows) and resets the cursors.
    pub fn reset(&mut self, clip: &Clip) {
        self.cursors.clear();
        self.cursors.resize(clip.track_count(), 0);
    }

    /// Number of track cursors.
    #[must_use]
    pub fn len(&self) -> usize {
        self.cursors.len()
    }

    /// True when sized for no tracks.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.cursors.is_empty()
    }
}

/// Values that interpolate: linear, and cubic Hermite with tangents.
pub(crate) trait Interpolate: Copy {
    fn lerp_keys(a: Self, b: Self, alpha: f32) -> Self;
    fn hermite(v0: Self, out0: Self, v1: Self, in1: Self, dt: f32, s: f32) -> Self;
}

impl Interpolate for Vec3 {
    #[inline]
    fn lerp_keys(a: Self, b: Self, alpha: f32) -> Self {
        a + (b - a) * alpha
    }
    #[inline]
    fn hermite(v0: Self, out0: Self, v1: Self, in1: Self, dt: f32, s: f32) -> Self {
        let [h00, h10, h01, h11] = hermite_basis(s);
        v0 * h00 + out0 * (h10 * dt) + v1 * h01 + in1 * (h11 * dt)
    }
}

impl Interpolate for Quat {
    #[inline]
    fn lerp_keys(a: Self, b: Self, alpha: f32) -> Self {
        slerp_shortest(a, b, alpha)
    }
    #[inline]
    fn hermite(v0: Self, out0: Self, v1: Self, in1: Self, dt: f32, s: f32) -> Self {
        let [h00, h10, h01, h11] = hermite_basis(s);
        let v = Vec4::from(v0) * h00
            + Vec4::from(out0) * (h10 * dt)
            + Vec4::from(v1) * h01
            + Vec4::from(in1) * (h11 * dt);
        let len = v.length();
        if len > 0.0 && len.is_finite() {
            Quat::from_vec4(v / len)
        } else {
            v0
        }
    }
}

impl Interpolate for f32 {
    #[inline]
    fn lerp_keys(a: Self, b: Self, alpha: f32) -> Self {
        a + (b - a) * alpha
    }
    #[inline]
    fn hermite(v0: Self, out0: Self, v1: Self, in1: Self, dt: f32, s: f32) -> Self {
        let [h00, h10, h01, h11] = hermite_basis(s);
        v0 * h00 + out0 * (h10 * dt) + v1 * h01 + in1 * (h11 * dt)
    }
}

/// Hermite basis `[h00, h10, h01, h11]` at `s ∈ [0, 1]`.
#[inline]
fn hermite_basis(s: f32) -> [f32; 4] {
    let s2 = s * s;
    let s3 = s2 * s;
    [
        2.0 * s3 - 3.0 * s2 + 1.0,
        s3 - 2.0 * s2 + s,
        -2.0 * s3 + 3.0 * s2,
        s3 - s2,
    ]
}

/// Spherical interpolation along the shortest arc.
///
/// Keys whose rotations differ by less than ~3.6° (`cos θ > 0.9995`) use nlerp, within 1e-6 rad
/// of slerp there. For keys up to 90° apart (`cos θ ≥ 0.7071`, almost every other pair in
/// sampled animation) the weights `sin((1−t)θ)/sin θ` and `sin(tθ)/sin θ` come without trigonometry
/// from Eberly's polynomial form of slerp ("A Fast and Accurate Algorithm for Computing
/// SLERP", 2011; degree 8 in `cos θ − 1`), whose own error there is 1.4e-8 — below f32
/// rounding. Farther keys use `acos`/`sin`. `tests` check both against f64 slerp.
#[inline]
#[must_use]
pub fn slerp_shortest(a: Quat, b: Quat, alpha: f32) -> Quat {
    let d = a.dot(b);
    let (b, x) = if d < 0.0 { (-b, -d) } else { (b, d) };
    if x > 0.9995 {
        // Rotations less than ~3.6° apart: nlerp is within 1e-6 rad of slerp here, and cheapest.
        return (a + (b - a) * alpha).normalize();
    }
    let (wa, wb) = if x >= std::f32::consts::FRAC_1_SQRT_2 {
        (eberly_weight(1.0 - alpha, x), eberly_weight(alpha, x))
    } else {
        let theta = x.acos();
        let inv_sin = 1.0 / theta.sin();
        (
            ((1.0 - alpha) * theta).sin() * inv_sin,
            (alpha * theta).sin() * inv_sin,
        )
    };
    let q = a * wa + b * wb;
    // One Newton step of 1/|q| removes the residual drift of f32 rounding.
    let len2 = q.length_squared();
    q * (1.5 - 0.5 * len2)
}

/// Eberly's coefficients (n = 8): `u_i = 1 / (i (2i + 1))`, `v_i = i / (2i + 1)` for
/// i = 1..7, the last term scaled by `MU`. Shared with the SoA sampler.
pub(crate) const EBERLY_MU: f32 = 1.852_981_1;
pub(crate) const EBERLY_U: [f32; 8] = [
    1.0 / 3.0,
    1.0 / 10.0,
    1.0 / 21.0,
    1.0 / 36.0,
    1.0 / 55.0,
    1.0 / 78.0,
    1.0 / 105.0,
    EBERLY_MU / 136.0,
];
pub(crate) const EBERLY_V: [f32; 8] = [
    1.0 / 3.0,
    2.0 / 5.0,
    3.0 / 7.0,
    4.0 / 9.0,
    5.0 / 11.0,
    6.0 / 13.0,
    7.0 / 15.0,
    EBERLY_MU * 8.0 / 17.0,
];

/// `sin(t·θ) / sin θ` for `cos θ = x ∈ [0, 1]`, `t ∈ [0, 1]` (Eberly 2011, n = 8).
#[inline(always)]
fn eberly_weight(t: f32, x: f32) -> f32 {
    let xm1 = x - 1.0;
    let t2 = t * t;
    let mut acc = 1.0f32;
    for i in (0..8).rev() {
        acc = 1.0 + (EBERLY_U[i] * t2 - EBERLY_V[i]) * xm1 * acc;
    }
    t * acc
}

/// Normalized lerp along the shortest arc (what ozz uses; cheaper, slightly off slerp's path).
#[inline]
#[must_use]
pub fn nlerp_shortest(a: Quat, b: Quat, alpha: f32) -> Quat {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    (a + (b - a) * alpha).normalize()
}

/// Samples a single-width track at `t`.
#[inline]
pub(crate) fn sample_value<V: Interpolate>(track: &Track<V>, t: f32, cursor: &mut u32) -> V {
    let loc = locate_key(&track.times, t, cursor);
    let k = loc.key;
    match track.interpolation {
        Interpolation::Step => track.values[k],
        Interpolation::Linear => {
            if loc.alpha == 0.0 {
                track.values[k]
            } else {
                V::lerp_keys(track.values[k], track.values[k + 1], loc.alpha)
            }
        }
        Interpolation::CubicSpline => {
            let v = &track.values;
            if loc.alpha == 0.0 {
                v[3 * k + 1]
            } else {
                let dt = track.times[k + 1] - track.times[k];
                V::hermite(
                    v[3 * k + 1],
                    v[3 * k + 2],
                    v[3 * k + 4],
                    v[3 * k + 3],
                    dt,
                    loc.alpha,
                )
            }
        }
    }
}

/// Samples a `width`-wide track (morph weights) at `t` into `out[..width]`.
#[inline]
pub(crate) fn sample_wide(track: &Track<f32>, t: f32, cursor: &mut u32, out: &mut [f32]) {
    let loc = locate_key(&track.times, t, cursor);
    let (k, w) = (loc.key, track.width);
    let v = &track.values;
    match track.interpolation {
        Interpolation::Step => out.copy_from_slice(&v[k * w..(k + 1) * w]),
        Interpolation::Linear => {
            if loc.alpha == 0.0 {
                out.copy_from_slice(&v[k * w..(k + 1) * w]);
            } else {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = f32::lerp_keys(v[k * w + i], v[(k + 1) * w + i], loc.alpha);
                }
            }
        }
        Interpolation::CubicSpline => {
            // Key k occupies [3kw, 3kw+3w): in-tangents, values, out-tangents.
            let base0 = 3 * k * w;
            if loc.alpha == 0.0 {
                out.copy_from_slice(&v[base0 + w..base0 + 2 * w]);
            } else {
                let base1 = 3 * (k + 1) * w;
                let dt = track.times[k + 1] - track.times[k];
                for (i, o) in out.iter_mut().enumerate() {
                    *o = f32::hermite(
                        v[base0 + w + i],
                        v[base0 + 2 * w + i],
                        v[base1 + w + i],
                        v[base1 + i],
                        dt,
                        loc.alpha,
                    );
                }
            }
        }
    }
}

/// Samples a clip at a clip-local time into a local pose and morph weights.
///
/// Joints and weights the clip does not animate keep the values already in the outputs, so
/// fill them with the rest pose first ([`crate::Model::rest_local`] and
/// [`crate::Model::rest_weights`]), as glTF requires. Times outside `[0, duration]` hold
/// the first/last keys.
pub struct SamplingJob<'a> {
    /// The clip to sample.
    pub clip: &'a Clip,
    /// Key cursors for this clip (one context per playing clip instance, reused across frames).
    pub context: &'a mut SamplingContext,
    /// Clip-local time, seconds. Must be finite.
    pub time: f32,
    /// Local pose, one transform per joint (at least as many as the clip targets).
    pub local: &'a mut [Transform],
    /// Morph weights, laid out by [`crate::MorphSlot`] offsets.
    pub weights: &'a mut [f32],
    /// Morph-slot offsets into `weights` (one per slot).
    pub weight_offsets: &'a [u32],
}

impl SamplingJob<'_> {
    /// Checks the time, the context and that every target fits the outputs.
    pub fn validate(&self) -> Result<(), JobError> {
        if !self.time.is_finite() {
            return Err(JobError::Invalid {
                what: "sampling time",
                reason: format!("{} is not finite", self.time),
            });
        }
        check_len(
            "sampling context",
            self.clip.track_count(),
            self.context.len(),
        )?;
        let max_joint = self
            .clip
            .translations
            .iter()
            .chain(&self.clip.scales)
            .map(|t| t.target)
            .chain(self.clip.rotations.iter().map(|t| t.target))
            .max();
        if let Some(j) = max_joint {
            check_len("sampling output pose", j as usize + 1, self.local.len())?;
        }
        for w in &self.clip.weights {
            let Some(&offset) = self.weight_offsets.get(w.target as usize) else {
                return Err(JobError::Invalid {
                    what: "sampling weight offsets",
                    reason: format!("no offset for morph slot {}", w.target),
                });
            };
            check_len(
                "sampling output weights",
                offset as usize + w.width,
                self.weights.len(),
            )?;
        }
        Ok(())
    }

    /// Validates, then samples.
    pub fn run(&mut self) -> Result<(), JobError> {
        self.validate()?;
        sample_clip(
            self.clip,
            &mut self.context.cursors,
            self.time,
            self.local,
            self.weights,
            self.weight_offsets,
        );
        Ok(())
    }
}

/// The sampling kernel behind [`SamplingJob`]: `cursors` holds one entry per track of
/// `clip` (in [`Clip::all_times`] order), and every target must fit the outputs — which
/// [`SamplingJob::validate`] checks. Crowds keep the cursors of many characters in one
/// flat array and call this directly after validating once.
pub fn sample_clip(
    clip: &Clip,
    cursors: &mut [u32],
    t: f32,
    local: &mut [Transform],
    weights: &mut [f32],
    weight_offsets: &[u32],
) {
    let mut cursors = cursors.iter_mut();
    for (track, cursor) in clip.translations.iter().zip(cursors.by_ref()) {
        local[track.target as usize].translation = sample_value(track, t, cursor);
    }
    for (track, cursor) in clip.rotations.iter().zip(cursors.by_ref()) {
        local[track.target as usize].rotation = sample_value(track, t, cursor);
    }
    for (track, cursor) in clip.scales.iter().zip(cursors.by_ref()) {
        local[track.target as usize].scale = sample_value(track, t, cursor);
    }
    for (track, cursor) in clip.weights.iter().zip(cursors) {
        let offset = weight_offsets[track.target as usize] as usize;
        sample_wide(track, t, cursor, &mut weights[offset..offset + track.width]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_clamps_and_finds_intervals() {
        let times = [0.0, 1.0, 2.0, 4.0];
        let mut c = 0;
        assert_eq!(
            locate_key(&times, -1.0, &mut c),
            KeyLocation { key: 0, alpha: 0.0 }
        );
        assert_eq!(
            locate_key(&times, 0.5, &mut c),
            KeyLocation { key: 0, alpha: 0.5 }
        );
        assert_eq!(
            locate_key(&times, 1.0, &mut c),
            KeyLocation { key: 1, alpha: 0.0 }
        );
        assert_eq!(
            locate_key(&times, 3.0, &mut c),
            KeyLocation { key: 2, alpha: 0.5 }
        );
        assert_eq!(
            locate_key(&times, 4.0, &mut c),
            KeyLocation { key: 3, alpha: 0.0 }
        );
        assert_eq!(
            locate_key(&times, 9.0, &mut c),
            KeyLocation { key: 3, alpha: 0.0 }
        );
        // Backwards jump from the end falls back to binary search.
        assert_eq!(
            locate_key(&times, 0.25, &mut c),
            KeyLocation {
                key: 0,
                alpha: 0.25
            }
        );
    }

    #[test]
    fn cursor_agrees_with_fresh_search() {
        let times: Vec<f32> = (0..50).map(|i| (i as f32 * 0.37).powf(1.3)).collect();
        let mut warm = 0;
        for step in 0..2000 {
            let t = (step as f32 * 0.0137) % 40.0;
            let mut cold = 0;
            assert_eq!(
                locate_key(&times, t, &mut warm),
                locate_key(&times, t, &mut cold)
            );
        }
    }

    /// Exact slerp in f64.
    fn slerp_f64(a: Quat, b: Quat, t: f64) -> [f64; 4] {
        let (a, mut b) = (a.to_array().map(f64::from), b.to_array().map(f64::from));
        let mut d: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        if d < 0.0 {
            b.iter_mut().for_each(|x| *x = -*x);
            d = -d;
        }
        let theta = d.min(1.0).acos();
        if theta < 1e-12 {
            return a;
        }
        let (wa, wb) = (
            ((1.0 - t) * theta).sin() / theta.sin(),
            (t * theta).sin() / theta.sin(),
        );
        [0, 1, 2, 3].map(|i| wa * a[i] + wb * b[i])
    }

    #[test]
    fn polynomial_slerp_matches_f64_slerp() {
        let mut worst = 0.0f64;
        for i in 0..400 {
            // Key pairs from nearly equal to opposite (θ up to 180°), several axes.
            let angle = i as f32 / 399.0 * std::f32::consts::PI * 1.999;
            let axis = Vec3::new(1.0, (i % 7) as f32 - 3.0, 0.5).normalize();
            let a =
                Quat::from_axis_angle(Vec3::new(0.3, 1.0, -0.2).normalize(), 0.4 + i as f32 * 0.01);
            let b = a * Quat::from_axis_angle(axis, angle);
            for k in 0..=16 {
                let t = k as f32 / 16.0;
                let ours = slerp_shortest(a, b, t).to_array();
                let exact = slerp_f64(a, b, t as f64);
                let dot: f64 = ours.iter().zip(&exact).map(|(x, y)| *x as f64 * y).sum();
                let err = ours
                    .iter()
                    .zip(&exact)
                    .map(|(x, y)| (*x as f64 - dot.signum() * y).abs())
                    .fold(0.0, f64::max);
                worst = worst.max(err);
            }
        }
        eprintln!("polynomial slerp: worst component error vs f64 {worst:.2e}");
        assert!(worst < 1e-6, "worst component error {worst:e}");
    }

    #[test]
    fn slerp_hits_endpoints_and_takes_short_path() {
        let a = Quat::from_rotation_y(0.1);
        let b = Quat::from_rotation_y(2.0);
        assert!(slerp_shortest(a, b, 0.0).abs_diff_eq(a, 1e-6));
        assert!(slerp_shortest(a, b, 1.0).abs_diff_eq(b, 1e-6));
        let mid = slerp_shortest(a, -b, 0.5);
        assert!(mid.angle_between(Quat::from_rotation_y(1.05)) < 1e-5);
    }
}
