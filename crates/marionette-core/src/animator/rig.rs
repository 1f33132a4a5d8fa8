//! [`Rig`]: what every animator of one model shares — the clips in the runtime format, their
//! events and sync markers, named blends and blend spaces, root-motion settings. Built once,
//! then held in an `Arc` by any number of [`super::Animator`]s.

use std::sync::Arc;

use glam::Vec4;

use crate::blend::JointMask;
use crate::clip::Clip;
use crate::events::{ClipEvent, EventTrack};
use crate::graph::BlendSpace2D;
use crate::model::Model;
use crate::soa::{inverse_binds_are_affine, soa_mask, to_soa, SoaClip, SoaCursor, SoaTransform};
use crate::sync::{BlendSpace1D, SyncMarkers};

use super::error::AnimatorError;
use super::root_motion::{Extractor, RootMotion, RootMotionSettings};

/// Most clips one motion (blend or blend space) may name.
pub const MAX_MEMBERS: usize = 8;

/// A playable motion: a clip, or a blend or blend space over clips (see [`Rig::add_blend`],
/// [`Rig::add_blend_space_1d`]). Clip `i` of the model is `MotionId(i)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MotionId(pub u32);

/// How the clips of a motion combine.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum MotionKind {
    Clip(u32),
    /// Clips, their default weights (changed per animator with `set_blend_weights`) and
    /// masks (indices into `Rig::masks`).
    Blend {
        clips: Vec<(u32, f32)>,
        masks: Vec<Option<u32>>,
        synced: bool,
    },
    /// Clips on a parameter axis; always phase-synced.
    Space1D(BlendSpace1D),
    /// Clips on a parameter plane; always phase-synced.
    Space2D(BlendSpace2D),
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct MotionDef {
    pub name: String,
    pub kind: MotionKind,
}

/// One clip as the animator plays it.
#[derive(Clone, Debug)]
pub(crate) struct RigClip {
    pub soa: SoaClip,
    pub duration: f32,
    /// The clip's morph-weight tracks only (sampled beside the SoA pose).
    pub weights: Clip,
    pub events: EventTrack,
    pub markers: Option<SyncMarkers>,
    /// The first frame as an SoA pose: the reference of additive layers.
    pub first_pose: Vec<SoaTransform>,
    /// Morph weights at the first frame (rest weights where not animated).
    pub first_weights: Vec<f32>,
    /// Root motion: `E(0)⁻¹` and one pass `L = D(duration)`.
    pub root: Option<ClipRoot>,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct ClipRoot {
    pub e0_inverse: RootMotion,
    pub loop_motion: RootMotion,
}

/// The shared, immutable animation data of one model. `Send + Sync`; wrap it in an `Arc`.
#[derive(Clone, Debug)]
pub struct Rig {
    pub(crate) model: Arc<Model>,
    pub(crate) clips: Vec<RigClip>,
    pub(crate) motions: Vec<MotionDef>,
    pub(crate) rest: Vec<SoaTransform>,
    pub(crate) root_motion: Option<Extractor>,
    /// Per skin: whether every inverse bind matrix is affine (3×4 palette products).
    pub(crate) affine_skins: Vec<bool>,
    /// Per-joint masks of blend members, SoA.
    pub(crate) masks: Vec<Vec<Vec4>>,
    /// Each mask's weight at the root-motion joint (1 until root motion is set).
    pub(crate) mask_roots: Vec<f32>,
    mask_weights: Vec<JointMask>,
}

impl Rig {
    /// Lays out every clip of `model` in the runtime format ([`SoaClip`]); clips have no
    /// events, markers or root motion until set.
    pub fn new(model: Arc<Model>) -> Result<Rig, AnimatorError> {
        let skeleton = &model.skeleton;
        let mut rest =
            vec![SoaTransform::IDENTITY; crate::soa::group_count(skeleton.joint_count())];
        to_soa(skeleton.rest_pose(), &mut rest);
        let mut clips = Vec::with_capacity(model.clips.len());
        for (i, clip) in model.clips.iter().enumerate() {
            let bad = |reason: String| AnimatorError::Clip { clip: i, reason };
            if !(clip.duration.is_finite() && clip.duration >= 0.0) {
                return Err(bad(format!("duration {} s", clip.duration)));
            }
            let soa = SoaClip::from_clip(clip, skeleton)?;
            let weights = Clip {
                translations: Vec::new(),
                rotations: Vec::new(),
                scales: Vec::new(),
                ..clip.clone()
            };
            let mut first_pose = rest.clone();
            crate::soa::sample_soa(&soa, &mut SoaCursor::default(), 0.0, &mut first_pose);
            let mut first_weights = model.rest_weights().to_vec();
            super::sample::sample_weights(
                &weights,
                0.0,
                model.weight_offsets(),
                &mut first_weights,
            );
            clips.push(RigClip {
                soa,
                duration: clip.duration,
                weights,
                events: EventTrack::new(f64::from(clip.duration), Vec::new())?,
                markers: None,
                first_pose,
                first_weights,
                root: None,
            });
        }
        let motions = model
            .clips
            .iter()
            .enumerate()
            .map(|(i, c)| MotionDef {
                name: c.name.clone(),
                kind: MotionKind::Clip(i as u32),
            })
            .collect();
        let affine_skins = model.skins.iter().map(inverse_binds_are_affine).collect();
        Ok(Rig {
            model,
            clips,
            motions,
            rest,
            root_motion: None,
            affine_skins,
            masks: Vec::new(),
            mask_roots: Vec::new(),
            mask_weights: Vec::new(),
        })
    }

    /// The model the rig plays.
    #[must_use]
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Number of clips.
    #[must_use]
    pub fn clip_count(&self) -> usize {
        self.clips.len()
    }

    /// Duration of clip `clip`, seconds.
    #[must_use]
    pub fn clip_duration(&self, clip: usize) -> f32 {
        self.clips[clip].duration
    }

    /// The motion that plays clip `clip` alone.
    pub fn clip(&self, clip: usize) -> Result<MotionId, AnimatorError> {
        if clip < self.clips.len() {
            Ok(MotionId(clip as u32))
        } else {
            Err(AnimatorError::UnknownMotion(format!(
                "clip {clip} (the model has {})",
                self.clips.len()
            )))
        }
    }

    /// A motion by name (clips first, then blends and spaces), or a clip by decimal index.
    pub fn find(&self, name: &str) -> Result<MotionId, AnimatorError> {
        if let Some(i) = self.motions.iter().position(|m| m.name == name) {
            return Ok(MotionId(i as u32));
        }
        match name.parse::<usize>() {
            Ok(i) if i < self.clips.len() => Ok(MotionId(i as u32)),
            _ => Err(AnimatorError::UnknownMotion(format!("'{name}'"))),
        }
    }

    /// The name of a motion (a clip's name for clips).
    #[must_use]
    pub fn motion_name(&self, motion: MotionId) -> &str {
        &self.motions[motion.0 as usize].name
    }

    /// Sets clip `clip`'s events (clip-local times in `[0, duration]`).
    pub fn set_events(&mut self, clip: usize, events: Vec<ClipEvent>) -> Result<(), AnimatorError> {
        self.clip(clip)?;
        let d = f64::from(self.clips[clip].duration);
        self.clips[clip].events = EventTrack::new(d, events)?;
        Ok(())
    }

    /// The events of clip `clip`, sorted by time (an [`super::AnimatorEvent`]'s `event`
    /// indexes them).
    #[must_use]
    pub fn events(&self, clip: usize) -> &[ClipEvent] {
        self.clips[clip].events.events()
    }

    /// Sets clip `clip`'s sync markers (for [`super::SyncMode::Markers`] transitions).
    pub fn set_markers(
        &mut self,
        clip: usize,
        markers: &[(&str, f64)],
    ) -> Result<(), AnimatorError> {
        self.clip(clip)?;
        let d = f64::from(self.clips[clip].duration);
        self.clips[clip].markers = Some(SyncMarkers::new(d, markers)?);
        Ok(())
    }

    /// The sync markers of clip `clip`, if it has any (in time order).
    #[must_use]
    pub fn markers(&self, clip: usize) -> Option<&SyncMarkers> {
        self.clips.get(clip)?.markers.as_ref()
    }

    /// Adds an N-way blend of clips (weights ≥ 0, not all 0; at most [`MAX_MEMBERS`]);
    /// `synced`: the clips advance as one sync group (cycle `Σ wᵢ·dᵢ / Σ wᵢ`), else each on
    /// its own clock.
    pub fn add_blend(
        &mut self,
        name: &str,
        clips: &[(usize, f32)],
        synced: bool,
    ) -> Result<MotionId, AnimatorError> {
        check_members(self, name, clips.iter().map(|c| c.0), clips.len())?;
        if let Some(&(c, w)) = clips.iter().find(|c| !(c.1.is_finite() && c.1 >= 0.0)) {
            return Err(AnimatorError::Blend(format!(
                "'{name}': clip {c} has weight {w} (must be finite and >= 0)"
            )));
        }
        if clips.iter().all(|c| c.1 == 0.0) {
            return Err(AnimatorError::Blend(format!("'{name}': all weights are 0")));
        }
        let kind = MotionKind::Blend {
            clips: clips.iter().map(|&(c, w)| (c as u32, w)).collect(),
            masks: vec![None; clips.len()],
            synced,
        };
        Ok(self.push_motion(name, kind))
    }

    /// Adds an N-way blend whose clips may each be restricted by a per-joint mask: joint
    /// `j` blends the clips with weights `wᵢ · maskᵢ[j]` (the scalar `BlendJob`'s rule;
    /// e.g. the lower body from one clip, a wave on the arm from another).
    pub fn add_masked_blend(
        &mut self,
        name: &str,
        clips: &[(usize, f32, Option<JointMask>)],
        synced: bool,
    ) -> Result<MotionId, AnimatorError> {
        let plain: Vec<(usize, f32)> = clips.iter().map(|c| (c.0, c.1)).collect();
        let id = self.add_blend(name, &plain, synced)?;
        let joints = self.model.skeleton.joint_count();
        let mut indices = Vec::with_capacity(clips.len());
        for (_, _, mask) in clips {
            indices.push(match mask {
                None => None,
                Some(m) if m.weights().len() != joints => {
                    self.motions.pop();
                    return Err(AnimatorError::Blend(format!(
                        "'{name}': a mask has {} weights for {joints} joints",
                        m.weights().len()
                    )));
                }
                Some(m) => {
                    self.masks.push(soa_mask(m.weights()));
                    let root = self
                        .root_motion
                        .as_ref()
                        .map_or(1.0, |e| m.weights()[e.settings.joint as usize]);
                    self.mask_roots.push(root);
                    self.mask_weights.push(m.clone());
                    Some(self.masks.len() as u32 - 1)
                }
            });
        }
        if let MotionKind::Blend { masks, .. } = &mut self.motions[id.0 as usize].kind {
            *masks = indices;
        }
        Ok(id)
    }

    /// Adds a 1D blend space: `(parameter, clip)` points; its clips are phase-synced.
    pub fn add_blend_space_1d(
        &mut self,
        name: &str,
        points: &[(f32, usize)],
    ) -> Result<MotionId, AnimatorError> {
        check_members(self, name, points.iter().map(|p| p.1), points.len())?;
        let space = BlendSpace1D::new(points.to_vec())?;
        Ok(self.push_motion(name, MotionKind::Space1D(space)))
    }

    /// Adds a 2D blend space (freeform or grid, [`BlendSpace2D`]); its clips are
    /// phase-synced. [`super::Animator::set_blend_parameters_2d`] moves its parameter.
    pub fn add_blend_space_2d(
        &mut self,
        name: &str,
        space: BlendSpace2D,
    ) -> Result<MotionId, AnimatorError> {
        let points = space.points();
        check_members(self, name, points.iter().map(|p| p.1), points.len())?;
        Ok(self.push_motion(name, MotionKind::Space2D(space)))
    }

    /// Number of blend parameters of `motion`: 1 for a 1D blend space, 2 for a 2D one, 0
    /// otherwise (and for ids past the rig's motions).
    #[must_use]
    pub fn blend_space_dims(&self, motion: MotionId) -> usize {
        match self.motions.get(motion.0 as usize).map(|m| &m.kind) {
            Some(MotionKind::Space1D(_)) => 1,
            Some(MotionKind::Space2D(_)) => 2,
            _ => 0,
        }
    }

    /// Number of motions (clips, blends and spaces).
    #[must_use]
    pub fn motion_count(&self) -> usize {
        self.motions.len()
    }

    fn push_motion(&mut self, name: &str, kind: MotionKind) -> MotionId {
        self.motions.push(MotionDef {
            name: name.to_string(),
            kind,
        });
        MotionId(self.motions.len() as u32 - 1)
    }

    /// Extracts root motion from every clip (see [`super::root_motion`]).
    pub fn set_root_motion(&mut self, settings: RootMotionSettings) -> Result<(), AnimatorError> {
        let extractor = Extractor::new(&self.model.skeleton, settings)?;
        for c in &mut self.clips {
            let e0 = extractor.extract(&c.first_pose);
            let mut last = self.rest.clone();
            let d = c.duration;
            crate::soa::sample_soa(&c.soa, &mut SoaCursor::default(), d, &mut last);
            let e1 = extractor.extract(&last);
            let e0_inverse = e0.inverse();
            c.root = Some(ClipRoot {
                e0_inverse,
                loop_motion: e1.then(&e0_inverse),
            });
        }
        self.mask_roots = self
            .mask_weights
            .iter()
            .map(|m| m.weights()[settings.joint as usize])
            .collect();
        self.root_motion = Some(extractor);
        Ok(())
    }

    /// The root-motion settings, if set.
    #[must_use]
    pub fn root_motion(&self) -> Option<RootMotionSettings> {
        self.root_motion.as_ref().map(|e| e.settings)
    }

    /// One pass of clip `clip`'s root motion (`D(duration)`), if root motion is set.
    #[must_use]
    pub fn clip_loop_motion(&self, clip: usize) -> Option<RootMotion> {
        self.clips[clip].root.map(|r| r.loop_motion)
    }
}

fn check_members(
    rig: &Rig,
    name: &str,
    clips: impl Iterator<Item = usize>,
    count: usize,
) -> Result<(), AnimatorError> {
    if count == 0 || count > MAX_MEMBERS {
        return Err(AnimatorError::Blend(format!(
            "'{name}': {count} clips (1 to {MAX_MEMBERS})"
        )));
    }
    if rig.motions.iter().any(|m| m.name == name) {
        return Err(AnimatorError::Blend(format!(
            "a motion is already called '{name}'"
        )));
    }
    for c in clips {
        rig.clip(c)?;
        if rig.clips[c].duration <= 0.0 {
            return Err(AnimatorError::Blend(format!(
                "'{name}': clip {c} has zero duration and cannot be synced"
            )));
        }
    }
    Ok(())
}
