//! Sampling a compressed clip in place, four tracks per instruction: the shipped path.
//!
//! [`CompressedSampler`] is built once per clip and skeleton and shared by every character
//! that plays the clip; it borrows the clip's buffer and copies none of its keys. It holds
//! the rest pose with the clip's constant tracks applied, the animated tracks packed four
//! to a *slot* (rotations, then translations and scales, in track order, whichever joints
//! they belong to, so a clip that animates a few joints of each group still decodes four
//! tracks per instruction), and every segment's headers, parsed once: per slot the bit
//! layout, masks and sub-ranges that decoding needs (about 80 bytes per animated track and
//! segment, beside the clip's own bytes). Each playing instance keeps a
//! [`CompressedCursor`]: per slot, the two decoded keys around the last sampled time (as
//! ozz's sampling context does). A sample interpolates those keys with the SoA kernels of
//! [`crate::soa`] and writes each track's value to its joint's lane; keys are decoded, four
//! at a time (`lanes.rs`; with AVX2, one gather and per-lane shifts), only where the time
//! has passed one (forward playback decodes the new later keys and reuses the earlier
//! ones), and entering a segment costs a few stores.
//!
//! [`DecompressionJob`](super::DecompressionJob) is the scalar reference: the tests hold this
//! sampler to it within 2e-6 per quaternion component and 1e-6 relative per vector component
//! (the same decoded key bits and slerp arithmetic; the fraction is a product by the
//! reciprocal of the key spacing instead of a quotient, and a decoded rotation skips the
//! reference's final renormalization).

use super::lanes::{decode4, to_u32, LaneConstants, LaneHeader, LaneKeys, NO_KEY};
use super::{
    decode_key, sample_keyed, CompressedClip, SegKeys, Segment, TrackFormat, TrackKind, STEP_SNAP,
};
use crate::local_to_model::{check_len, JobError};
use crate::soa::{
    group_count, nlerp4, polynomial_slerp4, to_soa, trigonometric_slerp4, SimdLevel,
    SlerpCoefficients, SoaQuat, SoaTransform, LANES, NLERP_COS, POLY_COS,
};
use crate::transform::Transform;
use glam::{BVec4A, Quat, Vec4};

/// How one rotation channel interpolates between its two cached keys (as `slerp_shortest`
/// decides lane by lane: nlerp under ~3.6°, Eberly's polynomial up to 90°, else trigonometry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Path {
    Nlerp,
    Polynomial,
    Trigonometric,
}

/// Four animated tracks of one kind (rotations, or vectors: translations and scales),
/// decoded and interpolated together; their values are then written to their joints' lanes.
/// Tracks fill slots densely in track order, so a clip that animates few of a group's
/// joints still decodes four tracks per instruction.
#[derive(Clone, Copy, Debug)]
struct ChannelSlot {
    rotation: bool,
    /// All-ones on lanes with a track (lanes fill from 0; only a kind's last slot has
    /// empty ones).
    animated: BVec4A,
    /// All-ones on STEP lanes (they hold a key until the next one).
    step: BVec4A,
    /// Per lane: the segmented track on it (index in `CompressedSampler::tracks`), or
    /// [`NO_KEY`].
    lanes: [u32; 4],
    /// Per lane: where its value goes in the pose.
    targets: [Target; 4],
    /// Range, basis and dropped component of the lanes' tracks.
    constants: LaneConstants,
}

/// A track's place in an SoA pose: the index of its first component's lane in the pose's
/// floats ([`pose_floats`]); the other components follow 4 floats apart.
#[derive(Clone, Copy, Debug)]
struct Target {
    at: u32,
}

impl Target {
    /// Lane `lane` of group `group`'s `kind`.
    fn new(group: usize, lane: usize, kind: TrackKind) -> Target {
        let field = match kind {
            TrackKind::Translation => 0,
            TrackKind::Rotation => 3,
            TrackKind::Scale => 7,
        };
        Target {
            at: (group * FLOATS_PER_GROUP + field * LANES + lane) as u32,
        }
    }
}

/// Floats of one [`SoaTransform`]: translation x, y, z, rotation x, y, z, w, scale x, y, z,
/// four lanes each.
const FLOATS_PER_GROUP: usize = 40;
const _: () = assert!(std::mem::size_of::<SoaTransform>() == FLOATS_PER_GROUP * 4);

/// `pose` as its floats.
#[inline(always)]
fn pose_floats(pose: &mut [SoaTransform]) -> &mut [f32] {
    let len = pose.len() * FLOATS_PER_GROUP;
    // SAFETY: `SoaTransform` is `#[repr(C)]` of ten `Vec4`s, each four `f32`s, without
    // padding (size asserted above), so `pose` is exactly `len` initialized `f32`s, aligned
    // for `f32`; any bits are a valid `f32`, and the borrow stays exclusive.
    unsafe { std::slice::from_raw_parts_mut(pose.as_mut_ptr().cast::<f32>(), len) }
}

/// A segmented track: where it is in the clip's track table and in the slots.
#[derive(Clone, Copy, Debug)]
struct SlotTrack {
    track: u32,
    slot: u32,
    lane: u8,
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
    /// Every slot's keys in every segment: `keys[s · slots + slot]`.
    keys: Vec<LaneKeys>,
    /// Every segmented track's header in every segment: `headers[s · tracks + t]`, kept
    /// only where some lane is slow (the reference decoder reads those).
    headers: Vec<LaneHeader>,
    /// Per segment: the position (segment-local) from which a sample may need the next
    /// segment's first keys (a little before the first track reaches its last key: the
    /// division that picks a key may round up to the last one).
    next_from: Vec<f32>,
    /// Keys are read with AVX2 ([`SimdLevel::detect`]).
    avx2: bool,
    /// The clip's buffer address and checksum, which a cursor records.
    owner: (usize, u32),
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
    /// Rotations: −1 on lanes whose later key is negated to go the shortest way round.
    sign: Vec4,
}

impl Window {
    const EMPTY: Window = Window {
        a: [Vec4::ZERO; 4],
        b: [Vec4::ZERO; 4],
        p0: Vec4::ZERO,
        inv_span: Vec4::ZERO,
        sign: Vec4::ONE,
    };
}

/// Sampling state of one playing instance of a [`CompressedSampler`]'s clip (made by
/// [`CompressedSampler::cursor`]; about 270 bytes per slot of four animated tracks).
#[derive(Clone, Debug)]
pub struct CompressedCursor {
    /// The clip this cursor follows: its buffer's address and checksum.
    owner: (usize, u32),
    /// Segment whose headers `keys` holds ([`NO_KEY`] before the first sample).
    segment: u32,
    /// `next_first` holds the next segment's first keys (read once the position passes
    /// `next_from`, where the first track reaches its last key in the segment).
    next_ready: bool,
    next_from: f32,
    /// Segment-local positions `[lo, hi)` over which no track's earlier key changes.
    lo: f32,
    hi: f32,
    /// Per slot, in one block (a crowd streams through it).
    slots: Vec<SlotState>,
}

/// One slot's state in a cursor: the two keys around the last position and the rotation
/// path (read every sample), the current segment's keys and the next segment's first keys
/// (read when a key is passed).
#[derive(Clone, Copy, Debug)]
struct SlotState {
    /// Segment-local positions `[lo, hi)` over which no lane's earlier key changes.
    lo: f32,
    hi: f32,
    /// The earlier key of the bracket last located, per lane (−1: none yet; exact small
    /// integers).
    k0: Vec4,
    window: Window,
    path: Path,
    next_first: [Vec4; 4],
}

impl CompressedCursor {
    /// Bytes the cursor holds (its own size and its buffers).
    #[must_use]
    pub fn size_bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.slots.len() * std::mem::size_of::<SlotState>()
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
        let mut tracks = Vec::new();
        let mut targets = Vec::new();
        let mut keyed = Vec::new();
        for (i, desc) in clip.tracks.iter().enumerate() {
            let (group, lane) = (desc.joint as usize / LANES, desc.joint as usize % LANES);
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
                    tracks.push(SlotTrack {
                        track: i as u32,
                        slot: 0,
                        lane: 0,
                    });
                    targets.push((desc.kind, Target::new(group, lane, desc.kind)));
                }
            }
        }
        // Every segment's headers, parsed once (each cursor used to parse them on entry).
        let data = clip.data();
        let mut headers: Vec<LaneHeader> =
            Vec::with_capacity(tracks.len() * clip.segment_count as usize);
        let mut next_from = Vec::with_capacity(clip.segment_count as usize);
        for s in 0..clip.segment_count {
            let seg = clip.segment(s);
            let mut at = clip.segment_offset(s);
            let mut from = f32::INFINITY;
            for t in &tracks {
                let keys = SegKeys::parse(&clip.tracks[t.track as usize], data, at, &seg);
                at = keys.end;
                from = from.min(((keys.key_count - 1) * keys.stride) as f32 - 1.0);
                headers.push(LaneHeader::new(&keys));
            }
            next_from.push(from);
        }
        // Rotations four to a slot in track order, then the vectors.
        let mut slots = Vec::new();
        for rotation in [true, false] {
            let kind: Vec<usize> = (0..tracks.len())
                .filter(|&t| (targets[t].0 == TrackKind::Rotation) == rotation)
                .collect();
            for chunk in kind.chunks(LANES) {
                let mut lanes = [NO_KEY; 4];
                // Lanes without a track write lane 0's target; lanes are written last to first,
                // so lane 0's value lands last.
                let mut slot_targets = [targets[chunk[0]].1; 4];
                for (lane, &t) in chunk.iter().enumerate() {
                    lanes[lane] = t as u32;
                    slot_targets[lane] = targets[t].1;
                    tracks[t].slot = slots.len() as u32;
                    tracks[t].lane = lane as u8;
                }
                let descs = lanes.map(|t| {
                    (t != NO_KEY).then(|| &clip.tracks[tracks[t as usize].track as usize])
                });
                slots.push(ChannelSlot {
                    rotation,
                    animated: BVec4A::from_array(descs.map(|d| d.is_some())),
                    step: BVec4A::from_array(descs.map(|d| d.is_some_and(|d| d.step))),
                    lanes,
                    targets: slot_targets,
                    constants: LaneConstants::new(descs, rotation),
                });
            }
        }
        let n = tracks.len();
        let mut keys = vec![LaneKeys::IDLE; slots.len() * clip.segment_count as usize];
        let mut any_slow = false;
        for (s, seg_keys) in keys.chunks_exact_mut(slots.len().max(1)).enumerate() {
            for (t, h) in tracks.iter().zip(&headers[s * n..(s + 1) * n]) {
                seg_keys[t.slot as usize].set_lane(t.lane as usize, h, data.len());
            }
            any_slow |= seg_keys.iter().any(|k| k.slow.contains(&true));
        }
        if !any_slow {
            // Only the reference decoder, for slow lanes, reads them.
            headers = Vec::new();
        }
        let b = clip.as_bytes();
        let owner = (
            b.as_ptr() as usize,
            u32::from_le_bytes([b[12], b[13], b[14], b[15]]),
        );
        Ok(CompressedSampler {
            owner,
            keys,
            headers,
            next_from,
            avx2: SimdLevel::detect() == SimdLevel::Avx2Fma,
            clip,
            constant,
            slots,
            tracks,
            keyed,
        })
    }

    /// Bytes the sampler holds beside the clip's buffer: the constant pose, the layout and
    /// the per-segment tables.
    #[must_use]
    pub fn size_bytes(&self) -> usize {
        use std::mem::size_of;
        size_of::<Self>()
            + self.constant.len() * size_of::<SoaTransform>()
            + self.slots.len() * size_of::<ChannelSlot>()
            + self.tracks.len() * size_of::<SlotTrack>()
            + self.keyed.len() * size_of::<KeyedTrack>()
            + self.keys.len() * size_of::<LaneKeys>()
            + self.headers.len() * size_of::<LaneHeader>()
            + self.next_from.len() * size_of::<f32>()
    }

    /// The clip sampled.
    #[must_use]
    pub fn clip(&self) -> &'a CompressedClip {
        self.clip
    }

    /// What identifies the clip to a cursor: its buffer's address and checksum.
    #[inline]
    fn owner(&self) -> (usize, u32) {
        self.owner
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
            slots: vec![
                SlotState {
                    lo: 0.0,
                    hi: -1.0,
                    window: Window::EMPTY,
                    path: Path::Nlerp,
                    k0: Vec4::NEG_ONE,
                    next_first: [Vec4::ZERO; 4],
                };
                self.slots.len()
            ],
        }
    }

    /// Writes every joint at `time` into `output` (at least [`Self::group_count`] groups):
    /// the clip's tracks, and the rest pose where it has none. Times outside `[0, duration]`
    /// hold the first or last sample. Allocates nothing; no checks (see
    /// [`CompressedSamplingJob`]), except that a cursor of another clip is reset (which allocates).
    pub fn sample(&self, cursor: &mut CompressedCursor, time: f32, output: &mut [SoaTransform]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU has AVX2 and FMA (detected when the sampler was made).
            return unsafe { self.sample_avx2(cursor, time, output) };
        }
        self.sample_with(cursor, time, output);
    }

    /// [`Self::sample`] compiled for AVX2 (the same operations: Rust fuses no multiply-adds,
    /// so the results have the same bits; the encoding and blends are shorter).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn sample_avx2(
        &self,
        cursor: &mut CompressedCursor,
        time: f32,
        output: &mut [SoaTransform],
    ) {
        self.sample_with(cursor, time, output);
    }

    #[inline(always)]
    fn sample_with(&self, cursor: &mut CompressedCursor, time: f32, output: &mut [SoaTransform]) {
        if cursor.owner != self.owner() {
            *cursor = self.cursor();
        }
        let clip = self.clip;
        let pos = clip.grid_position(time);
        let s = ((pos / clip.segment_samples as f32) as u32).min(clip.segment_count - 1);
        let here = clip.segment(s);
        let offset = pos - here.start as f32;
        if cursor.segment != s {
            self.enter(cursor, s);
        }
        if !(offset >= cursor.lo && offset < cursor.hi) {
            self.locate(cursor, offset, &here);
        }
        let output = &mut output[..self.constant.len()];
        // An element-wise copy, which the compiler keeps inline (vector moves), rather than
        // a call to `memcpy`.
        for (o, c) in output.iter_mut().zip(&self.constant) {
            *o = *c;
        }
        let at = Vec4::splat(offset);
        // Tracks keyed at every sample share one fraction: their coefficients once.
        let common = Vec4::splat(offset - offset.floor());
        let shared = SlerpCoefficients::lanes(common);
        let floats = pose_floats(output);
        for (slot, state) in self.slots.iter().zip(&cursor.slots) {
            let (w, path) = (&state.window, state.path);
            let mut alpha = ((at - w.p0) * w.inv_span).clamp(Vec4::ZERO, Vec4::ONE);
            let held = alpha.cmpge(Vec4::splat(1.0 - STEP_SNAP));
            alpha = Vec4::select(slot.step, Vec4::select(held, Vec4::ONE, Vec4::ZERO), alpha);
            if slot.rotation {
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
                // The shortest way round (`slerp_shortest` negates the later key; the sign is
                // chosen when the keys are).
                let b = b.scaled(w.sign);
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
                let (x, y, z, w) = (
                    r.x.to_array(),
                    r.y.to_array(),
                    r.z.to_array(),
                    r.w.to_array(),
                );
                for l in (0..4).rev() {
                    let t = slot.targets[l];
                    let f = &mut floats[t.at as usize..t.at as usize + 13];
                    (f[0], f[4], f[8], f[12]) = (x[l], y[l], z[l], w[l]);
                }
            } else {
                let lerp = |c: usize| (w.a[c] + (w.b[c] - w.a[c]) * alpha).to_array();
                let (x, y, z) = (lerp(0), lerp(1), lerp(2));
                for l in (0..4).rev() {
                    let t = slot.targets[l];
                    let f = &mut floats[t.at as usize..t.at as usize + 9];
                    (f[0], f[4], f[8]) = (x[l], y[l], z[l]);
                }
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

    /// Sets the cursor's keys to segment `s`'s (the next segment's first keys are read when
    /// a track first needs them).
    fn enter(&self, cursor: &mut CompressedCursor, s: u32) {
        for state in &mut cursor.slots {
            (state.lo, state.hi) = (0.0, -1.0);
            state.k0 = Vec4::NEG_ONE;
        }
        cursor.segment = s;
        cursor.next_ready = false;
        cursor.next_from = self.next_from[s as usize];
        cursor.lo = 0.0;
        cursor.hi = -1.0;
    }

    /// Segment `s`'s keys, per slot.
    #[inline]
    fn segment_keys(&self, s: u32) -> &[LaneKeys] {
        let n = self.slots.len();
        &self.keys[s as usize * n..(s as usize + 1) * n]
    }

    /// Segment `s`'s headers, in track order (where kept).
    #[inline]
    fn segment_headers(&self, s: u32) -> &[LaneHeader] {
        let n = self.tracks.len();
        // (Empty without slow lanes: nothing reads them then.)
        self.headers
            .get(s as usize * n..(s as usize + 1) * n)
            .unwrap_or(&[])
    }

    /// Decodes the first key of every track in the segment after `s`, four lanes at once.
    #[cold]
    fn read_next(&self, cursor: &mut CompressedCursor, s: u32) {
        let data = self.clip.data();
        let headers = self.segment_headers(s + 1);
        for (si, k) in self.segment_keys(s + 1).iter().enumerate() {
            cursor.slots[si].next_first = self.decode(si, k, headers, data, Vec4::ZERO);
        }
        cursor.next_ready = true;
    }

    /// Brings every slot's two keys to the ones around `offset` (segment-local), decoding
    /// four lanes at once where any lane's bracket changed, and sets the range over which
    /// they stay valid.
    #[inline(always)]
    fn locate(&self, cursor: &mut CompressedCursor, offset: f32, here: &Segment) {
        let clip = self.clip;
        let data = clip.data();
        if !here.last && !cursor.next_ready && offset >= cursor.next_from {
            self.read_next(cursor, cursor.segment);
        }
        let (mut lo, mut hi) = (0.0f32, f32::INFINITY);
        let last_sample = Vec4::splat((here.owned - 1) as f32);
        let at = Vec4::splat(offset);
        let keys = self.segment_keys(cursor.segment);
        let headers = self.segment_headers(cursor.segment);
        for (si, slot) in self.slots.iter().enumerate() {
            let state = &mut cursor.slots[si];
            if offset >= state.lo && offset < state.hi {
                lo = lo.max(state.lo);
                hi = hi.min(state.hi);
                continue;
            }
            let k = &keys[si];
            // The earlier key per lane, `⌊offset / stride⌋` up to the last (exact: small
            // integers in f32, a correctly rounded quotient truncated).
            // (Clamped both ways, NaN included: the key picks the bytes read.)
            let key = (at / k.stride).max(Vec4::ZERO).min(k.last).trunc();
            let start = key * k.stride;
            let inner = key.cmplt(k.last);
            let end = start + k.stride;
            // Valid while every lane's earlier key stays: [max start, min inner end).
            let slot_lo = start.max_element();
            let slot_hi = Vec4::select(inner, end, Vec4::INFINITY).min_element();
            (state.lo, state.hi) = (slot_lo, slot_hi);
            lo = lo.max(slot_lo);
            hi = hi.min(slot_hi);
            let old = state.k0;
            if key.cmpeq(old).all() {
                continue;
            }
            let advanced = key.cmpeq(old + Vec4::ONE) & old.cmpge(Vec4::ZERO);
            let all_forward = (key.cmpeq(old) | advanced).all();
            let next_key = Vec4::select(inner, key + Vec4::ONE, key);
            state.k0 = key;
            let w = &state.window;
            // Forward by one key: the later keys become the earlier ones.
            let a = if all_forward {
                [0, 1, 2, 3].map(|c| Vec4::select(advanced, w.b[c], w.a[c]))
            } else {
                self.decode(si, k, headers, data, key)
            };
            let mut b = self.decode(si, k, headers, data, next_key);
            let p0 = start.min(last_sample);
            let inv_span = if here.last {
                // After the clip's last key: hold it (the fraction is 0).
                Vec4::select(inner, Vec4::ONE / (end.min(last_sample) - p0), Vec4::ZERO)
            } else {
                let beyond = Vec4::splat(here.owned as f32);
                Vec4::ONE / (Vec4::select(inner, end.min(last_sample), beyond) - p0)
            };
            let next = &state.next_first;
            for c in 0..4 {
                let beyond = if here.last { a[c] } else { next[c] };
                b[c] = Vec4::select(inner, b[c], beyond);
            }
            let mut w = Window {
                a,
                b,
                p0,
                inv_span,
                sign: Vec4::ONE,
            };
            if slot.rotation {
                let quat = |q: &[Vec4; 4]| SoaQuat {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                    w: q[3],
                };
                let dot = quat(&w.a).dot(&quat(&w.b));
                w.sign = Vec4::select(dot.cmplt(Vec4::ZERO), -Vec4::ONE, Vec4::ONE);
                let d =
                    (w.a[0] * w.b[0] + w.a[1] * w.b[1] + w.a[2] * w.b[2] + w.a[3] * w.b[3]).abs();
                let min = Vec4::select(slot.animated, d, Vec4::ONE).min_element();
                state.path = if min > NLERP_COS {
                    Path::Nlerp
                } else if min >= POLY_COS {
                    Path::Polynomial
                } else {
                    Path::Trigonometric
                };
            }
            state.window = w;
        }
        cursor.lo = lo;
        cursor.hi = hi;
    }

    /// Keys `key[lane]` (exact integers) of slot `si`'s lanes (slow lanes through the
    /// reference decoder).
    #[inline(always)]
    fn decode(
        &self,
        si: usize,
        k: &LaneKeys,
        headers: &[LaneHeader],
        data: &[u8],
        key: Vec4,
    ) -> [Vec4; 4] {
        let slot = &self.slots[si];
        let mut v = decode4(&slot.constants, k, data, key, self.avx2);
        if k.slow.iter().any(|&s| s) {
            let key = to_u32(key);
            for lane in 0..4 {
                let t = slot.lanes[lane];
                if t == NO_KEY || !k.slow[lane] {
                    continue;
                }
                let desc = &self.clip.tracks[self.tracks[t as usize].track as usize];
                let keys = headers[t as usize].seg_keys(desc.kind);
                let x = decode_key(desc, &keys, data, key[lane]);
                for (c, out) in v.iter_mut().enumerate() {
                    out[lane] = x[c];
                }
            }
        }
        v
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
