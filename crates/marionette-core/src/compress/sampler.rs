//! Sampling a compressed clip in place, four joints per instruction: the shipped path.
//!
//! [`CompressedSampler`] is built once per clip and skeleton (the rest pose with the clip's
//! constant tracks applied, and where each animated track lands in an SoA pose) and shared
//! by every character that plays the clip; it borrows the clip's buffer and copies none of
//! its keys. Each playing instance keeps a [`CompressedCursor`]: the parsed headers of the
//! current segment and, per animated channel of each group of four joints, the two decoded
//! keys around the last sampled time (as ozz's sampling context does). A sample then
//! interpolates those keys with the SoA kernels of [`crate::soa`]; keys are decoded only
//! where the time has passed one (forward playback decodes one new key per track as it
//! passes it, and reuses the other), a segment's headers only when the time enters it.
//!
//! [`DecompressionJob`](super::DecompressionJob) is the scalar reference: the tests hold this
//! sampler to it within 1e-6 (the same decoded keys, fraction and slerp arithmetic; rotations
//! may differ in the last bits where the reference returns a key without normalizing it).

use super::{
    decode_key, sample_keyed, CompressedClip, SegKeys, Segment, TrackDesc, TrackFormat, TrackKind,
    RAW_BITS, STEP_SNAP,
};
use crate::local_to_model::{check_len, JobError};
use crate::soa::{
    group_count, nlerp4, polynomial_slerp4, to_soa, trigonometric_slerp4, SlerpCoefficients,
    SoaQuat, SoaTransform, SoaVec3, LANES, NLERP_COS, POLY_COS,
};
use crate::transform::Transform;
use glam::{BVec4A, Quat, Vec3, Vec4};

/// Marks "no key decoded yet" in a cursor.
const NO_KEY: u32 = u32::MAX;

/// How one rotation channel interpolates between its two cached keys (as `slerp_shortest`
/// decides lane by lane: nlerp under ~3.6°, Eberly's polynomial up to 90°, else trigonometry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Path {
    Nlerp,
    Polynomial,
    Trigonometric,
}

/// One channel (rotation, translation or scale) of one group with animated lanes.
#[derive(Clone, Copy, Debug)]
struct ChannelSlot {
    group: u32,
    /// 0 rotation, 1 translation, 2 scale.
    channel: u8,
    /// All-ones on lanes a segmented track drives (the others keep the constant pose).
    animated: BVec4A,
    /// All-ones on STEP lanes (they hold a key until the next one).
    step: BVec4A,
    /// Per lane: the segmented track driving it (index in `CompressedSampler::tracks`), or
    /// [`NO_KEY`].
    lanes: [u32; 4],
}

/// One lane's mask.
const LANE: [BVec4A; 4] = [
    BVec4A::from_array([true, false, false, false]),
    BVec4A::from_array([false, true, false, false]),
    BVec4A::from_array([false, false, true, false]),
    BVec4A::from_array([false, false, false, true]),
];

/// A segmented track.
#[derive(Clone, Copy, Debug)]
struct SlotTrack {
    /// Index in the clip's track table.
    track: u32,
}

/// A keyed track (the source's own keys): written lane by lane after the SoA channels.
#[derive(Clone, Copy, Debug)]
struct KeyedTrack {
    track: u32,
    group: u32,
    lane: u8,
}

/// A compressed clip prepared for SoA sampling on one skeleton: the constant pose and the
/// layout of its animated tracks. Holds no keys (it borrows the clip); `Send + Sync`.
#[derive(Clone, Debug)]
pub struct CompressedSampler<'a> {
    clip: &'a CompressedClip,
    /// The rest pose with the clip's constant tracks applied (and identity padding lanes).
    constant: Vec<SoaTransform>,
    slots: Vec<ChannelSlot>,
    /// Segmented tracks, in the track table's order (the order of a segment's headers).
    tracks: Vec<SlotTrack>,
    keyed: Vec<KeyedTrack>,
}

/// The two decoded keys of one slot's lanes and where they sit on the segment's grid.
#[derive(Clone, Copy, Debug)]
struct Window {
    /// Earlier and later key per component (x, y, z, w), four lanes each.
    a: [Vec4; 4],
    b: [Vec4; 4],
    /// Segment-local grid position of the earlier key, and 1 / (the later one's − it).
    p0: Vec4,
    inv_span: Vec4,
}

impl Window {
    const EMPTY: Window = Window {
        a: [Vec4::ZERO; 4],
        b: [Vec4::ZERO; 4],
        p0: Vec4::ZERO,
        inv_span: Vec4::ZERO,
    };
}

/// Per segmented track: its header in the current segment, the decoding it implies, and
/// the earlier key's index.
#[derive(Clone, Copy, Debug)]
struct TrackState {
    keys: SegKeys,
    fast: FastKeys,
    k0: u32,
}

/// A segment's quantized keys of one track, with the reference decoder's constants
/// computed once per segment: a component decodes as `min + extent × (r_min + r_extent ×
/// (q × inv + half))` — the reference's operations in its order (`half` is 0.5 for a 0-bit
/// component, whose `q` is 0), so that the dropped rotation component, rebuilt from the
/// others where it may be small and ill-conditioned, comes out with the same bits.
#[derive(Clone, Copy, Debug)]
struct FastKeys {
    inv: Vec4,
    half: Vec4,
    r_min: Vec4,
    r_extent: Vec4,
    /// First key's bit position in the data block; bits per key.
    bit0: u32,
    per_key: u32,
    /// Bit offsets of components 1 and 2 in a key, and each component's mask.
    shift: [u32; 2],
    mask: [u32; 3],
    /// Raw `f32` keys or keys too wide for one 64-bit read: the reference decoder.
    slow: bool,
}

impl FastKeys {
    const EMPTY: FastKeys = FastKeys {
        inv: Vec4::ZERO,
        half: Vec4::ZERO,
        r_min: Vec4::ZERO,
        r_extent: Vec4::ONE,
        bit0: 0,
        per_key: 0,
        shift: [0; 2],
        mask: [0; 3],
        slow: true,
    };

    fn new(keys: &SegKeys) -> FastKeys {
        let cb = keys.comp_bits;
        let per_key = cb.iter().map(|&b| b as u32).sum::<u32>();
        if keys.bits == RAW_BITS || per_key > 57 {
            return FastKeys::EMPTY;
        }
        let (mut inv, mut half, mut r_min, mut r_extent) =
            ([0.0f32; 4], [0.0; 4], [0.0; 4], [1.0; 4]);
        for c in 0..3 {
            let b = cb[c] as u32;
            if b == 0 {
                half[c] = 0.5;
            } else {
                inv[c] = 1.0 / ((1u32 << b) - 1) as f32;
            }
            if let Some(r) = keys.range {
                r_min[c] = r[c] as f32 / 255.0;
                r_extent[c] = r[3 + c] as f32 / 255.0;
            }
        }
        FastKeys {
            inv: Vec4::from_array(inv),
            half: Vec4::from_array(half),
            r_min: Vec4::from_array(r_min),
            r_extent: Vec4::from_array(r_extent),
            bit0: (keys.keys_at * 8) as u32,
            per_key,
            shift: [cb[0] as u32, cb[0] as u32 + cb[1] as u32],
            mask: cb.map(|b| if b == 0 { 0 } else { (1u32 << b) - 1 }),
            slow: false,
        }
    }
}

/// Up to 8 bytes at `at`, little-endian, zeros past the end.
#[inline(always)]
fn read_u64(data: &[u8], at: usize) -> u64 {
    match data.get(at..at + 8) {
        Some(b) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        None => {
            let mut b = [0u8; 8];
            let tail = data.get(at..).unwrap_or(&[]);
            b[..tail.len().min(8)].copy_from_slice(&tail[..tail.len().min(8)]);
            u64::from_le_bytes(b)
        }
    }
}

/// Key `k` of a track in the current segment (rotations as a unit quaternion's x, y, z,
/// w): the reference [`decode_key`]'s value within a few ulps, without its divisions.
#[inline(always)]
fn fast_key(desc: &TrackDesc, state: &TrackState, data: &[u8], k: u32) -> Vec4 {
    let f = &state.fast;
    if f.slow {
        return decode_key(desc, &state.keys, data, k);
    }
    let bit = f.bit0 as usize + (k * f.per_key) as usize;
    let word = read_u64(data, bit >> 3) >> (bit & 7);
    let q = [
        (word as u32) & f.mask[0],
        ((word >> f.shift[0]) as u32) & f.mask[1],
        ((word >> f.shift[1]) as u32) & f.mask[2],
    ];
    let x = Vec4::new(q[0] as f32, q[1] as f32, q[2] as f32, 0.0) * f.inv + f.half;
    // Without a sub-range `r_min + 1 × x` is `x` exactly.
    let x = f.r_min + f.r_extent * x;
    let min = Vec4::from_array(desc.min);
    let ext = Vec3::from(desc.extent).extend(0.0);
    let v = min + ext * x;
    let v = if desc.basis != Quat::IDENTITY {
        (desc.basis * v.truncate()).extend(0.0)
    } else {
        v
    };
    if desc.kind != TrackKind::Rotation {
        return v.truncate().extend(0.0);
    }
    // The reference's expression, term by term.
    let r = 1.0 - v.x * v.x - v.y * v.y - v.z * v.z;
    let (v, w) = if r > 0.0 {
        (v, r.sqrt())
    } else {
        // Outside the unit ball (quantization): the reference normalizes with w = 0.
        (v / v.truncate().length(), 0.0)
    };
    match desc.dropped {
        0 => Vec4::new(w, v.x, v.y, v.z),
        1 => Vec4::new(v.x, w, v.y, v.z),
        2 => Vec4::new(v.x, v.y, w, v.z),
        _ => Vec4::new(v.x, v.y, v.z, w),
    }
}

/// Sampling state of one playing instance of a [`CompressedSampler`]'s clip (made by
/// [`CompressedSampler::cursor`]; about 250 bytes per animated channel of four joints).
#[derive(Clone, Debug)]
pub struct CompressedCursor {
    /// The clip this cursor follows: its buffer's address and checksum.
    owner: (usize, u32),
    /// Segment whose headers `tracks` holds ([`NO_KEY`] before the first sample).
    segment: u32,
    /// `next_first` holds the next segment's first keys (read once the position passes
    /// `next_from`, where the first track reaches its last key in the segment).
    next_ready: bool,
    next_from: f32,
    /// Segment-local positions `[lo, hi)` over which no track's earlier key changes.
    lo: f32,
    hi: f32,
    tracks: Vec<TrackState>,
    /// Per segmented track: the next segment's first key (the last key's right neighbour).
    next_first: Vec<Vec4>,
    windows: Vec<Window>,
    paths: Vec<Path>,
}

impl CompressedCursor {
    /// Bytes the cursor holds (its own size and its buffers).
    #[must_use]
    pub fn size_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.tracks.len() * std::mem::size_of::<TrackState>()
            + self.next_first.len() * std::mem::size_of::<Vec4>()
            + self.windows.len() * std::mem::size_of::<Window>()
            + self.paths.len() * std::mem::size_of::<Path>()
    }
}

impl<'a> CompressedSampler<'a> {
    /// Prepares `clip` for a skeleton whose rest pose is `rest` (at least
    /// [`CompressedClip::joint_count`] transforms).
    pub fn new(clip: &'a CompressedClip, rest: &[Transform]) -> Result<Self, JobError> {
        let joints = clip.joint_count as usize;
        check_len("compressed sampler rest pose", joints, rest.len())?;
        let mut constant = vec![SoaTransform::IDENTITY; group_count(joints)];
        to_soa(&rest[..joints], &mut constant);
        let mut slots: Vec<ChannelSlot> = Vec::new();
        let mut slot_of = std::collections::HashMap::new();
        let mut tracks = Vec::new();
        let mut keyed = Vec::new();
        // Per slot: animated lanes, STEP lanes.
        let mut masks: Vec<([bool; 4], [bool; 4])> = Vec::new();
        for (i, desc) in clip.tracks.iter().enumerate() {
            let (group, lane) = (desc.joint as usize / LANES, desc.joint as usize % LANES);
            let channel = match desc.kind {
                TrackKind::Rotation => 0u8,
                TrackKind::Translation => 1,
                TrackKind::Scale => 2,
            };
            match desc.format {
                TrackFormat::Constant => {
                    write_lane(
                        &mut constant[group],
                        desc.kind,
                        lane,
                        Vec4::from_array(desc.min),
                    );
                }
                TrackFormat::Keyed => keyed.push(KeyedTrack {
                    track: i as u32,
                    group: group as u32,
                    lane: lane as u8,
                }),
                TrackFormat::Segmented => {
                    let slot = *slot_of.entry((group, channel)).or_insert_with(|| {
                        slots.push(ChannelSlot {
                            group: group as u32,
                            channel,
                            animated: BVec4A::FALSE,
                            step: BVec4A::FALSE,
                            lanes: [NO_KEY; 4],
                        });
                        masks.push(([false; 4], [false; 4]));
                        slots.len() - 1
                    });
                    masks[slot].0[lane] = true;
                    masks[slot].1[lane] = desc.step;
                    slots[slot].lanes[lane] = tracks.len() as u32;
                    tracks.push(SlotTrack { track: i as u32 });
                }
            }
        }
        for (slot, (animated, step)) in slots.iter_mut().zip(masks) {
            slot.animated = BVec4A::from_array(animated);
            slot.step = BVec4A::from_array(step);
        }
        Ok(CompressedSampler {
            clip,
            constant,
            slots,
            tracks,
            keyed,
        })
    }

    /// The clip sampled.
    #[must_use]
    pub fn clip(&self) -> &'a CompressedClip {
        self.clip
    }

    /// What identifies the clip to a cursor: its buffer's address and checksum.
    #[inline]
    fn owner(&self) -> (usize, u32) {
        let b = self.clip.as_bytes();
        (
            b.as_ptr() as usize,
            u32::from_le_bytes([b[12], b[13], b[14], b[15]]),
        )
    }

    /// SoA groups of the output pose.
    #[must_use]
    pub fn group_count(&self) -> usize {
        self.constant.len()
    }

    /// A cursor for one playing instance, positioned nowhere (the first sample decodes).
    #[must_use]
    pub fn cursor(&self) -> CompressedCursor {
        CompressedCursor {
            owner: self.owner(),
            segment: NO_KEY,
            next_ready: false,
            next_from: 0.0,
            lo: 0.0,
            hi: -1.0,
            tracks: vec![
                TrackState {
                    keys: SegKeys::EMPTY,
                    fast: FastKeys::EMPTY,
                    k0: NO_KEY,
                };
                self.tracks.len()
            ],
            next_first: vec![Vec4::ZERO; self.tracks.len()],
            windows: vec![Window::EMPTY; self.slots.len()],
            paths: vec![Path::Nlerp; self.slots.len()],
        }
    }

    /// Writes every joint at `time` into `output` (at least [`Self::group_count`] groups):
    /// the clip's tracks, and the rest pose where it has none. Times outside `[0, duration]`
    /// hold the first or last sample. Allocates nothing; no checks (see
    /// [`CompressedSamplingJob`]), except that a cursor of another clip is reset (which allocates).
    pub fn sample(&self, cursor: &mut CompressedCursor, time: f32, output: &mut [SoaTransform]) {
        if cursor.owner != self.owner() {
            *cursor = self.cursor();
        }
        let clip = self.clip;
        let pos = clip.grid_position(time);
        let s = ((pos / clip.segment_samples as f32) as u32).min(clip.segment_count - 1);
        let here = clip.segment(s);
        let offset = pos - here.start as f32;
        if cursor.segment != s {
            self.enter(cursor, s, &here);
        }
        if !(offset >= cursor.lo && offset < cursor.hi) {
            self.locate(cursor, offset, &here);
        }
        let output = &mut output[..self.constant.len()];
        output.copy_from_slice(&self.constant);
        let at = Vec4::splat(offset);
        // Tracks keyed at every sample share one fraction: their coefficients once.
        let common = Vec4::splat(offset - offset.floor());
        let shared = SlerpCoefficients::lanes(common);
        for ((slot, w), &path) in self.slots.iter().zip(&cursor.windows).zip(&cursor.paths) {
            let mut alpha = ((at - w.p0) * w.inv_span).clamp(Vec4::ZERO, Vec4::ONE);
            let held = alpha.cmpge(Vec4::splat(1.0 - STEP_SNAP));
            alpha = Vec4::select(slot.step, Vec4::select(held, Vec4::ONE, Vec4::ZERO), alpha);
            let out = &mut output[slot.group as usize];
            if slot.channel == 0 {
                let a = SoaQuat {
                    x: w.a[0],
                    y: w.a[1],
                    z: w.a[2],
                    w: w.a[3],
                };
                let b = SoaQuat {
                    x: w.b[0],
                    y: w.b[1],
                    z: w.b[2],
                    w: w.b[3],
                };
                // The shortest way round: `slerp_shortest` negates the later key.
                let sign = Vec4::select(a.dot(&b).cmplt(Vec4::ZERO), -Vec4::ONE, Vec4::ONE);
                let b = b.scaled(sign);
                let r = match path {
                    Path::Nlerp => nlerp4(&a, &b, alpha),
                    Path::Polynomial if (alpha.cmpeq(common) | !slot.animated).all() => {
                        polynomial_slerp4(&a, &b, alpha, &shared)
                    }
                    Path::Polynomial => {
                        polynomial_slerp4(&a, &b, alpha, &SlerpCoefficients::lanes(alpha))
                    }
                    Path::Trigonometric => trigonometric_slerp4(&a, &b, alpha),
                };
                let m = slot.animated;
                let c = out.rotation;
                out.rotation = SoaQuat {
                    x: Vec4::select(m, r.x, c.x),
                    y: Vec4::select(m, r.y, c.y),
                    z: Vec4::select(m, r.z, c.z),
                    w: Vec4::select(m, r.w, c.w),
                };
            } else {
                let v = SoaVec3 {
                    x: w.a[0] + (w.b[0] - w.a[0]) * alpha,
                    y: w.a[1] + (w.b[1] - w.a[1]) * alpha,
                    z: w.a[2] + (w.b[2] - w.a[2]) * alpha,
                };
                let m = slot.animated;
                let c = if slot.channel == 1 {
                    &mut out.translation
                } else {
                    &mut out.scale
                };
                *c = SoaVec3 {
                    x: Vec4::select(m, v.x, c.x),
                    y: Vec4::select(m, v.y, c.y),
                    z: Vec4::select(m, v.z, c.z),
                };
            }
        }
        if !self.keyed.is_empty() {
            let data = clip.data();
            for k in &self.keyed {
                let desc = &clip.tracks[k.track as usize];
                let v = sample_keyed(desc, data, time);
                write_lane(&mut output[k.group as usize], desc.kind, k.lane as usize, v);
            }
        }
    }

    /// Parses segment `s`'s headers (the next segment's first keys are read when a track
    /// first needs them).
    #[cold]
    fn enter(&self, cursor: &mut CompressedCursor, s: u32, here: &Segment) {
        let clip = self.clip;
        let data = clip.data();
        let mut a = clip.segment_offset(s);
        for (t, state) in self.tracks.iter().zip(cursor.tracks.iter_mut()) {
            let desc = &clip.tracks[t.track as usize];
            let keys = SegKeys::parse(desc, data, a, here);
            a = keys.end;
            *state = TrackState {
                keys,
                fast: FastKeys::new(&keys),
                k0: NO_KEY,
            };
        }
        cursor.segment = s;
        cursor.next_ready = false;
        // A little early: the division that picks a key may round up to the last one.
        cursor.next_from = cursor
            .tracks
            .iter()
            .map(|t| ((t.keys.key_count - 1) * t.keys.stride) as f32 - 1.0)
            .fold(f32::INFINITY, f32::min);
        cursor.lo = 0.0;
        cursor.hi = -1.0;
    }

    /// Decodes the first key of every track in the segment after `s`.
    #[cold]
    fn read_next(&self, cursor: &mut CompressedCursor, s: u32) {
        let clip = self.clip;
        let data = clip.data();
        let next = clip.segment(s + 1);
        let mut b = clip.segment_offset(s + 1);
        for (t, first) in self.tracks.iter().zip(cursor.next_first.iter_mut()) {
            let desc = &clip.tracks[t.track as usize];
            let keys = SegKeys::parse(desc, data, b, &next);
            b = keys.end;
            let state = TrackState {
                keys,
                fast: FastKeys::new(&keys),
                k0: 0,
            };
            *first = fast_key(desc, &state, data, 0);
        }
        cursor.next_ready = true;
    }

    /// Brings every track's two keys to the ones around `offset` (segment-local), decoding
    /// only keys it does not hold yet, and sets the range over which they stay valid.
    fn locate(&self, cursor: &mut CompressedCursor, offset: f32, here: &Segment) {
        let clip = self.clip;
        let data = clip.data();
        if !here.last && !cursor.next_ready && offset >= cursor.next_from {
            self.read_next(cursor, cursor.segment);
        }
        let (mut lo, mut hi) = (0.0f32, f32::INFINITY);
        let mut touched = false;
        let CompressedCursor {
            tracks,
            windows,
            next_first,
            ..
        } = cursor;
        for (slot, w) in self.slots.iter().zip(windows.iter_mut()) {
            // The window is rebuilt in registers and stored whole: lane-wise stores followed
            // by the sampler's vector loads would stall on store forwarding.
            let (mut a, mut b, mut p0s, mut inv) = (w.a, w.b, w.p0, w.inv_span);
            let mut changed = false;
            for (lane, &ti) in slot.lanes.iter().enumerate() {
                if ti == NO_KEY {
                    continue;
                }
                let state = &mut tracks[ti as usize];
                let (stride, key_count, old) = (state.keys.stride, state.keys.key_count, state.k0);
                let k0 = ((offset / stride as f32) as u32).min(key_count - 1);
                // Valid while the earlier key stays k0: [k0·stride, (k0 + 1)·stride).
                lo = lo.max((k0 * stride) as f32);
                let inner = k0 + 1 < key_count;
                if inner {
                    hi = hi.min(((k0 + 1) * stride) as f32);
                }
                if k0 == old {
                    continue;
                }
                changed = true;
                let m = LANE[lane];
                let p0 = here.key_offset(k0, stride) as f32;
                let desc = &clip.tracks[self.tracks[ti as usize].track as usize];
                let ka = if old != NO_KEY && k0 == old + 1 {
                    // Forward by one key: the later key becomes the earlier one.
                    Vec4::new(b[0][lane], b[1][lane], b[2][lane], b[3][lane])
                } else {
                    fast_key(desc, state, data, k0)
                };
                let (kb, inv_span) = if inner {
                    let p1 = here.key_offset(k0 + 1, stride) as f32;
                    (fast_key(desc, state, data, k0 + 1), 1.0 / (p1 - p0))
                } else if !here.last {
                    (next_first[ti as usize], 1.0 / (here.owned as f32 - p0))
                } else {
                    // The last key of the clip: hold it (the fraction is 0).
                    (ka, 0.0)
                };
                for c in 0..4 {
                    a[c] = Vec4::select(m, Vec4::splat(ka[c]), a[c]);
                    b[c] = Vec4::select(m, Vec4::splat(kb[c]), b[c]);
                }
                p0s = Vec4::select(m, Vec4::splat(p0), p0s);
                inv = Vec4::select(m, Vec4::splat(inv_span), inv);
                state.k0 = k0;
            }
            if changed {
                touched = true;
                *w = Window {
                    a,
                    b,
                    p0: p0s,
                    inv_span: inv,
                };
            }
        }
        if touched {
            for (slot, (w, path)) in self
                .slots
                .iter()
                .zip(cursor.windows.iter().zip(cursor.paths.iter_mut()))
            {
                if slot.channel != 0 {
                    continue;
                }
                let d =
                    (w.a[0] * w.b[0] + w.a[1] * w.b[1] + w.a[2] * w.b[2] + w.a[3] * w.b[3]).abs();
                let d = Vec4::select(slot.animated, d, Vec4::ONE);
                let min = d.min_element();
                *path = if min > NLERP_COS {
                    Path::Nlerp
                } else if min >= POLY_COS {
                    Path::Polynomial
                } else {
                    Path::Trigonometric
                };
            }
        }
        cursor.lo = lo;
        cursor.hi = hi;
    }

    /// The clip's morph weights at `time` into `weights` laid out by `offsets` (as
    /// [`DecompressionJob`](super::DecompressionJob) writes them).
    pub fn sample_weights(&self, time: f32, weights: &mut [f32], offsets: &[u32]) {
        if !self.clip.weights.is_empty() {
            self.clip.sample_weights_kernel(time, weights, offsets);
        }
    }
}

/// Writes a decoded value into lane `lane` of `group`'s channel `kind`.
#[inline]
fn write_lane(group: &mut SoaTransform, kind: TrackKind, lane: usize, v: Vec4) {
    match kind {
        TrackKind::Rotation => group.rotation.set_lane(lane, Quat::from_vec4(v)),
        TrackKind::Translation => group.translation.set_lane(lane, v.truncate()),
        TrackKind::Scale => group.scale.set_lane(lane, v.truncate()),
    }
}

/// Samples a compressed clip in place into an SoA pose through a [`CompressedSampler`]
/// (every joint: unanimated ones get the rest pose), with the instance's cursor.
pub struct CompressedSamplingJob<'s, 'a> {
    /// The clip, prepared for the skeleton.
    pub sampler: &'s CompressedSampler<'a>,
    /// This playing instance's cursor.
    pub cursor: &'s mut CompressedCursor,
    /// Clip-local time, seconds; finite.
    pub time: f32,
    /// At least [`CompressedSampler::group_count`] groups.
    pub output: &'s mut [SoaTransform],
}

impl CompressedSamplingJob<'_, '_> {
    /// Checks the time and the output size.
    pub fn validate(&self) -> Result<(), JobError> {
        if !self.time.is_finite() {
            return Err(JobError::Invalid {
                what: "compressed sampling time",
                reason: format!("{} is not finite", self.time),
            });
        }
        check_len(
            "compressed sampling output",
            self.sampler.group_count(),
            self.output.len(),
        )
    }

    /// Validates, then samples.
    pub fn run(&mut self) -> Result<(), JobError> {
        self.validate()?;
        self.sampler.sample(self.cursor, self.time, self.output);
        Ok(())
    }
}
