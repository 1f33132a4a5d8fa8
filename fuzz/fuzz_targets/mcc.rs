#![no_main]
//! `.mcc` containers and bare `MRNC` clip buffers from hostile bytes. The first byte picks
//! the mode; the length and checksum fields are made to agree with the bytes in modes 1
//! and 2 so that the structural checks run, not only the checksum. Whatever reads must
//! then sample at any time without panicking (the sampler checks nothing per call).
use libfuzzer_sys::fuzz_target;
use marionette_core::compress::{
    CompressedAsset, CompressedClip, CompressedSampler, DecompressionJob,
};

/// FNV-1a 32, as both formats checksum bytes `16..`.
fn fnv(bytes: &[u8]) -> u32 {
    let mut h: u32 = 0x811C_9DC5;
    for &b in bytes {
        h ^= b as u32;
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

fn fix_header(bytes: &mut [u8]) {
    if bytes.len() >= 16 {
        let n = bytes.len() as u32;
        bytes[8..12].copy_from_slice(&n.to_le_bytes());
        let sum = fnv(&bytes[16..]);
        bytes[12..16].copy_from_slice(&sum.to_le_bytes());
    }
}

fn sample_everywhere(clip: &CompressedClip) {
    let joints = clip.joint_count() as usize;
    let mut local = vec![marionette_core::Transform::default(); joints];
    let slots = clip
        .weight_tracks()
        .iter()
        .map(|w| w.slot as usize + 1)
        .max()
        .unwrap_or(0);
    // Every slot laid out one after another, wide enough for any track naming it (the
    // caller's buffer: kept small here, a game sizes it from its model).
    let width = clip.weight_tracks().iter().map(|w| w.width).max().unwrap_or(0);
    if slots as u64 * u64::from(width) > 1 << 20 {
        return;
    }
    let offsets: Vec<u32> = (0..slots as u32).map(|s| s * width).collect();
    let mut weights = vec![0.0f32; slots * width as usize];
    let d = clip.duration_secs();
    for t in [-1.0, 0.0, d * 0.37, d * 0.5, d, d + 1.0, 1e9] {
        let _ = DecompressionJob {
            clip,
            time: t,
            local: &mut local,
            weights: &mut weights,
            weight_offsets: &offsets,
        }
        .run();
    }
    // The SoA sampler (the shipped path) through one cursor: forward, back, across segments.
    let rest = vec![marionette_core::Transform::default(); joints];
    if let Ok(sampler) = CompressedSampler::new(clip, &rest) {
        let mut cursor = sampler.cursor();
        let mut pose = vec![marionette_core::soa::SoaTransform::IDENTITY; sampler.group_count()];
        for t in [-1.0, 0.0, d * 0.37, d * 0.36, d * 0.5, d, d * 0.01, d + 1.0, 1e9] {
            sampler.sample(&mut cursor, t, &mut pose);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut bytes = rest.to_vec();
    match mode % 3 {
        0 => {}
        1 => fix_header(&mut bytes),
        _ => {
            fix_header(&mut bytes);
            if let Ok(clip) = CompressedClip::from_bytes(bytes) {
                sample_everywhere(&clip);
            }
            return;
        }
    }
    if let Ok(asset) = CompressedAsset::from_bytes(&bytes) {
        for c in &asset.clips {
            sample_everywhere(&c.clip);
        }
        let _ = asset.to_model();
    }
});
