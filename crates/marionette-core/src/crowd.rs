//! Crowds: many characters playing a two-clip blend, updated in parallel.
//!
//! Per character and frame the whole pipeline runs fused, for cache locality: sample clip A,
//! sample clip B, blend (weight per character), local-to-model, skinning palette. The two
//! clips advance as one sync group: with blend weight `w` the cycle lasts
//! `(1 − w)·d_A + w·d_B` and each clip is sampled at `u·d`, so feet stay in phase.
//!
//! All per-character state lives in flat arrays (key cursors, phase, weight, palettes), one
//! scratch set per worker chunk is allocated up front, and [`Crowd::update`] allocates
//! nothing. Work is split across rayon's current pool (`ThreadPool::install` picks the
//! thread count).

use crate::blend::lerp_poses;
use crate::local_to_model::{local_to_model, JobError};
use crate::model::Model;
use crate::sampling::{sample_clip, SamplingContext, SamplingJob};
use crate::transform::Transform;
use glam::Mat4;
use rayon::prelude::*;

/// Per-chunk scratch: one character's intermediate poses.
struct Worker {
    local_a: Vec<Transform>,
    local_b: Vec<Transform>,
    blended: Vec<Transform>,
    model: Vec<Mat4>,
    weights: Vec<f32>,
}

/// A crowd of characters of one model, each blending the same two clips with its own
/// phase, blend weight and key cursors.
pub struct Crowd {
    clip_a: usize,
    clip_b: usize,
    skin: usize,
    characters: usize,
    tracks_a: usize,
    tracks_b: usize,
    palette_len: usize,
    chunk: usize,
    cursors_a: Vec<u32>,
    cursors_b: Vec<u32>,
    /// Normalized time `u ∈ [0, 1)` per character.
    phase: Vec<f32>,
    /// Weight of clip B per character, in `[0, 1]`.
    weight: Vec<f32>,
    /// Skinning palettes, `palette_len` matrices per character.
    palettes: Vec<Mat4>,
    workers: Vec<Worker>,
}

impl Crowd {
    /// Sets up `characters` characters with phases and weights spread deterministically.
    /// `chunks` is the number of work items per update (e.g. 4 × threads).
    pub fn new(
        model: &Model,
        clip_a: usize,
        clip_b: usize,
        skin: usize,
        characters: usize,
        chunks: usize,
    ) -> Result<Crowd, JobError> {
        let invalid = |reason: String| JobError::Invalid {
            what: "crowd",
            reason,
        };
        let (Some(a), Some(b)) = (model.clips.get(clip_a), model.clips.get(clip_b)) else {
            return Err(invalid(format!("clips {clip_a} and {clip_b} must exist")));
        };
        let skin_data = model
            .skins
            .get(skin)
            .ok_or_else(|| invalid(format!("skin {skin} does not exist")))?;
        let palette_len = skin_data.joints.len();
        let joint_count = model.skeleton.joint_count();
        if let Some(&j) = skin_data
            .joints
            .iter()
            .find(|&&j| j as usize >= joint_count)
        {
            return Err(invalid(format!(
                "skin {skin} names joint {j}, past the skeleton's {joint_count}"
            )));
        }
        if a.duration <= 0.0 || b.duration <= 0.0 {
            return Err(invalid("clips must have a positive duration".into()));
        }
        // Validate sampling once for each clip; the kernel then runs unchecked.
        let mut buffers = model.pose_buffers();
        for clip in [a, b] {
            SamplingJob {
                clip,
                context: &mut SamplingContext::new(clip),
                time: 0.0,
                local: &mut buffers.local,
                weights: &mut buffers.weights,
                weight_offsets: model.weight_offsets(),
            }
            .validate()?;
        }
        let n = model.skeleton.joint_count();
        let chunks = chunks.clamp(1, characters.max(1));
        let chunk = characters.div_ceil(chunks).max(1);
        let workers = (0..characters.div_ceil(chunk))
            .map(|_| Worker {
                local_a: model.rest_local().to_vec(),
                local_b: model.rest_local().to_vec(),
                blended: model.rest_local().to_vec(),
                model: vec![Mat4::IDENTITY; n],
                weights: model.rest_weights().to_vec(),
            })
            .collect();
        // Golden-ratio spread: phases and weights that differ per character.
        let phase = (0..characters)
            .map(|i| (i as f32 * 0.618_034).fract())
            .collect();
        let weight = (0..characters)
            .map(|i| (i as f32 * 0.381_966 + 0.25).fract())
            .collect();
        Ok(Crowd {
            clip_a,
            clip_b,
            skin,
            characters,
            tracks_a: a.track_count(),
            tracks_b: b.track_count(),
            palette_len,
            chunk,
            cursors_a: vec![0; characters * a.track_count()],
            cursors_b: vec![0; characters * b.track_count()],
            phase,
            weight,
            palettes: vec![Mat4::IDENTITY; characters * palette_len],
            workers,
        })
    }

    /// Number of characters.
    #[must_use]
    pub fn len(&self) -> usize {
        self.characters
    }

    /// True for a crowd of nobody.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.characters == 0
    }

    /// The skinning palette of character `i` after the last update.
    #[must_use]
    pub fn palette(&self, i: usize) -> &[Mat4] {
        &self.palettes[i * self.palette_len..(i + 1) * self.palette_len]
    }

    /// Normalized time and blend weight of character `i`.
    #[must_use]
    pub fn phase_and_weight(&self, i: usize) -> (f32, f32) {
        (self.phase[i], self.weight[i])
    }

    /// Sets character `i`'s phase (`[0, 1)`) and weight of clip B (`[0, 1]`).
    pub fn set_phase_and_weight(&mut self, i: usize, phase: f32, weight: f32) {
        self.phase[i] = phase.rem_euclid(1.0);
        self.weight[i] = weight.clamp(0.0, 1.0);
    }

    /// Advances every character by `dt_secs` and computes its palette. Allocates nothing.
    /// `model` must be the model the crowd was made for.
    pub fn update(&mut self, model: &Model, dt_secs: f32) {
        let (clip_a, clip_b) = (&model.clips[self.clip_a], &model.clips[self.clip_b]);
        let skin = &model.skins[self.skin];
        let (da, db) = (clip_a.duration, clip_b.duration);
        let c = self.chunk;
        self.workers
            .par_iter_mut()
            .zip(self.cursors_a.par_chunks_mut(c * self.tracks_a))
            .zip(self.cursors_b.par_chunks_mut(c * self.tracks_b))
            .zip(self.phase.par_chunks_mut(c))
            .zip(self.weight.par_chunks(c))
            .zip(self.palettes.par_chunks_mut(c * self.palette_len))
            .for_each(|(((((w, ca), cb), phase), weight), palettes)| {
                for (k, u) in phase.iter_mut().enumerate() {
                    let wb = weight[k];
                    let cycle = (1.0 - wb) * da + wb * db;
                    *u = (*u + dt_secs / cycle).rem_euclid(1.0);
                    sample_clip(
                        clip_a,
                        &mut ca[k * self.tracks_a..(k + 1) * self.tracks_a],
                        *u * da,
                        &mut w.local_a,
                        &mut w.weights,
                        model.weight_offsets(),
                    );
                    sample_clip(
                        clip_b,
                        &mut cb[k * self.tracks_b..(k + 1) * self.tracks_b],
                        *u * db,
                        &mut w.local_b,
                        &mut w.weights,
                        model.weight_offsets(),
                    );
                    // Sizes were checked in `new`; the weight is in [0, 1].
                    let _ = lerp_poses(&w.local_a, &w.local_b, wb, &mut w.blended);
                    local_to_model(
                        model.skeleton.parents(),
                        &w.blended,
                        Mat4::IDENTITY,
                        &mut w.model,
                    );
                    let out = &mut palettes[k * self.palette_len..(k + 1) * self.palette_len];
                    for ((o, &j), ibm) in out.iter_mut().zip(&skin.joints).zip(&skin.inverse_bind) {
                        *o = w.model[j as usize] * *ibm;
                    }
                }
            });
    }
}
