//! `marionette bench`'s `"compressed"` block: the compressed clip format sampled in place,
//! against the uncompressed runtime clip (`SoaClip`), one character and a crowd of distinct
//! clips.
//!
//! - `sample_forward_ns` / `sample_random_ns`: one clip, compressed with ACL's defaults in the
//!   asset's units, sampled in place by `CompressedSampler` (the shipped path: every joint
//!   into a caller-owned SoA pose, one cursor per playing instance), 1/60 s apart or at
//!   pseudo-random times; `reference_*_ns` the scalar `DecompressionJob` on the same clip;
//!   `uncompressed_*_ns` the `SoaClip` sampler on the same clip in the same run, for the
//!   ratios.
//! - `crowd`: characters each playing one of `--distinct-clips` different clips (variants of
//!   the clip shifted in time, so no two share keys), only sampling — the stage whose memory
//!   traffic the clip format decides — at 60 Hz, ms per frame, compressed clips (through
//!   `CompressedSampler`), `SoaClip`s and 16-bit `SoaClip`s side by side.

use marionette_core::compress::{
    compress, CompressedClip, CompressedCursor, CompressedSampler, CompressionSettings,
    DecompressionJob,
};
use marionette_core::soa::{sample_soa, SoaClip, SoaCursor, SoaTransform};
use marionette_core::{
    Clip, Interpolation, Model, RotationTrack, SamplingContext, SamplingJob, Transform, Vec3Track,
};
use rayon::prelude::*;
use serde::Serialize;
use std::hint::black_box;
use std::time::Instant;

#[derive(Serialize)]
pub struct CompressedBlock {
    /// Bytes of the compressed clip (the whole buffer).
    pub clip_bytes: usize,
    /// Bytes of the same clip as the uncompressed runtime clip (`SoaClip`).
    pub uncompressed_clip_bytes: usize,
    /// Largest error the compressor measured, cm (ACL's metric).
    pub max_error_cm: f32,
    /// Bytes of one playing instance's cursor (`CompressedCursor`), beside the 4 of a
    /// `SoaCursor`.
    pub cursor_bytes: usize,
    /// `CompressedSampler` (the shipped path), forward at 60 Hz and at random times.
    pub sample_forward_ns: f64,
    pub sample_random_ns: f64,
    /// `DecompressionJob` (the scalar reference), same clip and run.
    pub reference_forward_ns: f64,
    pub reference_random_ns: f64,
    /// The `SoaClip` sampler, forward and at random times, same clip and run.
    pub uncompressed_forward_ns: f64,
    pub uncompressed_random_ns: f64,
    /// Distinct clips the crowd plays.
    pub distinct_clips: usize,
    /// Their total bytes, compressed, as `SoaClip`s, and as `SoaClip`s with 16-bit keys
    /// where the error allows (`SoaClip::quantized`, the same settings).
    pub crowd_clip_bytes: usize,
    pub crowd_uncompressed_clip_bytes: usize,
    pub crowd_quantized_clip_bytes: usize,
    pub crowd: Vec<CompressedCrowdRow>,
}

#[derive(Serialize)]
pub struct CompressedCrowdRow {
    pub characters: usize,
    pub threads: usize,
    /// Sampling every character's clip, compressed (`CompressedSampler`), ms per frame.
    pub compressed_ms_per_frame: f64,
    /// The same with the clips as `SoaClip`s.
    pub uncompressed_ms_per_frame: f64,
    /// The same with the clips as 16-bit `SoaClip`s.
    pub quantized_ms_per_frame: f64,
}

/// Variant `k` of `n` of `clip`: the clip's pose at `t + k·duration/n` (wrapping), keyed at
/// the clip's frame rate (30 Hz without one) for every joint the clip animates.
fn shifted_variant(model: &Model, clip: &Clip, k: usize, n: usize) -> Result<Clip, String> {
    let rate = clip.frame_rate_hz.unwrap_or(30.0);
    let duration = clip.duration.max(1.0 / rate);
    let keys = (duration * rate).round().max(1.0) as usize + 1;
    let times: Vec<f32> = (0..keys).map(|i| (i as f32 / rate).min(duration)).collect();
    let shift = duration * k as f32 / n as f32;
    let mut ctx = SamplingContext::new(clip);
    let mut local = model.rest_local().to_vec();
    let mut weights = model.rest_weights().to_vec();
    let mut poses: Vec<Vec<Transform>> = Vec::with_capacity(keys);
    for &t in &times {
        let mut at = t + shift;
        if at > clip.duration {
            at -= clip.duration;
        }
        SamplingJob {
            clip,
            context: &mut ctx,
            time: at,
            local: &mut local,
            weights: &mut weights,
            weight_offsets: model.weight_offsets(),
        }
        .run()
        .map_err(|e| e.to_string())?;
        poses.push(local.clone());
    }
    let err = |e: marionette_core::ClipError| e.to_string();
    let track = |j: u32, f: &dyn Fn(&Transform) -> glam::Vec3| {
        Vec3Track::new(
            "variant",
            j,
            Interpolation::Linear,
            times.clone(),
            poses.iter().map(|p| f(&p[j as usize])).collect(),
            1,
        )
        .map_err(err)
    };
    let translations = clip
        .translations
        .iter()
        .map(|t| track(t.target, &|x| x.translation))
        .collect::<Result<_, _>>()?;
    let scales = clip
        .scales
        .iter()
        .map(|t| track(t.target, &|x| x.scale))
        .collect::<Result<_, _>>()?;
    let rotations = clip
        .rotations
        .iter()
        .map(|t| {
            RotationTrack::new_rotation(
                "variant",
                t.target,
                Interpolation::Linear,
                times.clone(),
                poses
                    .iter()
                    .map(|p| p[t.target as usize].rotation)
                    .collect(),
            )
            .map_err(err)
        })
        .collect::<Result<_, _>>()?;
    let mut v = Clip::new(
        format!("{} +{k}/{n}", clip.name),
        translations,
        rotations,
        scales,
        Vec::new(),
    );
    v.frame_rate_hz = Some(rate);
    Ok(v)
}

/// Per-character state of the crowds: clip, time, pose.
struct Character<P> {
    clip: usize,
    time: f32,
    pose: Vec<P>,
}

fn advance(time: &mut f32, duration: f32) {
    *time += 1.0 / 60.0;
    if *time > duration {
        *time -= duration;
    }
}

/// Median ms per frame of `frame` (after 3 warm-up frames).
fn median_ms(characters: usize, mut frame: impl FnMut()) -> f64 {
    for _ in 0..3 {
        frame();
    }
    let frames = (2_000_000 / characters.max(1)).clamp(5, 200);
    let mut times: Vec<f64> = (0..frames)
        .map(|_| {
            let start = Instant::now();
            frame();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// The `"compressed"` block for clip `clip` of `model`.
pub fn compressed_block(
    model: &Model,
    clip: usize,
    settings: &CompressionSettings,
    distinct_clips: usize,
    characters: &[usize],
    threads: &[usize],
    median_ns: &dyn Fn(&mut dyn FnMut()) -> f64,
) -> Result<CompressedBlock, String> {
    let skeleton = &model.skeleton;
    let a = &model.clips[clip];
    let (compressed, report) = compress(a, skeleton, settings).map_err(|e| e.to_string())?;
    let soa = SoaClip::from_clip(a, skeleton).map_err(|e| e.to_string())?;
    let mut local = model.rest_local().to_vec();
    let mut weights = model.rest_weights().to_vec();
    let offsets = model.weight_offsets();
    let duration = compressed.duration_secs();
    let sample = |c: &CompressedClip, t: f32, local: &mut [Transform], w: &mut [f32]| {
        DecompressionJob {
            clip: c,
            time: t,
            local,
            weights: w,
            weight_offsets: offsets,
        }
        .run()
        .expect("sizes from the model");
    };
    let mut t = 0.0f32;
    let reference_forward_ns = median_ns(&mut || {
        advance(&mut t, duration);
        sample(&compressed, black_box(t), &mut local, &mut weights);
    });
    let random = |seed: &mut u32| {
        *seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (*seed >> 8) as f32 / (1u32 << 24) as f32 * duration
    };
    let mut seed = 0x9E37_79B9u32;
    let reference_random_ns = median_ns(&mut || {
        let t = random(&mut seed);
        sample(&compressed, black_box(t), &mut local, &mut weights);
    });
    let sampler =
        CompressedSampler::new(&compressed, model.rest_local()).map_err(|e| e.to_string())?;
    let mut soa_pose = vec![SoaTransform::IDENTITY; soa.group_count()];
    let mut ccursor = sampler.cursor();
    let cursor_bytes = ccursor.size_bytes();
    let mut t = 0.0f32;
    let sample_forward_ns = median_ns(&mut || {
        advance(&mut t, duration);
        sampler.sample(&mut ccursor, black_box(t), &mut soa_pose);
    });
    let sample_random_ns = median_ns(&mut || {
        let t = random(&mut seed);
        sampler.sample(&mut ccursor, black_box(t), &mut soa_pose);
    });
    let mut cursor = SoaCursor::default();
    let mut t = 0.0f32;
    let uncompressed_forward_ns = median_ns(&mut || {
        advance(&mut t, a.duration);
        sample_soa(&soa, &mut cursor, black_box(t), &mut soa_pose);
    });
    let uncompressed_random_ns = median_ns(&mut || {
        let t = random(&mut seed);
        sample_soa(&soa, &mut cursor, black_box(t), &mut soa_pose);
    });

    // The distinct clips, compressed and laid out (in parallel: compression is offline work).
    let n = distinct_clips.max(1);
    let variants: Vec<(CompressedClip, SoaClip, SoaClip)> = (0..n)
        .into_par_iter()
        .map(|k| {
            let v = shifted_variant(model, a, k, n)?;
            let (c, _) = compress(&v, skeleton, settings).map_err(|e| e.to_string())?;
            let s = SoaClip::from_clip(&v, skeleton).map_err(|e| e.to_string())?;
            let (q, _) = s.quantized(skeleton, settings).map_err(|e| e.to_string())?;
            Ok((c, s, q))
        })
        .collect::<Result<_, String>>()?;
    let mut crowd = Vec::new();
    for &threads in threads {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        for &count in characters {
            let start = |i: usize| ((i as f32 * 0.618_034).fract()) * duration;
            let samplers: Vec<CompressedSampler> = variants
                .iter()
                .map(|v| CompressedSampler::new(&v.0, model.rest_local()))
                .collect::<Result<_, _>>()
                .map_err(|e| e.to_string())?;
            let mut packed: Vec<(Character<SoaTransform>, CompressedCursor)> = (0..count)
                .map(|i| {
                    let s = &samplers[i % n];
                    (
                        Character {
                            clip: i % n,
                            time: start(i),
                            pose: vec![SoaTransform::IDENTITY; s.group_count()],
                        },
                        s.cursor(),
                    )
                })
                .collect();
            let compressed_ms = pool.install(|| {
                median_ms(count, || {
                    packed.par_iter_mut().for_each(|(c, cursor)| {
                        let s = &samplers[c.clip];
                        advance(&mut c.time, s.clip().duration_secs());
                        s.sample(cursor, c.time, &mut c.pose);
                    });
                })
            });
            drop(packed);
            let groups = soa.group_count();
            let soa_crowd = |clips: &[&SoaClip]| {
                let mut laid: Vec<(Character<SoaTransform>, SoaCursor)> = (0..count)
                    .map(|i| {
                        (
                            Character {
                                clip: i % n,
                                time: start(i),
                                pose: vec![SoaTransform::IDENTITY; groups],
                            },
                            SoaCursor::default(),
                        )
                    })
                    .collect();
                pool.install(|| {
                    median_ms(count, || {
                        laid.par_iter_mut().for_each(|(c, cursor)| {
                            let clip = clips[c.clip];
                            advance(&mut c.time, clip.duration());
                            sample_soa(clip, cursor, c.time, &mut c.pose);
                        });
                    })
                })
            };
            let plain: Vec<&SoaClip> = variants.iter().map(|v| &v.1).collect();
            let quantized: Vec<&SoaClip> = variants.iter().map(|v| &v.2).collect();
            let uncompressed_ms = soa_crowd(&plain);
            let quantized_ms = soa_crowd(&quantized);
            crowd.push(CompressedCrowdRow {
                characters: count,
                threads,
                compressed_ms_per_frame: compressed_ms,
                uncompressed_ms_per_frame: uncompressed_ms,
                quantized_ms_per_frame: quantized_ms,
            });
        }
    }
    Ok(CompressedBlock {
        clip_bytes: compressed.size_bytes(),
        uncompressed_clip_bytes: soa.size_bytes(),
        max_error_cm: report.error.max_cm,
        cursor_bytes,
        sample_forward_ns,
        sample_random_ns,
        reference_forward_ns,
        reference_random_ns,
        uncompressed_forward_ns,
        uncompressed_random_ns,
        distinct_clips: n,
        crowd_clip_bytes: variants.iter().map(|v| v.0.size_bytes()).sum(),
        crowd_uncompressed_clip_bytes: variants.iter().map(|v| v.1.size_bytes()).sum(),
        crowd_quantized_clip_bytes: variants.iter().map(|v| v.2.size_bytes()).sum(),
        crowd,
    })
}
