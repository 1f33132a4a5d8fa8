//! `marionette bench`: the runtime's stages timed on the user's own asset.
//!
//! Every stage is timed on the SIMD runtime path (`ns_per_character`: the clip laid out as a
//! `SoaClip`, SoA sampling, blending and local-to-model, affine palette products,
//! `SkinningStreams` vertex skinning) and on the scalar reference path
//! (`scalar_ns_per_character`: `SamplingJob` on the source clip, `lerp_poses`,
//! `local_to_model`, `Skin::skinning_matrices`, `skin_vertices`).
//!
//! Stage definitions (per character, one thread):
//! - `sample_forward`: one clip sampled with its time advanced 1/60 s per call, looping;
//! - `sample_random`: sampled at a time from a fixed pseudo-random sequence per call;
//! - `blend2`: two local poses blended (weight 0.3);
//! - `local_to_model`, `skinning_matrices` (first skin), `skin_vertices` (positions and
//!   normals of the first skinned mesh instance, every primitive);
//! - crowd: each character with its own cursors, phase and blend weight runs sample ×2,
//!   blend, local-to-model and palette; milliseconds per frame for the whole crowd.
//!
//! Each figure is the median over repeated batches, after a warm-up.

use crate::load::load;
use crate::sample::resolve_clip;
use clap::Args;
use glam::{Mat4, Vec3};
use marionette_core::animator::{
    Animator, LayerSpec, MotionId, Outputs, Play, Rig, SyncMode, Transition,
};
use marionette_core::blend::lerp_poses;
use marionette_core::compress::CompressionSettings;
use marionette_core::crowd::{Crowd, TwoClipState};
use marionette_core::local_to_model::local_to_model;
use marionette_core::skin::skin_vertices;
use marionette_core::skin_simd::SkinningStreams;
use marionette_core::soa::{
    lerp_soa_poses, sample_soa, soa_local_to_model, AffinePalette, SoaClip, SoaCursor, SoaTransform,
};
use marionette_core::JointMask;
use marionette_core::{SamplingContext, SamplingJob};
use serde::Serialize;
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct BenchArgs {
    pub file: PathBuf,
    /// Clip to sample (name or index; default the first).
    #[arg(long)]
    pub clip: Option<String>,
    /// Second clip of the blend and crowd (default: the next clip, or the same one).
    #[arg(long = "blend-with")]
    pub blend_with: Option<String>,
    /// Crowd sizes to time (repeatable).
    #[arg(long = "characters", default_values_t = [1000usize, 10000])]
    pub characters: Vec<usize>,
    /// Thread counts to time the crowd with (repeatable).
    #[arg(long = "threads", default_values_t = [1usize, 2])]
    pub threads: Vec<usize>,
    /// Distinct clips (time-shifted variants of the clip) the compressed-clip crowd plays.
    #[arg(long = "distinct-clips", default_value_t = 100)]
    pub distinct_clips: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Stages {
    sample_forward: f64,
    sample_random: f64,
    blend2: f64,
    local_to_model: f64,
    skinning_matrices: f64,
    skin_vertices: f64,
}

#[derive(Serialize)]
struct QuantizedRow {
    clip_bytes: usize,
    channels_16bit: usize,
    channels: usize,
    max_error_cm: f32,
    sample_forward_ns: f64,
}

#[derive(Serialize)]
struct CrowdRow {
    characters: usize,
    threads: usize,
    ms_per_frame: f64,
}

/// The animator as a game drives it: two layers, a phase-synced cross-fade in flight on the
/// base layer, an upper-body masked additive layer.
#[derive(Serialize)]
struct AnimatorBlock {
    /// One animator's update (advance, sample ×3, blends, local-to-model, palette), 1 thread.
    ns_per_character: f64,
    crowd: Vec<CrowdRow>,
}

#[derive(Serialize)]
struct Report {
    file: String,
    clip: String,
    blend_with: String,
    joints: usize,
    skin_joints: usize,
    vertices: usize,
    ns_per_character: Stages,
    scalar_ns_per_character: Stages,
    /// Bytes of the runtime clip (`SoaClip`) and its per-sample key bytes.
    clip_bytes: usize,
    bytes_per_sample: usize,
    /// The same clip with 16-bit keys where ACL's error metric allows (compression defaults).
    quantized: QuantizedRow,
    crowd: Vec<CrowdRow>,
    animator: AnimatorBlock,
    /// Characters each running a 4-state machine with a 2D blend space, a transition in
    /// flight (see [`state_machine_crowd`]).
    state_machine_crowd: Vec<CrowdRow>,
    /// The clip compressed (ACL's defaults, the asset's units) and sampled in place, and a
    /// crowd playing distinct compressed clips (see [`crate::bench_compressed`]).
    compressed: crate::bench_compressed::CompressedBlock,
    /// IK jobs per call on the blended pose (null without `LeftUpLeg`/`LeftLeg`/`LeftFoot`
    /// and `Head` joints).
    ik: Option<IkBlock>,
}

/// IK per call, on the blended pose's model matrices, a new target per call from a fixed
/// pseudo-random table (ozz's peer benchmark's: x, z in [−0.5, 0.5), y in [0, 1)).
#[derive(Serialize)]
struct IkBlock {
    /// Two-bone on the left leg (pole +Z, soften 0.97, weight 1).
    two_bone_ns: f64,
    /// Aim on the head (forward +X, up +Y, pole +Y).
    aim_ns: f64,
    /// FABRIK on the four joints from the left hip to the first joint below the ankle
    /// (16 iterations, tolerance 1e-4), starting each call from the same pose.
    fabrik4_ns: f64,
}

/// The `"ik"` block: `None` where the skeleton lacks the joints.
fn ik_block(
    model: &marionette_core::Model,
    model_mats: &[Mat4],
    local: &[marionette_core::Transform],
) -> Option<IkBlock> {
    use marionette_core::ik::{
        mid_axis_from_pose, AimAxes, AimGoal, AimIk, ChainIk, ChainSettings, TwoBoneGoal,
        TwoBoneIk, TwoBoneSettings,
    };
    let skeleton = &model.skeleton;
    let find = |n: &str| skeleton.find_by_name(n);
    let (hip, knee, ankle, head) = (
        find("LeftUpLeg")?,
        find("LeftLeg")?,
        find("LeftFoot")?,
        find("Head")?,
    );
    let mut rest = model.pose_buffers();
    rest.local.copy_from_slice(model.rest_local());
    model.finish_pose(&mut rest).ok()?;
    let r = |j: u32| &rest.model[j as usize];
    let mid_axis = mid_axis_from_pose(r(hip), r(knee), r(ankle), Vec3::Z)?;
    let leg = TwoBoneIk::new(
        skeleton,
        hip,
        knee,
        ankle,
        TwoBoneSettings {
            mid_axis,
            soften: 0.97,
        },
    )
    .ok()?;
    let aim = AimIk::new(skeleton, head, AimAxes::default()).ok()?;
    let mut seed = 12345u32;
    let mut rnd = || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 * (1.0 / 16_777_216.0)
    };
    let targets: Vec<Vec3> = (0..4096)
        .map(|_| Vec3::new(rnd() - 0.5, rnd(), rnd() - 0.5))
        .collect();
    let mut k = 0usize;
    let mut next = || {
        k += 1;
        targets[k & 4095]
    };
    let two_bone_ns = median_ns(|| {
        black_box(leg.solve(black_box(model_mats), &TwoBoneGoal::new(next(), Vec3::Z)));
    });
    let aim_ns = median_ns(|| {
        black_box(aim.solve(black_box(model_mats), &AimGoal::new(next(), Vec3::Y)));
    });
    let toe =
        (0..skeleton.joint_count() as u32).find(|&j| skeleton.parents()[j as usize] == ankle)?;
    let chain = ChainIk::new(
        skeleton,
        &[hip, knee, ankle, toe],
        &[],
        ChainSettings::default(),
    )
    .ok()?;
    let mut pose = local.to_vec();
    let fabrik4_ns = median_ns(|| {
        black_box(chain.solve(model_mats, &mut pose, next(), 1.0));
        for j in [hip, knee, ankle] {
            pose[j as usize].rotation = local[j as usize].rotation;
        }
    });
    Some(IkBlock {
        two_bone_ns,
        aim_ns,
        fabrik4_ns,
    })
}

/// Most characters a crowd may be timed with (memory grows with it).
const MAX_CHARACTERS: usize = 100_000;

/// Golden-ratio spread of phases and weights: characters that differ, deterministically.
fn spread(i: usize) -> TwoClipState {
    TwoClipState {
        phase: (i as f32 * 0.618_034).fract(),
        weight: (i as f32 * 0.381_966 + 0.25).fract(),
    }
}

/// Median milliseconds per `crowd.update` at 60 Hz on `pool`.
fn time_crowd(crowd: &mut Crowd, pool: &rayon::ThreadPool) -> f64 {
    pool.install(|| {
        for _ in 0..3 {
            crowd.update(1.0 / 60.0);
        }
        let frames = (2_000_000 / crowd.len().max(1)).clamp(5, 200);
        let mut times: Vec<f64> = (0..frames)
            .map(|_| {
                let start = Instant::now();
                crowd.update(1.0 / 60.0);
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        times[times.len() / 2]
    })
}

/// The upper body: the subtree of the first joint named like a spine (else the root's
/// first child with children).
fn upper_body(model: &marionette_core::Model) -> Result<JointMask, String> {
    let names = model.skeleton.names();
    let spine = names
        .iter()
        .position(|n| n.to_ascii_lowercase().contains("spine"))
        .unwrap_or(names.len().min(2).saturating_sub(1));
    JointMask::subtree(&model.skeleton, spine as u32, 1.0, 0.0).map_err(|e| e.to_string())
}

/// Sets up character `i` of the animator benchmark: base layer cross-fading from `a` to
/// `b` (phase-synced, half-way through a 1,000 s fade), additive layer playing `a`.
fn animator_character(
    i: usize,
    x: &mut Animator,
    a: MotionId,
    b: MotionId,
) -> Result<(), marionette_core::AnimatorError> {
    let s = spread(i);
    let play = Play {
        start_ratio: f64::from(s.phase),
        ..Play::repeat(1.0)
    };
    x.play(0, a, &play)?;
    x.play(1, a, &play)?;
    let fade = Transition::cross_fade(1000.0).synced(SyncMode::Phase);
    x.transition(0, b, &Play::repeat(1.0), &fade)?;
    // Half-way: both clips carry weight.
    x.update(500.0 + f64::from(s.weight));
    Ok(())
}

/// Samples `clip` at `time` into `local` (sizes come from the model, so this cannot fail
/// except on a non-finite time, which the callers never pass).
fn sample_into(
    model: &marionette_core::Model,
    clip: &marionette_core::Clip,
    context: &mut SamplingContext,
    time: f32,
    local: &mut [marionette_core::Transform],
    weights: &mut [f32],
) -> Result<(), String> {
    SamplingJob {
        clip,
        context,
        time,
        local,
        weights,
        weight_offsets: model.weight_offsets(),
    }
    .run()
    .map_err(|e| e.to_string())
}

/// Clip times for `sample_forward`: advanced 1/60 s per call, looping.
fn forward_times(duration: f32) -> impl FnMut() -> f32 {
    let mut t = 0.0f32;
    move || {
        t += 1.0 / 60.0;
        if t > duration {
            t -= duration;
        }
        t
    }
}

/// Clip times for `sample_random`: a fixed pseudo-random sequence in `[0, duration)`.
fn random_times(duration: f32) -> impl FnMut() -> f32 {
    let mut seed = 0x9E37_79B9u32;
    move || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 / (1u32 << 24) as f32 * duration
    }
}

/// Median nanoseconds per call of `f`: warm-up, then 21 batches of about 2 ms each.
fn median_ns(mut f: impl FnMut()) -> f64 {
    let warm = Instant::now();
    let mut calls = 0u64;
    while warm.elapsed() < Duration::from_millis(100) {
        f();
        calls += 1;
    }
    let per_batch = ((calls as f64 / 50.0).ceil() as u64).max(1);
    let mut samples: Vec<f64> = (0..21)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..per_batch {
                f();
            }
            start.elapsed().as_nanos() as f64 / per_batch as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

pub fn run(args: &BenchArgs) -> Result<(), String> {
    let asset = load(&args.file)?;
    let model = &asset.model;
    if model.clips.is_empty() {
        return Err("the file has no animations".into());
    }
    let clip_a = match &args.clip {
        Some(name) => resolve_clip(&asset, name)?,
        None => 0,
    };
    let clip_b = match &args.blend_with {
        Some(name) => resolve_clip(&asset, name)?,
        None => (clip_a + 1) % model.clips.len(),
    };
    if let Some(&t) = args.threads.iter().find(|&&t| t == 0) {
        return Err(format!("--threads {t}: need at least one thread"));
    }
    if let Some(&n) = args.characters.iter().find(|&&n| n > MAX_CHARACTERS) {
        return Err(format!(
            "--characters {n}: at most {MAX_CHARACTERS} (each character keeps its own state)"
        ));
    }
    let a = &model.clips[clip_a];
    let b = &model.clips[clip_b];
    let joints = model.skeleton.joint_count();
    let mut buffers = model.pose_buffers();

    let mut ctx = SamplingContext::new(a);
    let mut next = forward_times(a.duration);
    let sample_forward = median_ns(|| {
        sample_into(
            model,
            a,
            &mut ctx,
            next(),
            &mut buffers.local,
            &mut buffers.weights,
        )
        .expect("validated sizes");
    });
    let mut next = random_times(a.duration);
    let sample_random = median_ns(|| {
        sample_into(
            model,
            a,
            &mut ctx,
            next(),
            &mut buffers.local,
            &mut buffers.weights,
        )
        .expect("validated sizes");
    });
    let pose_a = buffers.local.clone();
    let mut pose_b = model.rest_local().to_vec();
    let mut ctx_b = SamplingContext::new(b);
    sample_into(
        model,
        b,
        &mut ctx_b,
        b.duration * 0.5,
        &mut pose_b,
        &mut buffers.weights,
    )?;
    let mut blended = pose_a.clone();
    let blend2 = median_ns(|| {
        lerp_poses(black_box(&pose_a), &pose_b, 0.3, &mut blended).expect("sizes");
    });
    let mut model_mats = vec![Mat4::IDENTITY; joints];
    let l2m = median_ns(|| {
        local_to_model(
            model.skeleton.parents(),
            black_box(&blended),
            Mat4::IDENTITY,
            &mut model_mats,
        );
    });
    let (mut skinning_matrices, mut skin_ns, mut skin_joints, mut vertices) = (0.0, 0.0, 0, 0);
    let mut fast_skin_ns = 0.0;
    if let Some(skin) = model.skins.first() {
        skin_joints = skin.joints.len();
        let mut palette = vec![Mat4::IDENTITY; skin_joints];
        skinning_matrices = median_ns(|| {
            skin.skinning_matrices(black_box(&model_mats), &mut palette)
                .expect("sizes");
        });
        if let Some(inst) = model.instances.iter().find(|i| i.skin == Some(0)) {
            let prims: Vec<_> = model.meshes[inst.mesh]
                .primitives
                .iter()
                .filter(|p| p.influences.is_some())
                .collect();
            vertices = prims.iter().map(|p| p.positions.len()).sum();
            let normals: Vec<Vec<Vec3>> = prims
                .iter()
                .map(|p| {
                    p.normals
                        .clone()
                        .unwrap_or_else(|| vec![Vec3::Y; p.positions.len()])
                })
                .collect();
            let mut outs: Vec<(Vec<Vec3>, Vec<Vec3>)> = prims
                .iter()
                .map(|p| {
                    (
                        vec![Vec3::ZERO; p.positions.len()],
                        vec![Vec3::ZERO; p.positions.len()],
                    )
                })
                .collect();
            skin_ns = median_ns(|| {
                for ((p, n), (op, on)) in prims.iter().zip(&normals).zip(outs.iter_mut()) {
                    let inf = p.influences.as_ref().expect("filtered");
                    skin_vertices(&palette, inf, &p.positions, Some(n), op, Some(on))
                        .expect("sizes");
                }
                black_box(&outs);
            });
            // The SIMD path: influences prepared once as 8-vertex streams.
            let streams: Vec<SkinningStreams> = prims
                .iter()
                .map(|p| SkinningStreams::new(p.influences.as_ref().expect("filtered")))
                .collect();
            fast_skin_ns = median_ns(|| {
                for (((p, n), (op, on)), st) in prims
                    .iter()
                    .zip(&normals)
                    .zip(outs.iter_mut())
                    .zip(&streams)
                {
                    st.skin(&palette, &p.positions, Some(n), op, Some(on))
                        .expect("sizes");
                }
                black_box(&outs);
            });
        }
    }
    // The SIMD runtime path on the same clips and poses.
    let soa_of = |clip| SoaClip::from_clip(clip, &model.skeleton).map_err(|e| e.to_string());
    let (soa_a, soa_b) = (soa_of(a)?, soa_of(b)?);
    let groups = soa_a.group_count();
    let mut pose = vec![SoaTransform::IDENTITY; groups];
    let mut cursor = SoaCursor::default();
    let mut next = forward_times(a.duration);
    let soa_forward = median_ns(|| sample_soa(&soa_a, &mut cursor, black_box(next()), &mut pose));
    let mut next = random_times(a.duration);
    let soa_random = median_ns(|| sample_soa(&soa_a, &mut cursor, next(), &mut pose));
    // ACL's defaults, in the asset's units as `marionette compress` assumes them.
    let settings = CompressionSettings {
        units_per_cm: crate::compress::asset_units_per_cm(&asset),
        ..CompressionSettings::default()
    };
    let (soa_q, q_report) = soa_a
        .quantized(&model.skeleton, &settings)
        .map_err(|e| e.to_string())?;
    let mut next = forward_times(a.duration);
    let q_forward = median_ns(|| sample_soa(&soa_q, &mut cursor, black_box(next()), &mut pose));
    let mut soa_pose_b = pose.clone();
    sample_soa(
        &soa_b,
        &mut SoaCursor::default(),
        b.duration * 0.5,
        &mut soa_pose_b,
    );
    let mut soa_blended = pose.clone();
    let soa_blend2 = median_ns(|| {
        lerp_soa_poses(black_box(&pose), &soa_pose_b, 0.3, &mut soa_blended).expect("sizes");
    });
    let soa_l2m = median_ns(|| {
        soa_local_to_model(
            model.skeleton.parents(),
            black_box(&soa_blended),
            Mat4::IDENTITY,
            &mut model_mats,
        );
    });
    let mut soa_palette_ns = 0.0;
    if let Some(skin) = model.skins.first() {
        let mut palette = vec![Mat4::IDENTITY; skin.joints.len()];
        let affine = AffinePalette::new(skin);
        soa_palette_ns = median_ns(|| {
            match &affine {
                Ok(job) => job.run(black_box(&model_mats), &mut palette),
                Err(_) => skin.skinning_matrices(black_box(&model_mats), &mut palette),
            }
            .expect("sizes");
        });
    }
    let mut crowd_rows = Vec::new();
    let mut animator_rows = Vec::new();
    let mut animator_ns = 0.0;
    if !model.skins.is_empty() {
        let mut rig = Rig::new(model.clone()).map_err(|e| e.to_string())?;
        let blend = rig
            .add_blend("crowd blend", &[(clip_a, 0.5), (clip_b, 0.5)], true)
            .map_err(|e| e.to_string())?;
        let rig = Arc::new(rig);
        let (ma, mb) = (MotionId(clip_a as u32), MotionId(clip_b as u32));
        let layers = [
            LayerSpec::base("base"),
            LayerSpec::additive("upper additive", 0.5, Some(upper_body(model)?)),
        ];
        let mut one = Crowd::new(rig.clone(), &layers, Outputs::PALETTES, 1, |i, x| {
            animator_character(i, x, ma, mb)
        })
        .map_err(|e| e.to_string())?;
        let single = one.animator_mut(0);
        animator_ns = median_ns(|| single.update(black_box(1.0 / 60.0)));
        for &threads in &args.threads {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| e.to_string())?;
            for &characters in &args.characters {
                let states: Vec<TwoClipState> = (0..characters).map(spread).collect();
                let mut crowd =
                    Crowd::two_clip(rig.clone(), blend, &states).map_err(|e| e.to_string())?;
                crowd_rows.push(CrowdRow {
                    characters,
                    threads,
                    ms_per_frame: time_crowd(&mut crowd, &pool),
                });
                drop(crowd);
                let mut crowd = Crowd::new(
                    rig.clone(),
                    &layers,
                    Outputs::PALETTES,
                    characters,
                    |i, x| animator_character(i, x, ma, mb),
                )
                .map_err(|e| e.to_string())?;
                animator_rows.push(CrowdRow {
                    characters,
                    threads,
                    ms_per_frame: time_crowd(&mut crowd, &pool),
                });
            }
        }
    }
    let state_machine_rows = state_machine_crowd(model, clip_a, clip_b, args)?;
    // The blended pose's model matrices, as the IK jobs would see them.
    local_to_model(
        model.skeleton.parents(),
        &blended,
        Mat4::IDENTITY,
        &mut model_mats,
    );
    let ik = ik_block(model, &model_mats, &blended);
    if args.distinct_clips == 0 || args.distinct_clips > 10_000 {
        return Err(format!(
            "--distinct-clips {}: between 1 and 10000",
            args.distinct_clips
        ));
    }
    let compressed = crate::bench_compressed::compressed_block(
        model,
        clip_a,
        &settings,
        args.distinct_clips,
        &args.characters,
        &args.threads,
        &|f: &mut dyn FnMut()| median_ns(f),
    )?;
    let report = Report {
        file: args.file.display().to_string(),
        clip: a.name.clone(),
        blend_with: b.name.clone(),
        joints,
        skin_joints,
        vertices,
        ns_per_character: Stages {
            sample_forward: soa_forward,
            sample_random: soa_random,
            blend2: soa_blend2,
            local_to_model: soa_l2m,
            skinning_matrices: soa_palette_ns,
            skin_vertices: fast_skin_ns,
        },
        scalar_ns_per_character: Stages {
            sample_forward,
            sample_random,
            blend2,
            local_to_model: l2m,
            skinning_matrices,
            skin_vertices: skin_ns,
        },
        clip_bytes: soa_a.size_bytes(),
        bytes_per_sample: soa_a.bytes_per_sample(),
        quantized: QuantizedRow {
            clip_bytes: q_report.bytes,
            channels_16bit: q_report.quantized,
            channels: q_report.channels,
            max_error_cm: q_report.max_error_cm,
            sample_forward_ns: q_forward,
        },
        crowd: crowd_rows,
        animator: AnimatorBlock {
            ns_per_character: animator_ns,
            crowd: animator_rows,
        },
        state_machine_crowd: state_machine_rows,
        compressed,
        ik,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    let (s, r) = (&report.ns_per_character, &report.scalar_ns_per_character);
    println!(
        "{} — clip '{}' blended with '{}': {} joints, {} skin joints, {} skinned vertices",
        report.file, report.clip, report.blend_with, joints, skin_joints, vertices
    );
    let q = &report.quantized;
    println!(
        "  runtime clip: {} bytes, {} bytes per sample; 16-bit keys on {}/{} channels: {} bytes, \
         max error {:.4} cm, forward sampling {:.0} ns",
        report.clip_bytes,
        report.bytes_per_sample,
        q.channels_16bit,
        q.channels,
        q.clip_bytes,
        q.max_error_cm,
        q.sample_forward_ns
    );
    let per = |ns: f64, n: usize| {
        if n > 0 {
            format!("{:8.2} ns each", ns / n as f64)
        } else {
            String::new()
        }
    };
    let rows = [
        (
            "sample, forward 60 Hz",
            s.sample_forward,
            r.sample_forward,
            joints,
        ),
        (
            "sample, random seek",
            s.sample_random,
            r.sample_random,
            joints,
        ),
        ("blend 2 poses", s.blend2, r.blend2, joints),
        ("local-to-model", s.local_to_model, r.local_to_model, joints),
        (
            "skinning matrices",
            s.skinning_matrices,
            r.skinning_matrices,
            skin_joints,
        ),
        (
            "skin vertices (p + n)",
            s.skin_vertices,
            r.skin_vertices,
            vertices,
        ),
    ];
    println!(
        "  {:<22} {:>10}     {:<17} {:>10}",
        "stage", "SIMD", "", "scalar"
    );
    for (label, ns, scalar, n) in rows {
        println!(
            "  {label:<22} {ns:>10.0} ns  {}  {scalar:>10.0} ns",
            per(ns, n)
        );
    }
    for r in &report.crowd {
        println!(
            "  crowd of {:>6}, {} thread(s): {:8.3} ms/frame",
            r.characters, r.threads, r.ms_per_frame
        );
    }
    println!(
        "  animator (2 layers, synced fade in flight, masked additive): {:.0} ns per update",
        report.animator.ns_per_character
    );
    for r in &report.animator.crowd {
        println!(
            "  animator crowd of {:>6}, {} thread(s): {:8.3} ms/frame",
            r.characters, r.threads, r.ms_per_frame
        );
    }
    for r in &report.state_machine_crowd {
        println!(
            "  state-machine crowd of {:>6}, {} thread(s): {:8.3} ms/frame",
            r.characters, r.threads, r.ms_per_frame
        );
    }
    let c = &report.compressed;
    println!(
        "  compressed clip: {} bytes ({} as SoaClip), max error {:.4} cm; sampled in place (cursor {} B): \
         forward {:.0} ns, random {:.0} ns (scalar reference {:.0} / {:.0} ns; SoaClip {:.0} / {:.0} ns)",
        c.clip_bytes,
        c.uncompressed_clip_bytes,
        c.max_error_cm,
        c.cursor_bytes,
        c.sample_forward_ns,
        c.sample_random_ns,
        c.reference_forward_ns,
        c.reference_random_ns,
        c.uncompressed_forward_ns,
        c.uncompressed_random_ns
    );
    for r in &c.crowd {
        println!(
            "  crowd of {:>6} on {} distinct clips ({} B compressed, {} B as SoaClips, {} B 16-bit), \
             {} thread(s): compressed {:8.3} ms/frame, SoaClip {:8.3}, 16-bit SoaClip {:8.3} (sampling only)",
            r.characters,
            c.distinct_clips,
            c.crowd_clip_bytes,
            c.crowd_uncompressed_clip_bytes,
            c.crowd_quantized_clip_bytes,
            r.threads,
            r.compressed_ms_per_frame,
            r.uncompressed_ms_per_frame,
            r.quantized_ms_per_frame
        );
    }
    if let Some(ik) = &report.ik {
        println!(
            "  IK per call: two-bone {:.0} ns, aim {:.0} ns, FABRIK 4 joints {:.0} ns",
            ik.two_bone_ns, ik.aim_ns, ik.fabrik4_ns
        );
    }
    Ok(())
}

/// `"state_machine_crowd"`: per `--characters` × `--threads`, median milliseconds per frame
/// (60 Hz) of characters each running a graph of 4 states — `Move` (a freeform 2D blend
/// space over clips `a` and `b`, driven by two floats set every frame), `A`, `B`, `Hold` —
/// with an `A → Move` transition in flight (phase-synced, half-way through a 1,000 s fade),
/// the graph choosing transitions and driving the space on every update; the loop asks for
/// the next characters' state while one updates ([`Animator::prefetch`],
/// [`Animator::prefetch_motions`], `GraphInstance::prefetch`). Models without skins give
/// no rows.
fn state_machine_crowd(
    model: &Arc<marionette_core::Model>,
    clip_a: usize,
    clip_b: usize,
    args: &BenchArgs,
) -> Result<Vec<CrowdRow>, String> {
    use marionette_core::graph::{crowd_graph, GraphInstance};
    use rayon::prelude::*;
    if model.skins.is_empty() {
        return Ok(Vec::new());
    }
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let mut rig = Rig::new(model.clone()).map_err(|e| err(&e))?;
    let graph = crowd_graph(&mut rig, clip_a, clip_b).map_err(|e| err(&e))?;
    let rig = Arc::new(rig);
    let (x, y, go) = (graph.x, graph.y, graph.go);
    let def = Arc::new(graph.def);
    let layers = [LayerSpec::base("base")];
    let character = |i: usize| -> Result<(Animator, GraphInstance), String> {
        let mut a =
            Animator::with_outputs(rig.clone(), &layers, Outputs::PALETTES).map_err(|e| err(&e))?;
        let mut g = GraphInstance::new(def.clone(), &mut a).map_err(|e| err(&e))?;
        let s = spread(i);
        g.fire(go).map_err(|e| err(&e))?;
        g.set_float(x, s.weight).map_err(|e| err(&e))?;
        g.set_float(y, s.phase).map_err(|e| err(&e))?;
        // Half-way through the fade into the 2D space.
        g.update(&mut a, 500.0 + f64::from(s.phase));
        Ok((a, g))
    };
    let frame = |chars: &mut [(Animator, GraphInstance)], k: usize| {
        chars.par_chunks_mut(64).for_each(|chunk| {
            for i in 0..chunk.len() {
                // The next characters' state is fetched while this one updates.
                if let Some((a, g)) = chunk.get(i + 2) {
                    a.prefetch();
                    g.prefetch();
                }
                if let Some((a, _)) = chunk.get(i + 1) {
                    a.prefetch_motions();
                }
                let (a, g) = &mut chunk[i];
                // The game moves the stick a little each frame (x stays below 2: the fade
                // into the space stays in flight).
                let wobble = ((k + i) % 16) as f32 / 16.0;
                let _ = g.set_float(x, wobble);
                g.update(a, 1.0 / 60.0);
            }
        });
    };
    let mut rows = Vec::new();
    for &threads in &args.threads {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| err(&e))?;
        for &characters in &args.characters {
            let mut chars = pool.install(|| {
                (0..characters)
                    .into_par_iter()
                    .map(character)
                    .collect::<Result<Vec<_>, String>>()
            })?;
            let ms = pool.install(|| {
                for k in 0..3 {
                    frame(&mut chars, k);
                }
                let frames = (2_000_000 / characters.max(1)).clamp(5, 200);
                let mut times: Vec<f64> = (0..frames)
                    .map(|k| {
                        let start = Instant::now();
                        frame(&mut chars, k);
                        start.elapsed().as_secs_f64() * 1e3
                    })
                    .collect();
                times.sort_by(f64::total_cmp);
                times[times.len() / 2]
            });
            rows.push(CrowdRow {
                characters,
                threads,
                ms_per_frame: ms,
            });
        }
    }
    Ok(rows)
}
