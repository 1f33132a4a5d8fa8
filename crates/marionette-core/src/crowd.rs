//! Crowds: many characters of one model, each its own [`Animator`], updated in parallel.
//!
//! A crowd is a `Vec<Animator>` sharing one [`Rig`]: every character plays its own motions,
//! transitions and events; [`Crowd::update`] advances them all on rayon's current pool
//! (`ThreadPool::install` picks the thread count) and allocates nothing. Characters start
//! in exactly the state the caller gives ([`Crowd::new`]'s `setup`); [`Crowd::two_clip`] is
//! the classic benchmark crowd (every character a phase-synced blend of two clips, with its
//! own phase and weight).

use std::sync::Arc;

use glam::Mat4;

use crate::animator::{Animator, AnimatorError, LayerSpec, MotionId, Outputs, Play, Rig};

/// Characters of one rig.
pub struct Crowd {
    animators: Vec<Animator>,
}

/// Where one character of a [`Crowd::two_clip`] crowd starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoClipState {
    /// Phase in `[0, 1]`.
    pub phase: f32,
    /// Weight of the second clip in `[0, 1]`.
    pub weight: f32,
}

impl Crowd {
    /// `count` characters with `layers` keeping `outputs`, each set up by
    /// `setup(index, animator)` (play its motions, set its weights) before the first update.
    pub fn new(
        rig: Arc<Rig>,
        layers: &[LayerSpec],
        outputs: Outputs,
        count: usize,
        mut setup: impl FnMut(usize, &mut Animator) -> Result<(), AnimatorError>,
    ) -> Result<Crowd, AnimatorError> {
        let mut animators = Vec::with_capacity(count);
        for i in 0..count {
            let mut a = Animator::with_outputs(rig.clone(), layers, outputs)?;
            setup(i, &mut a)?;
            animators.push(a);
        }
        Ok(Crowd { animators })
    }

    /// One character per `states` entry, each playing `blend` (a two-clip synced blend of
    /// the rig, see [`Rig::add_blend`]) looping at rate 1 from its phase with its weight;
    /// the characters keep their palettes only ([`Outputs::PALETTES`]).
    pub fn two_clip(
        rig: Arc<Rig>,
        blend: MotionId,
        states: &[TwoClipState],
    ) -> Result<Crowd, AnimatorError> {
        Self::new(
            rig,
            &[LayerSpec::base("base")],
            Outputs::PALETTES,
            states.len(),
            |i, a| {
                let s = states[i];
                let play = Play {
                    start_ratio: f64::from(s.phase),
                    ..Play::repeat(1.0)
                };
                a.play(0, blend, &play)?;
                a.set_blend_weights(0, &[1.0 - s.weight, s.weight])
            },
        )
    }

    /// Number of characters.
    #[must_use]
    pub fn len(&self) -> usize {
        self.animators.len()
    }

    /// True for a crowd of nobody.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.animators.is_empty()
    }

    /// Character `i`.
    #[must_use]
    pub fn animator(&self, i: usize) -> &Animator {
        &self.animators[i]
    }

    /// Character `i`, to command it.
    pub fn animator_mut(&mut self, i: usize) -> &mut Animator {
        &mut self.animators[i]
    }

    /// Every character.
    #[must_use]
    pub fn animators(&self) -> &[Animator] {
        &self.animators
    }

    /// Skin `skin`'s palette of character `i` after the last update.
    #[must_use]
    pub fn palette(&self, i: usize, skin: usize) -> &[Mat4] {
        self.animators[i].palette(skin)
    }

    /// Advances every character by `dt_secs`. Allocates nothing.
    pub fn update(&mut self, dt_secs: f64) {
        crate::animator::update_all(&mut self.animators, dt_secs);
    }
}
