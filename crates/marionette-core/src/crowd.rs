//! Crowds: many characters playing a two-clip blend, updated in parallel.
//!
//! Per character and frame the whole pipeline runs fused, for cache locality: sample clip A,
//! sample clip B, blend (weight per character), local-to-model, skinning palette. The two
//! clips advance as one sync group: with blend weight `w` the cycle lasts
//! `(1 − w)·d_A + w·d_B` and each clip is sampled at `u·d`, so feet stay in phase.
//!
//! The clips are laid out once as [`SoaClip`]s and every stage runs on SoA poses (four joints
//! per SIMD instruction; see [`crate::soa`]). All per-character state lives in flat arrays
//! (one 4-byte cursor per clip, phase, weight, palettes), one
//! scratch set per worker chunk is allocated up front, and [`Crowd::update`] allocates
//! nothing. Work is split across rayon's current pool (`ThreadPool::install` picks the
//! thread count).

use crate::local_to_model::JobError;
use crate::model::Model;
use crate::soa::simd::{store_fence, stream_copy};
use crate::soa::{
    affine_palette_kernel, inverse_binds_are_affine, lerp_soa_kernel, sample_soa,
    soa_local_to_model, SoaClip, SoaCursor, SoaTransform,
};
use glam::Mat4;
use rayon::prelude::*;

/// Per-chunk scratch: one character's intermediate poses.
struct Worker {
    pose_a: Vec<SoaTransform>,
    pose_b: Vec<SoaTransform>,
    blended: Vec<SoaTransform>,
    model: Vec<Mat4>,
    palette: Vec<Mat4>,
}

/// A crowd of characters of one model, each blending the same two clips with its own
/// phase, blend weight and key cursors.
///
/// Per character it keeps 16 bytes of state (two 4-byte [`SoaCursor`]s, phase, weight)
/// besides its palette; the clips are [`SoaClip`]s shared by all.
pub struct Crowd {
    clip_a: SoaClip,
    clip_b: SoaClip,
    skin: usize,
    characters: usize,
    palette_len: usize,
    chunk: usize,
    /// 4×4 palette products where some inverse bind matrix is not affine.
    general_palette: bool,
    cursors_a: Vec<SoaCursor>,
    cursors_b: Vec<SoaCursor>,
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
        // The runtime format of both clips (the kernels then need no further checks).
        let soa =
            |clip| SoaClip::from_clip(clip, &model.skeleton).map_err(|e| invalid(e.to_string()));
        let (clip_a_soa, clip_b_soa) = (soa(a)?, soa(b)?);
        let n = model.skeleton.joint_count();
        let groups = clip_a_soa.group_count();
        let chunks = chunks.clamp(1, characters.max(1));
        let chunk = characters.div_ceil(chunks).max(1);
        let workers = (0..characters.div_ceil(chunk))
            .map(|_| Worker {
                pose_a: vec![SoaTransform::IDENTITY; groups],
                pose_b: vec![SoaTransform::IDENTITY; groups],
                blended: vec![SoaTransform::IDENTITY; groups],
                model: vec![Mat4::IDENTITY; n],
                palette: vec![Mat4::IDENTITY; palette_len],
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
            clip_a: clip_a_soa,
            clip_b: clip_b_soa,
            skin,
            characters,
            palette_len,
            chunk,
            general_palette: !inverse_binds_are_affine(skin_data),
            cursors_a: vec![SoaCursor::default(); characters],
            cursors_b: vec![SoaCursor::default(); characters],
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
        let (clip_a, clip_b) = (&self.clip_a, &self.clip_b);
        let skin = &model.skins[self.skin];
        let (da, db) = (clip_a.duration(), clip_b.duration());
        let (c, palette_len, general) = (self.chunk, self.palette_len, self.general_palette);
        let parents = model.skeleton.parents();
        self.workers
            .par_iter_mut()
            .zip(self.cursors_a.par_chunks_mut(c))
            .zip(self.cursors_b.par_chunks_mut(c))
            .zip(self.phase.par_chunks_mut(c))
            .zip(self.weight.par_chunks(c))
            .zip(self.palettes.par_chunks_mut(c * palette_len))
            .for_each(|(((((w, ca), cb), phase), weight), palettes)| {
                let characters = phase.iter_mut().zip(weight).zip(ca).zip(cb);
                for (k, (((u, &wb), ca), cb)) in characters.enumerate() {
                    let cycle = (1.0 - wb) * da + wb * db;
                    *u = (*u + dt_secs / cycle).rem_euclid(1.0);
                    sample_soa(clip_a, ca, *u * da, &mut w.pose_a);
                    sample_soa(clip_b, cb, *u * db, &mut w.pose_b);
                    // The weight is in [0, 1] (set_phase_and_weight clamps).
                    lerp_soa_kernel(&w.pose_a, &w.pose_b, wb, &mut w.blended);
                    soa_local_to_model(parents, &w.blended, Mat4::IDENTITY, &mut w.model);
                    let out = &mut palettes[k * palette_len..(k + 1) * palette_len];
                    if general {
                        for ((o, &j), ibm) in
                            out.iter_mut().zip(&skin.joints).zip(&skin.inverse_bind)
                        {
                            *o = w.model[j as usize] * *ibm;
                        }
                    } else {
                        affine_palette_kernel(
                            &skin.joints,
                            &skin.inverse_bind,
                            &w.model,
                            &mut w.palette,
                        );
                        stream_copy(out, &w.palette);
                    }
                }
                store_fence();
            });
    }
}
