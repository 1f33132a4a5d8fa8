//! Sampling a compressed clip in place allocates nothing, forward, backward and at random
//! times, with and without morph weights (a counting allocator; one test in this binary);
//! compressed clips and containers are `Send + Sync`, shared by every character.

use marionette_core::compress::{
    compress, CompressedAsset, CompressedClip, CompressedCursor, CompressedSampler,
    DecompressionJob,
};
use marionette_core::soa::SoaTransform;
#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::mine;

fn shared<T: Send + Sync>() {}

#[test]
fn compressed_sampling_allocates_nothing() {
    shared::<CompressedClip>();
    shared::<CompressedAsset>();
    shared::<CompressedSampler>();
    shared::<CompressedCursor>();
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/gltf");
    for (file, clip) in [("Fox.glb", 2), ("AnimatedMorphCube.glb", 0)] {
        let asset = marionette_gltf::load(dir.join(file)).unwrap();
        let model = &asset.model;
        let settings = Default::default();
        let (c, _) = compress(&model.clips[clip], &model.skeleton, &settings).unwrap();
        let mut local = model.rest_local().to_vec();
        let mut weights = model.rest_weights().to_vec();
        let d = c.duration_secs();
        let mut seed = 7u32;
        let times: [&dyn Fn(usize) -> f32; 3] = [
            &|i| (i as f32 / 60.0) % d,
            &|i| d - (i as f32 / 60.0) % d,
            &|_| 0.0,
        ];
        for (k, time) in times.iter().enumerate() {
            let mut run = |i: usize| {
                let t = if k == 2 {
                    seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (seed >> 8) as f32 / (1u32 << 24) as f32 * d
                } else {
                    time(i)
                };
                DecompressionJob {
                    clip: &c,
                    time: t,
                    local: &mut local,
                    weights: &mut weights,
                    weight_offsets: model.weight_offsets(),
                }
                .run()
                .unwrap();
            };
            run(0);
            let before = mine();
            for i in 1..200 {
                run(i);
            }
            let n = mine() - before;
            assert_eq!(
                n, 0,
                "{file}: sampling ({k}) allocated {n} times in 199 calls"
            );
        }
        // The shipped SoA path: one cursor per instance, made once.
        let sampler = CompressedSampler::new(&c, model.rest_local()).unwrap();
        let mut cursor = sampler.cursor();
        let mut pose = vec![SoaTransform::IDENTITY; sampler.group_count()];
        let mut seed = 11u32;
        sampler.sample(&mut cursor, 0.0, &mut pose);
        let before = mine();
        for i in 1..600 {
            let t = match i % 3 {
                0 => (i as f32 / 60.0) % d,
                1 => d - (i as f32 / 60.0) % d,
                _ => {
                    seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (seed >> 8) as f32 / (1u32 << 24) as f32 * d
                }
            };
            sampler.sample(&mut cursor, t, &mut pose);
            sampler.sample_weights(t, &mut weights, model.weight_offsets());
        }
        let n = mine() - before;
        assert_eq!(
            n, 0,
            "{file}: the SoA sampler allocated {n} times in 599 calls"
        );
        assert!(!c.weight_tracks().is_empty() || file == "Fox.glb");
    }
}
