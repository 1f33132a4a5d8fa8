//! A playing motion: its clips (members), their progress along their own timelines, their
//! key cursors and their last root-motion sample.

use crate::playback::{LoopMode, Playback};
use crate::soa::{sample_soa, SoaCursor, SoaTransform};

use super::error::{finite, AnimatorError};
use super::rig::{MotionId, MotionKind, Rig, MAX_MEMBERS};
use super::root_motion::{MotionSum, RootMotion};

/// How a motion starts playing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Play {
    /// Clip seconds per second: 1 normal, 2 twice as fast, negative in reverse, 0 holds.
    pub rate: f64,
    /// What happens at the clip's ends (once, repeat, ping-pong).
    pub loop_mode: LoopMode,
    /// Passes before a repeating clip holds (`None`: forever).
    pub loop_count: Option<u32>,
    /// Seconds until the motion starts moving (it holds its start pose meanwhile); negative:
    /// it started that long ago.
    pub delay_secs: f64,
    /// Where it starts, as the fraction of its first pass already travelled, in `[0, 1]`
    /// (0: the beginning of the pass — the end of the clip for a reversed one).
    /// Phase-synced transitions start the target at the source's clip position instead.
    pub start_ratio: f64,
}

impl Default for Play {
    fn default() -> Self {
        Play {
            rate: 1.0,
            loop_mode: LoopMode::Repeat,
            loop_count: None,
            delay_secs: 0.0,
            start_ratio: 0.0,
        }
    }
}

impl Play {
    /// Plays once at rate 1 and holds the last pose.
    #[must_use]
    pub fn once() -> Self {
        Play {
            loop_mode: LoopMode::Once,
            ..Play::default()
        }
    }

    /// Loops forever at `rate`.
    #[must_use]
    pub fn repeat(rate: f64) -> Self {
        Play {
            rate,
            ..Play::default()
        }
    }

    pub(crate) fn validate(&self) -> Result<(), AnimatorError> {
        finite("rate", self.rate)?;
        finite("delay", self.delay_secs)?;
        super::error::within("start ratio", self.start_ratio, 0.0, 1.0, "[0, 1]")?;
        if self.loop_count == Some(0) {
            return Err(AnimatorError::Invalid(
                "loop count must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// One clip of a playing motion.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Member {
    pub clip: u32,
    /// Weight within the motion (the members' weights sum to 1).
    pub weight: f32,
    pub cursor: SoaCursor,
    /// Clip seconds travelled (the playback's progress).
    pub progress_secs: f64,
    pub playback: Playback,
    /// `D(local)` at the last sample, and the loop count `n` it was on.
    pub root: RootMotion,
    pub root_pass: i64,
    pub root_valid: bool,
    /// Not moved yet since it started at progress 0: its first step also reports events
    /// at progress 0 (the clip's start itself).
    pub fresh: bool,
    /// Index into `Rig::masks`, or `u32::MAX`.
    pub mask: u32,
}

/// No mask.
pub(crate) const NO_MASK: u32 = u32::MAX;

impl Member {
    /// The member's mask, SoA.
    pub(crate) fn mask<'r>(&self, rig: &'r Rig) -> Option<&'r [glam::Vec4]> {
        rig.masks.get(self.mask as usize).map(Vec::as_slice)
    }

    /// The member's mask weight at the root-motion joint.
    pub(crate) fn mask_root(&self, rig: &Rig) -> f32 {
        rig.mask_roots
            .get(self.mask as usize)
            .copied()
            .unwrap_or(1.0)
    }

    pub(crate) fn local_secs(&self, progress_secs: f64) -> f64 {
        self.playback.state_at_progress(progress_secs).local_secs
    }

    /// Adds the root motion since the member's last sample to `sum` (`d` is `D(local)` now;
    /// `loop_motion` the clip's root motion over one loop) and remembers `d`.
    pub(crate) fn accumulate_root(
        &mut self,
        rig: &Rig,
        d: RootMotion,
        loop_motion: &RootMotion,
        sum: &mut MotionSum,
    ) {
        let n = self.root_pass(self.progress_secs);
        if self.root_valid {
            let delta = self
                .root
                .inverse()
                .then(&loop_motion.pow(n - self.root_pass))
                .then(&d);
            sum.add(&delta, self.weight * self.mask_root(rig));
        }
        self.root = d;
        self.root_pass = n;
        self.root_valid = true;
    }

    /// Loop count for root-motion accumulation at `progress_secs`.
    pub(crate) fn root_pass(&self, progress_secs: f64) -> i64 {
        let s = self.playback.state_at_progress(progress_secs);
        match self.playback.loop_mode() {
            LoopMode::Repeat if self.playback.rate() < 0.0 => -(s.pass as i64),
            LoopMode::Repeat => s.pass as i64,
            _ => 0,
        }
    }
}

fn placeholder_playback() -> Playback {
    Playback::once(1.0).expect("a 1 s playback is valid")
}

/// A motion in a layer slot. Its member storage is reused from one motion to the next.
#[derive(Clone, Debug)]
#[repr(C)]
pub(crate) struct MotionState {
    pub rate: f64,
    pub delay_secs: f64,
    pub count: usize,
    pub motion: MotionId,
    /// Members advance as one sync group (blend spaces, synced blends, single clips).
    pub synced: bool,
    pub members: [Member; MAX_MEMBERS],
}

impl Default for MotionState {
    fn default() -> Self {
        let member = Member {
            clip: 0,
            weight: 0.0,
            cursor: SoaCursor::default(),
            progress_secs: 0.0,
            playback: placeholder_playback(),
            root: RootMotion::IDENTITY,
            root_pass: 0,
            root_valid: false,
            fresh: false,
            mask: NO_MASK,
        };
        MotionState {
            motion: MotionId(0),
            members: [member; MAX_MEMBERS],
            count: 0,
            synced: true,
            rate: 1.0,
            delay_secs: 0.0,
        }
    }
}

impl MotionState {
    /// Sets up `motion` as `play` says. Allocates nothing.
    pub(crate) fn start(
        &mut self,
        rig: &Rig,
        motion: MotionId,
        play: &Play,
    ) -> Result<(), AnimatorError> {
        play.validate()?;
        let def = rig
            .motions
            .get(motion.0 as usize)
            .ok_or_else(|| AnimatorError::UnknownMotion(format!("#{}", motion.0)))?;
        let sign = if play.rate < 0.0 { -1.0 } else { 1.0 };
        let mut add =
            |i: usize, clip: u32, weight: f32, mask: Option<u32>| -> Result<(), AnimatorError> {
                let d = f64::from(rig.clips[clip as usize].duration);
                let playback = Playback::new(d, 0.0, sign, play.loop_mode, play.loop_count)?;
                self.members[i] = Member {
                    clip,
                    weight,
                    cursor: SoaCursor::default(),
                    progress_secs: 0.0,
                    playback,
                    root: RootMotion::IDENTITY,
                    root_pass: 0,
                    root_valid: false,
                    fresh: false,
                    mask: mask.unwrap_or(NO_MASK),
                };
                Ok(())
            };
        let (count, synced) = match &def.kind {
            MotionKind::Clip(c) => {
                add(0, *c, 1.0, None)?;
                (1, true)
            }
            MotionKind::Blend {
                clips,
                masks,
                synced,
            } => {
                let total: f32 = clips.iter().map(|c| c.1).sum();
                for (i, (&(c, w), &mask)) in clips.iter().zip(masks).enumerate() {
                    add(i, c, w / total, mask)?;
                }
                (clips.len(), *synced)
            }
            MotionKind::Space1D(space) => {
                for (i, &(_, c)) in space.points().iter().enumerate() {
                    add(i, c as u32, if i == 0 { 1.0 } else { 0.0 }, None)?;
                }
                (space.points().len(), true)
            }
            MotionKind::Space2D(space) => {
                for (i, &(_, c)) in space.points().iter().enumerate() {
                    add(i, c as u32, if i == 0 { 1.0 } else { 0.0 }, None)?;
                }
                (space.points().len(), true)
            }
        };
        self.motion = motion;
        self.count = count;
        self.synced = synced;
        self.rate = play.rate;
        self.delay_secs = play.delay_secs.max(0.0);
        for m in self.members_mut() {
            m.progress_secs = play.start_ratio * m.playback.duration_secs();
            m.fresh = m.progress_secs == 0.0;
        }
        if play.delay_secs < 0.0 {
            self.advance_secs(rig, -play.delay_secs * play.rate.abs());
        }
        Ok(())
    }

    /// One clip sampled at full weight without a mask: its pose needs no normalizing.
    pub(crate) fn is_single_clip(&self) -> bool {
        let mut sampled = self.members().iter().filter(|m| m.weight > 0.0);
        sampled
            .next()
            .is_some_and(|m| m.weight == 1.0 && m.mask == NO_MASK)
            && sampled.next().is_none()
    }

    /// The members in use.
    pub(crate) fn members(&self) -> &[Member] {
        &self.members[..self.count]
    }

    pub(crate) fn members_mut(&mut self) -> &mut [Member] {
        &mut self.members[..self.count]
    }

    /// Clip seconds of one cycle at rate 1: the weighted duration of the members.
    pub(crate) fn cycle_clip_secs(&self, rig: &Rig) -> f64 {
        let mut sum = 0.0;
        let mut weight = 0.0;
        for m in self.members() {
            sum += f64::from(m.weight) * f64::from(rig.clips[m.clip as usize].duration);
            weight += f64::from(m.weight);
        }
        if weight > 0.0 {
            sum / weight
        } else {
            f64::from(rig.clips[self.members[0].clip as usize].duration)
        }
    }

    /// Global seconds of one cycle (`f64::INFINITY` when it holds).
    pub(crate) fn cycle_secs(&self, rig: &Rig) -> f64 {
        let c = self.cycle_clip_secs(rig);
        if self.rate == 0.0 || c <= 0.0 {
            f64::INFINITY
        } else {
            c / self.rate.abs()
        }
    }

    /// Phase of the motion: the first member's `local / duration` on its current pass.
    pub(crate) fn ratio(&self) -> f64 {
        let m = &self.members[0];
        m.playback.state_at_progress(m.progress_secs).ratio
    }

    /// Puts every member at clip position `ratio` (`local / duration`) on its first pass.
    pub(crate) fn set_ratio(&mut self, ratio: f64) {
        for m in self.members_mut() {
            let d = m.playback.duration_secs();
            let local = ratio.clamp(0.0, 1.0) * d;
            m.progress_secs = if m.playback.pass_reversed(0) {
                d - local
            } else {
                local
            };
        }
    }

    /// Advances by `clip_secs` clip seconds of the motion's own cycle: synced members by
    /// the same fraction of their cycle, others by the same seconds.
    pub(crate) fn advance_secs(&mut self, rig: &Rig, clip_secs: f64) {
        if self.synced {
            let cycle = self.cycle_clip_secs(rig);
            if cycle > 0.0 {
                self.advance_cycles(clip_secs / cycle);
            }
        } else {
            for m in self.members_mut() {
                m.progress_secs += clip_secs;
            }
        }
    }

    /// Advances every member by `cycles` of its own duration.
    pub(crate) fn advance_cycles(&mut self, cycles: f64) {
        for m in self.members_mut() {
            m.progress_secs += cycles * m.playback.duration_secs();
        }
    }

    /// Progress of every member `ahead_secs` of global time from now (without changing
    /// anything), into `out`.
    pub(crate) fn progress_ahead(&self, rig: &Rig, ahead_secs: f64, out: &mut [f64]) {
        let clip_secs = ahead_secs * self.rate.abs();
        let cycle = self.cycle_clip_secs(rig);
        for (o, m) in out.iter_mut().zip(self.members()) {
            *o = m.progress_secs
                + if self.synced && cycle > 0.0 {
                    clip_secs / cycle * m.playback.duration_secs()
                } else {
                    clip_secs
                };
        }
    }
}

/// Samples `member` at `progress_secs` into `pose` (over whatever `pose` holds; the caller
/// resets it) with root motion removed; returns `D(local)` where root motion is on.
pub(crate) fn sample_member(
    rig: &Rig,
    member: &Member,
    cursor: &mut SoaCursor,
    progress_secs: f64,
    pose: &mut [SoaTransform],
) -> Option<RootMotion> {
    let local = member.local_secs(progress_secs) as f32;
    sample_member_at(rig, member, cursor, local, pose)
}

/// [`sample_member`] at clip-local time `local_secs`.
pub(crate) fn sample_member_at(
    rig: &Rig,
    member: &Member,
    cursor: &mut SoaCursor,
    local_secs: f32,
    pose: &mut [SoaTransform],
) -> Option<RootMotion> {
    let clip = &rig.clips[member.clip as usize];
    sample_soa(&clip.soa, cursor, local_secs, pose);
    let (Some(extractor), Some(root)) = (&rig.root_motion, &clip.root) else {
        return None;
    };
    let d = extractor.extract(pose).then(&root.e0_inverse);
    extractor.remove(pose, &d);
    Some(d)
}
