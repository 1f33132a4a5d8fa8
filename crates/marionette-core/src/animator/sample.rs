//! Morph-weight sampling beside the SoA poses. Weight tracks are few and narrow, so each
//! sample finds its key by binary search (no per-character cursor state).

use crate::clip::Clip;
use crate::sampling::sample_wide;

/// Samples `clip`'s morph-weight tracks at clip-local `t` into `out` (laid out by
/// `offsets`); slots the clip does not animate keep their values. The clip's targets were
/// checked against the model when it was built.
pub(crate) fn sample_weights(clip: &Clip, t: f32, offsets: &[u32], out: &mut [f32]) {
    for track in &clip.weights {
        let Some(&offset) = offsets.get(track.target as usize) else {
            continue;
        };
        let offset = offset as usize;
        if let Some(out) = out.get_mut(offset..offset + track.width) {
            // A stale cursor only costs a binary search.
            let mut cursor = 0u32;
            sample_wide(track, t, &mut cursor, out);
        }
    }
}
