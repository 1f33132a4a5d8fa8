//! Hot paths allocate nothing: a counting global allocator around sampling, blending,
//! local-to-model, palettes (scalar and SoA paths), vertex skinning, morphing and a whole
//! crowd update. (One test in this binary, so no other test's allocations are counted.)
//! Single-threaded paths count the calling thread's allocations, the crowd (on a pool)
//! every thread's (`common/counting_alloc.rs`).

use marionette_core::blend::lerp_poses;
use marionette_core::crowd::{Crowd, TwoClipState};
use marionette_core::local_to_model::LocalToModelJob;
use marionette_core::model::DeformScratch;
use marionette_core::skin::skin_vertices;
use marionette_core::skin_simd::SkinningStreams;
use marionette_core::soa::{
    lerp_soa_poses, sample_soa, AffinePalette, SoaClip, SoaCursor, SoaLocalToModelJob, SoaTransform,
};
use marionette_core::{SamplingContext, SamplingJob};
#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{all, mine};

/// Runs `f` once to warm up (first calls may size scratch buffers), then asserts that ten
/// more runs allocate nothing on this thread.
fn count(what: &str, mut f: impl FnMut()) {
    f();
    let before = mine();
    for _ in 0..10 {
        f();
    }
    let n = mine() - before;
    assert_eq!(n, 0, "{what} allocated {n} times in 10 runs");
}

/// Like [`count`], counting every thread's allocations (for work spread over a pool).
fn count_all_threads(what: &str, mut f: impl FnMut()) {
    f();
    let before = all();
    for _ in 0..10 {
        f();
    }
    let n = all() - before;
    assert_eq!(n, 0, "{what} allocated {n} times in 10 runs");
}

#[test]
fn hot_paths_allocate_nothing() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let fox = marionette_gltf::load(dir.join("gltf/Fox.glb")).unwrap();
    let model = &fox.model;
    let mut buffers = model.pose_buffers();
    let mut ctx = SamplingContext::new(&model.clips[2]);
    let mut t = 0.0f32;
    count("sampling", || {
        t = (t + 1.0 / 60.0) % model.clips[2].duration;
        SamplingJob {
            clip: &model.clips[2],
            context: &mut ctx,
            time: t,
            local: &mut buffers.local,
            weights: &mut buffers.weights,
            weight_offsets: model.weight_offsets(),
        }
        .run()
        .unwrap();
    });
    let other = model.rest_local().to_vec();
    let mut blended = other.clone();
    count("two-pose blend", || {
        lerp_poses(&buffers.local, &other, 0.3, &mut blended).unwrap();
    });
    count("local-to-model", || {
        LocalToModelJob {
            skeleton: &model.skeleton,
            local: &blended,
            root: glam::Mat4::IDENTITY,
            output: &mut buffers.model,
        }
        .run()
        .unwrap();
    });
    count("skinning matrices", || {
        model.skins[0]
            .skinning_matrices(&buffers.model, &mut buffers.palettes[0])
            .unwrap();
    });
    let prim = &model.meshes[0].primitives[0];
    let mut pos = vec![glam::Vec3::ZERO; prim.positions.len()];
    let mut nrm = pos.clone();
    count("vertex skinning", || {
        skin_vertices(
            &buffers.palettes[0],
            prim.influences.as_ref().unwrap(),
            &prim.positions,
            prim.normals.as_deref(),
            &mut pos,
            Some(&mut nrm),
        )
        .unwrap();
    });

    // The SIMD path: SoA sampling (forward and seeking), blend, local-to-model, palette.
    let soa = SoaClip::from_clip(&model.clips[2], &model.skeleton).unwrap();
    let mut soa_pose = vec![SoaTransform::IDENTITY; soa.group_count()];
    let mut soa_other = soa_pose.clone();
    let mut soa_blended = soa_pose.clone();
    let mut cursor = SoaCursor::default();
    let mut seed = 1u32;
    count("SoA sampling", || {
        t = (t + 1.0 / 60.0) % soa.duration();
        sample_soa(&soa, &mut cursor, t, &mut soa_pose);
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        let seek = (seed >> 8) as f32 / (1u32 << 24) as f32 * soa.duration();
        sample_soa(&soa, &mut cursor, seek, &mut soa_other);
    });
    count("SoA blend", || {
        lerp_soa_poses(&soa_pose, &soa_other, 0.3, &mut soa_blended).unwrap();
    });
    count("SoA local-to-model", || {
        SoaLocalToModelJob {
            skeleton: &model.skeleton,
            local: &soa_blended,
            root: glam::Mat4::IDENTITY,
            output: &mut buffers.model,
        }
        .run()
        .unwrap();
    });
    let affine = AffinePalette::new(&model.skins[0]).unwrap();
    count("affine palette", || {
        affine
            .run(&buffers.model, &mut buffers.palettes[0])
            .unwrap();
    });

    // The Fox has no normals: its positions stand in, so the normal kernel runs too.
    let streams = SkinningStreams::new(prim.influences.as_ref().unwrap());
    count("fast vertex skinning", || {
        streams
            .skin(
                &buffers.palettes[0],
                &prim.positions,
                Some(prim.normals.as_deref().unwrap_or(&prim.positions)),
                &mut pos,
                Some(&mut nrm),
            )
            .unwrap();
    });

    let cube = marionette_gltf::load(dir.join("gltf/AnimatedMorphCube.glb")).unwrap();
    let cube_buffers = cube.model.pose_buffers();
    let mut scratch = DeformScratch::default();
    let mut out = Vec::new();
    count("morph + deform", || {
        cube.model
            .deform_primitive(0, 0, &cube_buffers, &mut scratch, &mut out, None)
            .unwrap();
    });

    // Marker sync groups advance without allocating.
    {
        use marionette_core::{MarkerSyncGroup, SyncMarkers};
        let a = SyncMarkers::new(1.0, &[("l", 0.1), ("r", 0.6)]).unwrap();
        let b = SyncMarkers::new(0.7, &[("l", 0.2), ("r", 0.5)]).unwrap();
        let mut group = MarkerSyncGroup::new(vec![a, b]).unwrap();
        count("marker sync advance", || {
            group.advance(1.0 / 60.0, &[0.3, 0.7]).unwrap();
        });
    }

    // An animator with three layers (base cross-fading Walk → Run with phase sync, an
    // upper-body override playing a 1D blend space, an additive layer), events and root
    // motion: 1,000 updates, the transition in flight throughout.
    {
        use marionette_core::animator::{
            Animator, LayerSpec, MotionId, Play, Rig, RootMotionSettings, SyncMode, Transition,
        };
        use marionette_core::blend::JointMask;
        use marionette_core::events::ClipEvent;
        use std::sync::Arc;
        let model = Arc::new(model.clone());
        let mut rig = Rig::new(model.clone()).unwrap();
        let hip = model.skeleton.find_by_name("b_Hip_01").unwrap();
        rig.set_root_motion(RootMotionSettings::new(hip)).unwrap();
        rig.set_events(
            1,
            vec![ClipEvent {
                name: "step".into(),
                time_secs: 0.1,
            }],
        )
        .unwrap();
        let space = rig
            .add_blend_space_1d("speed", &[(0.0, 1), (1.0, 2)])
            .unwrap();
        let rig = Arc::new(rig);
        let neck = model.skeleton.find_by_name("b_Neck_04").unwrap();
        let upper = JointMask::subtree(&model.skeleton, neck, 1.0, 0.0).unwrap();
        let mut a = Animator::new(
            rig,
            &[
                LayerSpec::base("base"),
                LayerSpec::masked("upper", 0.5, upper.clone()),
                LayerSpec::additive("additive", 0.3, Some(upper)),
            ],
        )
        .unwrap();
        a.play(0, MotionId(1), &Play::repeat(1.0)).unwrap();
        a.play(1, space, &Play::repeat(1.0)).unwrap();
        a.set_blend_parameter(1, 0.4).unwrap();
        a.play(2, MotionId(0), &Play::repeat(1.0)).unwrap();
        a.update(0.1);
        let fade = Transition::cross_fade(1e6).synced(SyncMode::Phase);
        a.transition(0, MotionId(2), &Play::repeat(1.0), &fade)
            .unwrap();
        a.update(1.0 / 60.0);
        let before = mine();
        let mut events = 0;
        for _ in 0..1000 {
            a.update(1.0 / 60.0);
            events += a.events().len();
        }
        let n = mine() - before;
        assert_eq!(n, 0, "1,000 animator updates allocated {n} times");
        assert!(events > 0 && a.layer_state(0).unwrap().transition.is_some());
    }

    // The crowd runs on a one-thread pool: on two threads rayon's work stealing itself
    // (crossbeam's epoch bookkeeping) allocates now and then, which is rayon's, not the
    // update's; one thread runs exactly the same per-character code.
    let crowd_model = std::sync::Arc::new(model.clone());
    let mut crowd_rig = marionette_core::animator::Rig::new(crowd_model).unwrap();
    let blend = crowd_rig
        .add_blend("walk+run", &[(1, 0.5), (2, 0.5)], true)
        .unwrap();
    let states: Vec<TwoClipState> = (0..200)
        .map(|i| TwoClipState {
            phase: (i as f32 * 0.618_034).fract(),
            weight: (i as f32 * 0.381_966).fract(),
        })
        .collect();
    let mut crowd = Crowd::two_clip(std::sync::Arc::new(crowd_rig), blend, &states).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| count_all_threads("crowd update", || crowd.update(1.0 / 60.0)));
}
