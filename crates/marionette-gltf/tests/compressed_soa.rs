//! The SoA sampler of compressed clips (`CompressedSampler`, the shipped path) against the
//! scalar reference (`DecompressionJob`) on every clip of the bundled glTF assets, compressed
//! with ACL's defaults: forward at 60 Hz over two loops, backward, at random times, on every
//! grid sample and half-way between, each through one cursor kept across the calls.
//!
//! Tolerance: 2e-6 per quaternion component (both unit length; the two paths take the same
//! keys, fraction and slerp arithmetic, and differ only where the reference returns a key
//! without renormalizing it) and 1e-6 relative per translation and scale component.

use marionette_core::compress::{compress, CompressedClip, CompressedSampler, DecompressionJob};
use marionette_core::soa::{from_soa, group_count, SoaTransform};
use marionette_core::{Model, Transform};

fn assets() -> Vec<(&'static str, Model)> {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/gltf");
    [
        "Fox.glb",
        "CesiumMan.glb",
        "RobotExpressive.glb",
        "InterpolationTest.glb",
        "RiggedSimple.glb",
        "BoxAnimated.glb",
        "AnimatedMorphCube.glb",
        "RecursiveSkeletons.glb",
    ]
    .into_iter()
    .map(|f| (f, marionette_gltf::load(dir.join(f)).unwrap().model))
    .collect()
}

/// The reference's pose and morph weights at `time`.
fn reference(model: &Model, clip: &CompressedClip, time: f32) -> (Vec<Transform>, Vec<f32>) {
    let mut pose = model.rest_local().to_vec();
    let mut weights = model.rest_weights().to_vec();
    DecompressionJob {
        clip,
        time,
        local: &mut pose,
        weights: &mut weights,
        weight_offsets: model.weight_offsets(),
    }
    .run()
    .unwrap();
    (pose, weights)
}

fn close(a: &Transform, b: &Transform) -> bool {
    let q = a
        .rotation
        .to_array()
        .iter()
        .zip(b.rotation.to_array())
        .all(|(x, y)| (x - y).abs() <= 2e-6);
    let v = |x: glam::Vec3, y: glam::Vec3| {
        (x - y).abs().max_element()
            <= 1e-6 * x.abs().max_element().max(y.abs().max_element()).max(1.0)
    };
    q && v(a.translation, b.translation) && v(a.scale, b.scale)
}

#[test]
fn soa_sampler_matches_the_scalar_reference_on_every_gltf_clip() {
    let mut checked = 0usize;
    for (file, model) in assets() {
        let joints = model.skeleton.joint_count();
        for (ci, raw) in model.clips.iter().enumerate() {
            let (clip, _) = compress(raw, &model.skeleton, &Default::default()).unwrap();
            let sampler = CompressedSampler::new(&clip, model.rest_local()).unwrap();
            let d = clip.duration_secs();
            let n = clip.sample_count() as usize;
            let rate = clip.sample_rate_hz();
            let mut seed = 99u32;
            let mut times: Vec<(&str, Vec<f32>)> = vec![
                (
                    "forward",
                    (0..(2.0 * d * 60.0) as usize + 2)
                        .map(|i| (i as f32 / 60.0) % d.max(1e-6))
                        .collect(),
                ),
                (
                    "backward",
                    (0..(d * 60.0) as usize + 2)
                        .map(|i| d - i as f32 / 60.0)
                        .collect(),
                ),
                ("grid", (0..2 * n).map(|i| i as f32 * 0.5 / rate).collect()),
            ];
            times.push((
                "random",
                (0..300)
                    .map(|_| {
                        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        (seed >> 8) as f32 / (1u32 << 24) as f32 * (d + 0.2) - 0.1
                    })
                    .collect(),
            ));
            for (how, ts) in times {
                let mut cursor = sampler.cursor();
                let mut soa = vec![SoaTransform::IDENTITY; group_count(joints)];
                let mut got = vec![Transform::IDENTITY; joints];
                let mut weights = model.rest_weights().to_vec();
                for &t in &ts {
                    sampler.sample(&mut cursor, t, &mut soa);
                    sampler.sample_weights(t, &mut weights, model.weight_offsets());
                    from_soa(&soa, &mut got);
                    let (want, want_weights) = reference(&model, &clip, t);
                    assert_eq!(weights, want_weights, "{file} clip {ci} t = {t}: weights");
                    for j in 0..joints {
                        assert!(
                            close(&got[j], &want[j]),
                            "{file} clip {ci} ({how}) t = {t}: joint {j}: {:?} vs reference {:?}",
                            got[j],
                            want[j]
                        );
                    }
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 5_000, "{checked} samples");
}

#[test]
fn one_cursor_follows_any_order_of_times_and_clips_of_other_samplers_reset_it() {
    let (_, model) = assets().into_iter().next().unwrap();
    let clips: Vec<CompressedClip> = model
        .clips
        .iter()
        .map(|c| compress(c, &model.skeleton, &Default::default()).unwrap().0)
        .collect();
    let a = CompressedSampler::new(&clips[0], model.rest_local()).unwrap();
    let b = CompressedSampler::new(&clips[2], model.rest_local()).unwrap();
    let joints = model.skeleton.joint_count();
    let mut cursor = a.cursor();
    let mut soa = vec![SoaTransform::IDENTITY; a.group_count()];
    let mut got = vec![Transform::IDENTITY; joints];
    for (k, t) in [0.3f32, 0.31, 2.0, 0.0, 1.1, 1.09, 5.0, -1.0]
        .into_iter()
        .enumerate()
    {
        let (s, c) = if k % 3 == 2 {
            (&b, &clips[2])
        } else {
            (&a, &clips[0])
        };
        s.sample(&mut cursor, t, &mut soa);
        from_soa(&soa, &mut got);
        let (want, _) = reference(&model, c, t);
        assert!((0..joints).all(|j| close(&got[j], &want[j])), "t = {t}");
    }
}

#[test]
fn a_short_rest_pose_is_refused() {
    let (_, model) = assets().into_iter().next().unwrap();
    let (clip, _) = compress(&model.clips[0], &model.skeleton, &Default::default()).unwrap();
    let err = CompressedSampler::new(&clip, &model.rest_local()[..3]).unwrap_err();
    assert!(err.to_string().contains("rest pose"), "{err}");
}

/// A container's clips decoded to regular clips (`CompressedAsset::to_model`, what the CLI
/// plays) sample as the compressed clips at any time, between grid samples included —
/// keyed tracks keep the source's keys and interpolation (CUBICSPLINE with its tangents).
#[test]
fn decoded_container_clips_sample_as_the_compressed_clips() {
    use marionette_core::compress::{CompressedAsset, TrackFormat};
    use marionette_core::{SamplingContext, SamplingJob};
    let mut keyed_cubic = 0;
    for (file, model) in assets()
        .into_iter()
        .filter(|(f, _)| ["InterpolationTest.glb", "Fox.glb", "AnimatedMorphCube.glb"].contains(f))
    {
        let (asset, _) =
            CompressedAsset::compress_model(&model, None, &Default::default(), "glTF").unwrap();
        let decoded = asset.to_model().unwrap();
        for (ci, (entry, raw)) in asset.clips.iter().zip(&decoded.clips).enumerate() {
            let c = &entry.clip;
            keyed_cubic += c
                .tracks()
                .iter()
                .filter(|t| t.format == TrackFormat::Keyed && t.cubic)
                .count();
            let mut ctx = SamplingContext::new(raw);
            let n = 7 * c.sample_count() as usize;
            for i in 0..=n {
                let t = c.duration_secs() * i as f32 / n as f32;
                let mut got = decoded.rest_local().to_vec();
                let mut weights = decoded.rest_weights().to_vec();
                SamplingJob {
                    clip: raw,
                    context: &mut ctx,
                    time: t,
                    local: &mut got,
                    weights: &mut weights,
                    weight_offsets: decoded.weight_offsets(),
                }
                .run()
                .unwrap();
                let (want, want_weights) = reference(&model, c, t);
                for j in 0..got.len() {
                    assert!(
                        close(&got[j], &want[j]),
                        "{file} clip {ci} t = {t}: joint {j}: {:?} vs {:?}",
                        got[j],
                        want[j]
                    );
                }
                for (a, b) in weights.iter().zip(&want_weights) {
                    assert!((a - b).abs() <= 1e-6, "{file} clip {ci} t = {t}: weights");
                }
            }
        }
    }
    assert!(keyed_cubic > 0, "no keyed CUBICSPLINE track was exercised");
}
