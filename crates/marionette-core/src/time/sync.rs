//! Synchronization: sync groups, sync markers and the 1D blend space.
//!
//! ## Sync groups (phase)
//! Clips of different lengths advance at one normalized rate. With weights `wᵢ`
//! (normalized to sum 1) and durations `dᵢ` the group's cycle length is `T = Σ wᵢ·dᵢ`; its
//! phase `u ∈ [0, 1)` advances by `dt / T` and clip `i` is sampled at `u·dᵢ`. A 2 s run and
//! a 3 s walk blended 50/50 both complete one cycle in 2.5 s, so their feet stay in step.
//!
//! ## Sync markers
//! When cycles are not uniform (the left foot plants at 10 % of one clip and 40 % of
//! another), phase alone misaligns them. [`SyncMarkers`] name points on each clip's cycle
//! (`left`, `right`); the group then advances a *marker phase* `m ∈ [0, n)` (integer part:
//! the segment since marker `⌊m⌋`, fraction: the way to the next marker) and each clip is
//! sampled at the local time of `m` on its own markers, so every clip reaches each marker
//! at the same instant. Segment `k` lasts `Σ wᵢ·segᵢₖ` seconds.
//!
//! ## 1D blend space
//! Clips placed on a parameter axis (speed: walk at 1.2 m/s, run at 3.5 m/s). For a value
//! of the parameter the two neighbouring clips are blended linearly by their distance to it
//! (clamped at the ends) and run as one sync group.

use crate::blend::{BlendError, BlendJob, BlendLayer, JointAccum};
use crate::clip::Clip;
use crate::local_to_model::JobError;
use crate::sampling::{SamplingContext, SamplingJob};
use crate::time::{check_finite, TimeError};
use crate::transform::Transform;

/// Why a sync operation was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SyncError {
    #[error("sync member {index}: weight {weight} must be finite and >= 0")]
    /// A member weight is not finite or negative.
    BadWeight {
        /// Member index.
        index: usize,
        /// The weight given.
        weight: f32,
    },
    #[error("sync member {index}: duration {duration_secs} must be finite and > 0")]
    /// A member clip duration is not finite or not > 0.
    BadDuration {
        /// Member index.
        index: usize,
        /// The duration given, seconds.
        duration_secs: f64,
    },
    #[error("sync group: {weights} weights for {members} members")]
    /// The number of weights (or contexts, poses) does not match the number of members.
    CountMismatch {
        /// Weights given.
        weights: usize,
        /// Members (clips) in the group.
        members: usize,
    },
    #[error("sync group: the weights sum to 0")]
    /// Every member weight is 0, so the group has no cycle length.
    ZeroTotalWeight,
    #[error("sync markers: {0}")]
    /// Sync markers are invalid (bad clip duration, no markers, a time outside the clip, two at one time, or members whose markers do not follow one cycle).
    Markers(String),
    #[error("blend space: {0}")]
    /// A blend space is invalid (no clips, a non-finite parameter, or two clips at one parameter).
    Space(String),
    #[error("blend space parameter {0} is not finite")]
    /// The blend-space parameter is NaN or infinite; holds it.
    ParameterNotFinite(f32),
    #[error(transparent)]
    /// A clock time or step was rejected.
    Time(#[from] TimeError),
    #[error(transparent)]
    /// The blend of the sampled poses was rejected.
    Blend(#[from] BlendError),
    #[error(transparent)]
    /// Sampling a clip was rejected (buffers too small, targets out of range).
    Job(#[from] JobError),
}

fn check_members(weights: &[f32], durations: &[f64]) -> Result<f64, SyncError> {
    if weights.len() != durations.len() {
        return Err(SyncError::CountMismatch {
            weights: weights.len(),
            members: durations.len(),
        });
    }
    let mut total = 0.0f64;
    for (index, (&w, &d)) in weights.iter().zip(durations).enumerate() {
        if !(w.is_finite() && w >= 0.0) {
            return Err(SyncError::BadWeight { index, weight: w });
        }
        if !(d.is_finite() && d > 0.0) {
            return Err(SyncError::BadDuration {
                index,
                duration_secs: d,
            });
        }
        total += f64::from(w);
    }
    if total <= 0.0 {
        return Err(SyncError::ZeroTotalWeight);
    }
    Ok(total)
}

/// The cycle length `Σ wᵢ·dᵢ / Σ wᵢ` of a sync group, seconds.
pub fn cycle_secs(weights: &[f32], durations_secs: &[f64]) -> Result<f64, SyncError> {
    let total = check_members(weights, durations_secs)?;
    Ok(weights
        .iter()
        .zip(durations_secs)
        .map(|(&w, &d)| f64::from(w) * d)
        .sum::<f64>()
        / total)
}

/// A phase-synchronized group: one normalized time shared by its members. Caller-owned
/// frame-to-frame state (the phase), advanced by the frame's step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SyncGroup {
    ratio: f64,
    cycles: u64,
}

impl SyncGroup {
    /// A group at phase `ratio` (wrapped into `[0, 1)`).
    pub fn at_ratio(ratio: f64) -> Result<Self, SyncError> {
        let r = check_finite("sync ratio", ratio)?;
        Ok(SyncGroup {
            ratio: r.rem_euclid(1.0),
            cycles: 0,
        })
    }

    /// The shared normalized time `u ∈ [0, 1)`.
    #[must_use]
    pub fn ratio(&self) -> f64 {
        self.ratio
    }

    /// Whole cycles completed.
    #[must_use]
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Local time of a member of duration `duration_secs`: `u · d`.
    #[must_use]
    pub fn local_secs(&self, duration_secs: f64) -> f64 {
        self.ratio * duration_secs
    }

    /// Advances by `dt_secs` (finite, may be negative) under the current weights.
    pub fn advance(
        &mut self,
        dt_secs: f64,
        weights: &[f32],
        durations_secs: &[f64],
    ) -> Result<(), SyncError> {
        let dt = check_finite("sync step", dt_secs)?;
        let cycle = cycle_secs(weights, durations_secs)?;
        let u = self.ratio + dt / cycle;
        let whole = u.floor();
        self.ratio = u - whole;
        if self.ratio >= 1.0 {
            self.ratio = 0.0;
        }
        if whole > 0.0 {
            self.cycles += whole as u64;
        }
        Ok(())
    }
}

/// Named points on one clip's cycle (foot plants), sorted by time.
#[derive(Clone, Debug, PartialEq)]
pub struct SyncMarkers {
    names: Vec<String>,
    times_secs: Vec<f64>,
    duration_secs: f64,
}

impl SyncMarkers {
    /// Markers of a clip of `duration_secs`; at least one, times in `[0, duration)`, distinct.
    pub fn new(duration_secs: f64, markers: &[(&str, f64)]) -> Result<Self, SyncError> {
        if !(duration_secs.is_finite() && duration_secs > 0.0) {
            return Err(SyncError::Markers(format!(
                "clip duration {duration_secs} must be > 0"
            )));
        }
        if markers.is_empty() {
            return Err(SyncError::Markers("need at least one marker".into()));
        }
        let mut sorted: Vec<(&str, f64)> = markers.to_vec();
        for (name, t) in &sorted {
            if !(t.is_finite() && *t >= 0.0 && *t < duration_secs) {
                return Err(SyncError::Markers(format!(
                    "marker '{name}' at {t} s is outside [0, {duration_secs}) s"
                )));
            }
        }
        sorted.sort_by(|a, b| a.1.total_cmp(&b.1));
        if let Some(w) = sorted.windows(2).find(|w| w[0].1 == w[1].1) {
            return Err(SyncError::Markers(format!(
                "markers '{}' and '{}' share the time {} s",
                w[0].0, w[1].0, w[0].1
            )));
        }
        Ok(SyncMarkers {
            names: sorted.iter().map(|m| m.0.to_string()).collect(),
            times_secs: sorted.iter().map(|m| m.1).collect(),
            duration_secs,
        })
    }

    /// Number of markers.
    #[must_use]
    pub fn len(&self) -> usize {
        self.times_secs.len()
    }

    /// Always false (a marker set has at least one marker).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.times_secs.is_empty()
    }

    /// Length of segment `k` (marker `k` to the next, wrapping), seconds.
    #[must_use]
    pub fn segment_secs(&self, k: usize) -> f64 {
        let n = self.len();
        let k = k % n;
        if k + 1 < n {
            self.times_secs[k + 1] - self.times_secs[k]
        } else {
            self.times_secs[0] + self.duration_secs - self.times_secs[k]
        }
    }

    /// Local time at marker phase `m` (segment `⌊m⌋`, fraction `m − ⌊m⌋`), in `[0, d)`.
    #[must_use]
    pub fn local_secs(&self, marker_phase: f64) -> f64 {
        let n = self.len() as f64;
        let m = marker_phase.rem_euclid(n);
        let k = (m.floor() as usize).min(self.len() - 1);
        let t = self.times_secs[k] + (m - k as f64) * self.segment_secs(k);
        t.rem_euclid(self.duration_secs)
    }

    /// Marker phase at local time `t` (the inverse of [`Self::local_secs`]).
    #[must_use]
    pub fn marker_phase(&self, local_secs: f64) -> f64 {
        let n = self.len();
        let t = local_secs.rem_euclid(self.duration_secs);
        // Segment: the last marker at or before t, or the wrapping last segment.
        let k = match self.times_secs.partition_point(|&x| x <= t) {
            0 => n - 1,
            i => i - 1,
        };
        let start = self.times_secs[k];
        let since = if t >= start {
            t - start
        } else {
            t + self.duration_secs - start
        };
        k as f64 + since / self.segment_secs(k)
    }

    /// Name of marker `k` (markers are in time order).
    ///
    /// # Panics
    /// If `k >= len()`.
    #[must_use]
    pub fn name(&self, k: usize) -> &str {
        &self.names[k]
    }

    /// Local time of marker `k`, seconds, in `[0, duration)`.
    ///
    /// # Panics
    /// If `k >= len()`.
    #[must_use]
    pub fn time_secs(&self, k: usize) -> f64 {
        self.times_secs[k]
    }

    /// Index of the marker called `name`.
    #[must_use]
    pub fn find(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

/// A group synchronized by markers: every member reaches each marker at the same instant.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerSyncGroup {
    members: Vec<SyncMarkers>,
    /// Per member: its marker index matching the leader's marker 0.
    offsets: Vec<usize>,
    /// Per member: its clip duration, seconds (kept so `advance` allocates nothing).
    durations: Vec<f64>,
    /// Marker phase in the leader's (member 0's) numbering, `[0, n)`.
    phase: f64,
}

impl MarkerSyncGroup {
    /// A group of members whose marker names form the same cycle (up to where each starts);
    /// member 0 leads the numbering. Starts at marker phase 0 (the leader's first marker).
    pub fn new(members: Vec<SyncMarkers>) -> Result<Self, SyncError> {
        let Some(leader) = members.first() else {
            return Err(SyncError::Markers(
                "a marker sync group needs a member".into(),
            ));
        };
        let n = leader.len();
        let mut offsets = Vec::with_capacity(members.len());
        for (i, m) in members.iter().enumerate() {
            let off = m.find(&leader.names[0]);
            let matches = m.len() == n
                && off.is_some_and(|o| (0..n).all(|k| m.names[(k + o) % n] == leader.names[k]));
            if !matches {
                return Err(SyncError::Markers(format!(
                    "member {i} markers [{}] do not follow the cycle of member 0 [{}]",
                    m.names.join(", "),
                    leader.names.join(", ")
                )));
            }
            offsets.push(off.unwrap_or(0));
        }
        let durations = members.iter().map(|m| m.duration_secs).collect();
        Ok(MarkerSyncGroup {
            members,
            offsets,
            durations,
            phase: 0.0,
        })
    }

    /// Marker phase `[0, n)` in the leader's numbering.
    #[must_use]
    pub fn marker_phase(&self) -> f64 {
        self.phase
    }

    /// Sets the phase from the leader's local time.
    pub fn set_leader_local_secs(&mut self, local_secs: f64) -> Result<(), SyncError> {
        let t = check_finite("marker sync local time", local_secs)?;
        self.phase = self.members[0].marker_phase(t);
        Ok(())
    }

    /// Local time of member `i`, seconds.
    #[must_use]
    pub fn local_secs(&self, member: usize) -> f64 {
        let m = &self.members[member];
        m.local_secs(self.phase + self.offsets[member] as f64)
    }

    /// Advances by `dt_secs >= 0` under `weights` (one per member): segment `k` lasts
    /// `Σ wᵢ·segᵢₖ / Σ wᵢ` seconds. Allocates nothing.
    pub fn advance(&mut self, dt_secs: f64, weights: &[f32]) -> Result<(), SyncError> {
        let mut dt = check_finite("marker sync step", dt_secs)?;
        let durations = &self.durations;
        let total = check_members(weights, durations)?;
        if dt < 0.0 {
            return Err(SyncError::Markers(format!("step {dt} s is negative")));
        }
        let n = self.members[0].len();
        // At most one full cycle of segments per iteration batch; whole cycles first.
        let cycle = cycle_secs(weights, durations)?;
        dt = dt.rem_euclid(cycle);
        let seg_len = |k: usize| -> f64 {
            self.members
                .iter()
                .zip(&self.offsets)
                .zip(weights)
                .map(|((m, &o), &w)| f64::from(w) * m.segment_secs(k + o))
                .sum::<f64>()
                / total
        };
        for _ in 0..=n {
            let k = (self.phase.floor() as usize).min(n - 1);
            let len = seg_len(k);
            let left = (k as f64 + 1.0 - self.phase) * len;
            if dt < left {
                self.phase += dt / len;
                break;
            }
            dt -= left;
            self.phase = ((k + 1) % n) as f64;
        }
        if self.phase >= n as f64 {
            self.phase -= n as f64;
        }
        Ok(())
    }
}

/// Clips placed on a parameter axis; see the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct BlendSpace1D {
    /// (parameter, clip index), strictly increasing parameters.
    points: Vec<(f32, usize)>,
}

impl BlendSpace1D {
    /// A space from `(parameter, clip)` points (any order; parameters finite and distinct).
    pub fn new(mut points: Vec<(f32, usize)>) -> Result<Self, SyncError> {
        if points.is_empty() {
            return Err(SyncError::Space("needs at least one clip".into()));
        }
        if let Some(p) = points.iter().find(|p| !p.0.is_finite()) {
            return Err(SyncError::Space(format!(
                "clip {} has parameter {}",
                p.1, p.0
            )));
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(w) = points.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(SyncError::Space(format!(
                "clips {} and {} share the parameter {}",
                w[0].1, w[1].1, w[0].0
            )));
        }
        Ok(BlendSpace1D { points })
    }

    /// The points, sorted by parameter.
    #[must_use]
    pub fn points(&self) -> &[(f32, usize)] {
        &self.points
    }

    /// The two neighbours of `parameter` and their weights: `[(clip, weight); 2]`, weights
    /// summing to 1 (clamped at the ends: the end clip with weight 1, twice).
    pub fn weights(&self, parameter: f32) -> Result<[(usize, f32); 2], SyncError> {
        if !parameter.is_finite() {
            return Err(SyncError::ParameterNotFinite(parameter));
        }
        let p = &self.points;
        let last = p.len() - 1;
        if parameter <= p[0].0 {
            return Ok([(p[0].1, 1.0), (p[0].1, 0.0)]);
        }
        if parameter >= p[last].0 {
            return Ok([(p[last].1, 1.0), (p[last].1, 0.0)]);
        }
        let i = p.partition_point(|q| q.0 <= parameter) - 1;
        let alpha = (parameter - p[i].0) / (p[i + 1].0 - p[i].0);
        Ok([(p[i].1, 1.0 - alpha), (p[i + 1].1, alpha)])
    }
}

/// Samples clips at one shared phase and blends them: the evaluation step of a sync group,
/// a phase-synced cross-fade or a blend space. Clips of weight 0 are not sampled.
///
/// Each clip `i` is sampled at `ratio · durationᵢ` over the rest pose into `poses[i]`, then
/// blended with `weights` by a [`BlendJob`]. Morph weights are sampled into `morph_weights`
/// (scratch; not blended).
pub struct SyncedBlendJob<'a> {
    /// The clips, one per member.
    pub clips: &'a [&'a Clip],
    /// Blend weight of each clip (>= 0); clips of weight 0 are not sampled.
    pub weights: &'a [f32],
    /// Shared normalized time, `[0, 1]`.
    pub ratio: f64,
    /// One sampling context per clip.
    pub contexts: &'a mut [SamplingContext],
    /// One scratch pose per clip, each at least as long as `rest`.
    pub poses: &'a mut [Vec<Transform>],
    /// Rest pose: the joint count, and what each clip is sampled over.
    pub rest: &'a [Transform],
    /// Morph weights scratch, laid out by `weight_offsets` (sampled, not blended).
    pub morph_weights: &'a mut [f32],
    /// Morph-slot offsets into `morph_weights` (one per slot).
    pub weight_offsets: &'a [u32],
    /// Blend scratch, one per joint.
    pub scratch: &'a mut [JointAccum],
    /// The blended local pose, at least as long as `rest`.
    pub output: &'a mut [Transform],
}

impl SyncedBlendJob<'_> {
    /// Validates counts and the ratio, samples, blends.
    pub fn run(&mut self) -> Result<(), SyncError> {
        let n = self.clips.len();
        if self.weights.len() != n || self.contexts.len() != n || self.poses.len() < n {
            return Err(SyncError::CountMismatch {
                weights: self.weights.len(),
                members: n,
            });
        }
        let ratio = check_finite("synced blend ratio", self.ratio)?;
        for (i, clip) in self.clips.iter().enumerate() {
            let w = self.weights[i];
            if !(w.is_finite() && w >= 0.0) {
                return Err(SyncError::BadWeight {
                    index: i,
                    weight: w,
                });
            }
            if w == 0.0 {
                continue;
            }
            let pose = &mut self.poses[i];
            crate::local_to_model::check_len("synced blend pose", self.rest.len(), pose.len())?;
            pose[..self.rest.len()].copy_from_slice(self.rest);
            SamplingJob {
                clip,
                context: &mut self.contexts[i],
                time: (ratio.clamp(0.0, 1.0) * f64::from(clip.duration)) as f32,
                local: pose,
                weights: self.morph_weights,
                weight_offsets: self.weight_offsets,
            }
            .run()?;
        }
        // At most a handful of layers: build them on the stack for up to 8 clips.
        const MAX: usize = 8;
        if n > MAX {
            return Err(SyncError::Space(format!(
                "{n} clips exceed the synced-blend limit of {MAX}"
            )));
        }
        let mut layers = [BlendLayer {
            local: self.rest,
            weight: 0.0,
            mask: None,
        }; MAX];
        for ((layer, pose), &weight) in layers.iter_mut().zip(self.poses.iter()).zip(self.weights) {
            *layer = BlendLayer {
                local: pose,
                weight,
                mask: None,
            };
        }
        BlendJob {
            layers: &layers[..n],
            additive: &[],
            rest: self.rest,
            threshold: crate::blend::DEFAULT_BLEND_THRESHOLD,
            scratch: self.scratch,
            output: self.output,
        }
        .run()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycle_length_is_the_weighted_mean_duration() {
        assert_eq!(cycle_secs(&[0.5, 0.5], &[2.0, 3.0]).unwrap(), 2.5);
        assert_eq!(
            cycle_secs(&[1.0, 3.0], &[2.0, 3.0]).unwrap(),
            2.75,
            "weights normalized"
        );
        assert_eq!(cycle_secs(&[1.0, 0.0], &[2.0, 3.0]).unwrap(), 2.0);
    }

    #[test]
    fn run_and_walk_complete_cycles_together() {
        // The seed's example: a 2 s run and a 3 s walk.
        let d = [2.0, 3.0];
        let w = [0.5, 0.5];
        let mut g = SyncGroup::default();
        for _ in 0..25 {
            g.advance(0.1, &w, &d).unwrap();
        }
        assert!(g.ratio() < 1e-9 || g.ratio() > 1.0 - 1e-9, "{}", g.ratio());
        g.advance(1.25, &w, &d).unwrap();
        assert!((g.ratio() - 0.5).abs() < 1e-9);
        assert!((g.local_secs(2.0) - 1.0).abs() < 1e-9);
        assert!((g.local_secs(3.0) - 1.5).abs() < 1e-9);
        assert_eq!(g.cycles(), 1);
    }

    #[test]
    fn sync_rejects_bad_input() {
        let mut g = SyncGroup::default();
        assert!(matches!(
            g.advance(0.1, &[f32::NAN], &[1.0]),
            Err(SyncError::BadWeight { .. })
        ));
        assert!(matches!(
            g.advance(0.1, &[-1.0], &[1.0]),
            Err(SyncError::BadWeight { .. })
        ));
        assert!(matches!(
            g.advance(0.1, &[0.0], &[1.0]),
            Err(SyncError::ZeroTotalWeight)
        ));
        assert!(matches!(
            g.advance(0.1, &[1.0], &[0.0]),
            Err(SyncError::BadDuration { .. })
        ));
        assert!(matches!(
            g.advance(f64::NAN, &[1.0], &[1.0]),
            Err(SyncError::Time(_))
        ));
        assert!(matches!(
            g.advance(0.1, &[1.0, 1.0], &[1.0]),
            Err(SyncError::CountMismatch { .. })
        ));
        assert!(SyncGroup::at_ratio(f64::INFINITY).is_err());
        assert_eq!(g, SyncGroup::default(), "refused steps change nothing");
    }

    #[test]
    fn markers_map_both_ways() {
        let m = SyncMarkers::new(1.0, &[("right", 0.6), ("left", 0.1)]).unwrap();
        assert_eq!(m.marker_phase(0.1), 0.0);
        assert!((m.marker_phase(0.35) - 0.5).abs() < 1e-12);
        assert_eq!(m.marker_phase(0.6), 1.0);
        assert!(
            (m.marker_phase(0.05) - (1.0 + 0.45 / 0.5)).abs() < 1e-12,
            "wrapping segment"
        );
        for t in [0.0, 0.05, 0.1, 0.3, 0.6, 0.99] {
            assert!((m.local_secs(m.marker_phase(t)) - t).abs() < 1e-12, "{t}");
        }
        assert!(SyncMarkers::new(1.0, &[("a", 1.0)]).is_err());
        assert!(SyncMarkers::new(1.0, &[]).is_err());
        assert!(SyncMarkers::new(1.0, &[("a", 0.5), ("b", 0.5)]).is_err());
    }

    #[test]
    fn marker_sync_aligns_non_uniform_cycles() {
        // Walk plants left at 10 %, right at 60 %; a limp plants right at 30 %, left at 90 %.
        let walk = SyncMarkers::new(1.0, &[("left", 0.1), ("right", 0.6)]).unwrap();
        let limp = SyncMarkers::new(2.0, &[("right", 0.6), ("left", 1.8)]).unwrap();
        let mut g = MarkerSyncGroup::new(vec![walk.clone(), limp.clone()]).unwrap();
        let w = [0.5, 0.5];
        assert_eq!(
            (g.local_secs(0), g.local_secs(1)),
            (0.1, 1.8),
            "both on their left plant"
        );
        // Segment left→right lasts 0.5 s (walk) and 0.8 s (limp): 0.65 s at 50/50.
        g.advance(0.65, &w).unwrap();
        assert!((g.local_secs(0) - 0.6).abs() < 1e-9, "{}", g.local_secs(0));
        assert!((g.local_secs(1) - 0.6).abs() < 1e-9, "{}", g.local_secs(1));
        // Step finely: every plant happens in both clips on the same step.
        let mut prev = (g.local_secs(0), g.local_secs(1));
        let crossed = |a: f64, b: f64, at: f64| {
            if b >= a {
                a < at && at <= b
            } else {
                at > a || at <= b
            }
        };
        let mut hits = 0;
        for step in 0..4000 {
            g.advance(1e-3, &w).unwrap();
            let now = (g.local_secs(0), g.local_secs(1));
            for (name, walk_at, limp_at) in [("left", 0.1, 1.8), ("right", 0.6, 0.6)] {
                let a = crossed(prev.0, now.0, walk_at);
                let b = crossed(prev.1, now.1, limp_at);
                assert_eq!(a, b, "{name} at step {step}: {prev:?} -> {now:?}");
                hits += usize::from(a);
            }
            prev = now;
        }
        assert!(hits >= 4, "{hits}");
        let bad = SyncMarkers::new(1.0, &[("left", 0.1), ("jump", 0.6)]).unwrap();
        assert!(MarkerSyncGroup::new(vec![walk, bad]).is_err());
        assert!(MarkerSyncGroup::new(vec![limp]).is_ok());
    }

    #[test]
    fn blend_space_picks_neighbours() {
        let s = BlendSpace1D::new(vec![(3.5, 1), (1.2, 0), (6.0, 2)]).unwrap();
        assert_eq!(s.weights(0.0).unwrap(), [(0, 1.0), (0, 0.0)]);
        assert_eq!(s.weights(9.0).unwrap(), [(2, 1.0), (2, 0.0)]);
        let [(a, wa), (b, wb)] = s.weights(2.35).unwrap();
        assert_eq!((a, b), (0, 1));
        assert!((wa - 0.5).abs() < 1e-6 && (wb - 0.5).abs() < 1e-6);
        assert_eq!(s.weights(3.5).unwrap()[1], (2, 0.0));
        assert!(s.weights(f32::NAN).is_err());
        assert!(BlendSpace1D::new(vec![]).is_err());
        assert!(BlendSpace1D::new(vec![(1.0, 0), (1.0, 1)]).is_err());
        assert!(BlendSpace1D::new(vec![(f32::INFINITY, 0)]).is_err());
    }
}
