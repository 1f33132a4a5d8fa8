//! Scripted sequences: cues on a character's timeline (a cinematic, the command line's
//! timelines), replayed deterministically through an [`Animator`].
//!
//! A [`Cue`] says: at global time `at_secs`, layer `layer` starts `motion` — a cut, or a
//! transition. [`Sequence::drive`] advances an animator to a time, stopping at every cue on
//! the way to issue it, so the result does not depend on how the span is split (the
//! animator's updates are exact in the step: phases in closed form or by Simpson's rule,
//! events by their crossing rule). The animator should be spawned at the first cue's time
//! ([`Animator::spawned_at_secs`]): before it, the first cue's motion holds its start pose.

use super::animator::Animator;
use super::error::{finite, AnimatorError};
use super::layer::Transition;
use super::motion::Play;
use super::rig::{MotionId, Rig};

/// One scripted command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cue {
    /// Global time, seconds (the clock the animator was spawned on).
    pub at_secs: f64,
    /// Index of the animator layer the cue drives.
    pub layer: usize,
    /// The motion the layer starts.
    pub motion: MotionId,
    /// How the motion starts (rate, loop mode and count, delay, start ratio).
    pub play: Play,
    /// `None`: a cut.
    pub transition: Option<Transition>,
}

/// Cues sorted by time (stable: cues at one time are issued in the order given).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sequence {
    cues: Vec<Cue>,
}

/// Where a drive has got to: the next cue to issue.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SequenceCursor {
    next: usize,
}

impl Sequence {
    /// Checks every cue against `rig` and `layers` (the animator's layer count).
    pub fn new(rig: &Rig, layers: usize, mut cues: Vec<Cue>) -> Result<Sequence, AnimatorError> {
        for c in &cues {
            finite("cue time", c.at_secs)?;
            if c.layer >= layers {
                return Err(AnimatorError::UnknownLayer(c.layer));
            }
            if c.motion.0 as usize >= rig.motions.len() {
                return Err(AnimatorError::UnknownMotion(format!("#{}", c.motion.0)));
            }
            c.play.validate()?;
            if let Some(t) = &c.transition {
                t.checked_secs()?;
            }
        }
        cues.sort_by(|a, b| a.at_secs.total_cmp(&b.at_secs));
        Ok(Sequence { cues })
    }

    /// The cues, by time.
    #[must_use]
    pub fn cues(&self) -> &[Cue] {
        &self.cues
    }

    /// Time of the first cue (where to spawn the animator), or 0 without cues.
    #[must_use]
    pub fn start_secs(&self) -> f64 {
        self.cues.first().map_or(0.0, |c| c.at_secs)
    }

    /// Advances `animator` to global `to_secs`, issuing every cue due on the way;
    /// `after_update` sees the animator after each update (to collect events or root
    /// motion). Times before the animator's current one issue due cues and do not move it.
    pub fn drive(
        &self,
        animator: &mut Animator,
        cursor: &mut SequenceCursor,
        to_secs: f64,
        mut after_update: impl FnMut(&Animator),
    ) -> Result<(), AnimatorError> {
        let to = finite("time", to_secs)?;
        loop {
            let now = animator.global_secs();
            match self.cues.get(cursor.next) {
                Some(c) if c.at_secs <= now.max(to) => {
                    if c.at_secs > now {
                        animator.update_to(c.at_secs);
                        after_update(animator);
                    }
                    match &c.transition {
                        None => animator.play(c.layer, c.motion, &c.play)?,
                        Some(t) => animator.transition(c.layer, c.motion, &c.play, t)?,
                    }
                    cursor.next += 1;
                }
                _ => break,
            }
        }
        if to > animator.global_secs() {
            animator.update_to(to);
            after_update(animator);
        }
        Ok(())
    }
}

/// An animator bound to a sequence that can be moved to any time: forward by driving it,
/// backward by replaying from the spawn (a scrubber, a command line's `--time` list).
pub struct SequencePlayer {
    rig: std::sync::Arc<Rig>,
    layers: Vec<super::LayerSpec>,
    sequence: Sequence,
    animator: Animator,
    cursor: SequenceCursor,
}

impl SequencePlayer {
    /// An animator of `rig` with `layers`, spawned at the sequence's first cue.
    pub fn new(
        rig: std::sync::Arc<Rig>,
        layers: Vec<super::LayerSpec>,
        sequence: Sequence,
    ) -> Result<SequencePlayer, AnimatorError> {
        let animator = Self::fresh(&rig, &layers, &sequence)?;
        Ok(SequencePlayer {
            rig,
            layers,
            sequence,
            animator,
            cursor: SequenceCursor::default(),
        })
    }

    fn fresh(
        rig: &std::sync::Arc<Rig>,
        layers: &[super::LayerSpec],
        sequence: &Sequence,
    ) -> Result<Animator, AnimatorError> {
        Ok(Animator::new(rig.clone(), layers)?.spawned_at_secs(sequence.start_secs()))
    }

    /// Moves to global `secs` (replaying from the spawn when `secs` is before the current
    /// time); `after_update` sees every update on the way.
    pub fn seek(
        &mut self,
        secs: f64,
        after_update: impl FnMut(&Animator),
    ) -> Result<(), AnimatorError> {
        if secs < self.animator.global_secs() {
            self.animator = Self::fresh(&self.rig, &self.layers, &self.sequence)?;
            self.cursor = SequenceCursor::default();
        }
        self.sequence
            .drive(&mut self.animator, &mut self.cursor, secs, after_update)
    }

    /// The animator, at the last time sought.
    #[must_use]
    pub fn animator(&self) -> &Animator {
        &self.animator
    }

    /// The animator, mutably (to reset its root-motion total, say).
    pub fn animator_mut(&mut self) -> &mut Animator {
        &mut self.animator
    }

    /// The sequence.
    #[must_use]
    pub fn sequence(&self) -> &Sequence {
        &self.sequence
    }
}
