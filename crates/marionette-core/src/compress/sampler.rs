//! Sampling a compressed clip in place, four joints per instruction: the shipped path.
//!
//! [`CompressedSampler`] is built once per clip and skeleton (the rest pose with the clip's
//! constant tracks applied, and where each animated track lands in an SoA pose) and shared
//! by every character that plays the clip; it borrows the clip's buffer and copies none of
//! its keys. Each playing instance keeps a [`CompressedCursor`]: the parsed headers of the
//! current segment and, per animated channel of each group of four joints, the two decoded
//! keys around the last sampled time (as ozz's sampling context does). A sample then
//! interpolates those keys with the SoA kernels of [`crate::soa`]; keys are decoded, four
//! lanes at a time (`lanes.rs`), only where the time has passed one (forward playback
//! decodes the new later keys and reuses the earlier ones), a segment's headers only when
//! the time enters it.
//!
//! [`DecompressionJob`](super::DecompressionJob) is the scalar reference: the tests hold this
//! sampler to it within 2e-6 per quaternion component and 1e-6 relative per vector component
//! (the same decoded key bits and slerp arithmetic; the fraction is a product by the
//! reciprocal of the key spacing instead of a quotient, and a decoded rotation skips the
//! reference's final renormalization).

use super::lanes::{decode4, LaneConstants, LaneKeys, NO_KEY};
use super::{
    decode_key, sample_keyed, CompressedClip, SegKeys, Segment, TrackFormat, TrackKind, STEP_SNAP,
};
use crate::local_to_model::{check_len, JobError};
use crate::soa::{
    group_count, nlerp4, polynomial_slerp4, to_soa, trigonometric_slerp4, SlerpCoefficients,
    SoaQuat, SoaTransform, SoaVec3, LANES, NLERP_COS, POLY_COS,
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
    /// Range, basis and dropped component of the lanes' tracks.
    constants: LaneConstants,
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

/// Sampling state of one playing instance of a [`CompressedSampler`]'s clip (made by
/// [`CompressedSampler::cursor`]; about 400 bytes per animated channel of four joints, and
/// 100 per animated track: 6.7 KB for the 68 joints of ozz's walk).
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
    /// Per segmented track: its header in the current segment (read by the reference
    /// decoder for raw keys).
    headers: Vec<SegKeys>,
    /// The same for the next segment (once read).
    next_headers: Vec<SegKeys>,
    /// Per slot, in one block (a crowd streams through it).
    slots: Vec<SlotState>,
}

/// One slot's state in a cursor: the two keys around the last position and the rotation
/// path (read every sample), the current segment's keys and the next segment's first keys
/// (read when a key is passed).
#[derive(Clone, Copy, Debug)]
struct SlotState {
    window: Window,
    path: Path,
    keys: LaneKeys,
    next_first: [Vec4; 4],
}

impl CompressedCursor {
    /// Bytes the cursor holds (its own size and its buffers).
    #[must_use]
    pub fn size_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + 2 * self.headers.len() * std::mem::size_of::<SegKeys>()
            + self.slots.len() * std::mem::size_of::<SlotState>()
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
        // Per slot: group, channel, and the segmented track on each lane.
        let mut layout: Vec<(u32, u8, [u32; 4])> = Vec::new();
        let mut slot_of = std::collections::HashMap::new();
        let mut tracks = Vec::new();
        let mut keyed = Vec::new();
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
                        layout.push((group as u32, channel, [NO_KEY; 4]));
                        layout.len() - 1
                    });
                    layout[slot].2[lane] = tracks.len() as u32;
                    tracks.push(SlotTrack {
                        track: i as u32,
                        slot: slot as u32,
                        lane: lane as u8,
                    });
                }
            }
        }
        let slots = layout
            .into_iter()
            .map(|(group, channel, lanes)| {
                let descs = lanes.map(|t| {
                    (t != NO_KEY).then(|| &clip.tracks[tracks[t as usize].track as usize])
                });
                ChannelSlot {
                    group,
                    channel,
                    animated: BVec4A::from_array(descs.map(|d| d.is_some())),
                    step: BVec4A::from_array(descs.map(|d| d.is_some_and(|d| d.step))),
                    lanes,
                    constants: LaneConstants::new(descs, channel == 0),
                }
            })
            .collect();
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
            headers: vec![SegKeys::EMPTY; self.tracks.len()],
            next_headers: vec![SegKeys::EMPTY; self.tracks.len()],
            slots: vec![
                SlotState {
                    window: Window::EMPTY,
                    path: Path::Nlerp,
                    keys: LaneKeys::IDLE,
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
        for (slot, state) in self.slots.iter().zip(&cursor.slots) {
            let (w, path) = (&state.window, state.path);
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
        let mut at = clip.segment_offset(s);
        let mut next_from = f32::INFINITY;
        let ahead = cursor.next_ready && cursor.segment != NO_KEY && s == cursor.segment + 1;
        if ahead {
            std::mem::swap(&mut cursor.headers, &mut cursor.next_headers);
        }
        for state in &mut cursor.slots {
            state.keys.ranged = false;
        }
        for (t, header) in self.tracks.iter().zip(cursor.headers.iter_mut()) {
            if !ahead {
                let desc = &clip.tracks[t.track as usize];
                *header = SegKeys::parse(desc, data, at, here);
                at = header.end;
            }
            let keys = *header;
            cursor.slots[t.slot as usize]
                .keys
                .set_lane(t.lane as usize, &keys);
            // A little early: the division that picks a key may round up to the last one.
            next_from = next_from.min(((keys.key_count - 1) * keys.stride) as f32 - 1.0);
        }
        cursor.segment = s;
        cursor.next_ready = false;
        cursor.next_from = next_from;
        cursor.lo = 0.0;
        cursor.hi = -1.0;
    }

    /// Decodes the first key of every track in the segment after `s`, four lanes at once.
    #[cold]
    fn read_next(&self, cursor: &mut CompressedCursor, s: u32) {
        let clip = self.clip;
        let data = clip.data();
        let next = clip.segment(s + 1);
        let mut at = clip.segment_offset(s + 1);
        for (t, header) in self.tracks.iter().zip(cursor.next_headers.iter_mut()) {
            let desc = &clip.tracks[t.track as usize];
            *header = SegKeys::parse(desc, data, at, &next);
            at = header.end;
        }
        for (si, slot) in self.slots.iter().enumerate() {
            let mut k = LaneKeys::IDLE;
            for (lane, &t) in slot.lanes.iter().enumerate() {
                if t != NO_KEY {
                    k.set_lane(lane, &cursor.next_headers[t as usize]);
                }
            }
            cursor.slots[si].next_first = self.decode(si, &k, &cursor.next_headers, data, [0; 4]);
        }
        cursor.next_ready = true;
    }

    /// Brings every slot's two keys to the ones around `offset` (segment-local), decoding
    /// four lanes at once where any lane's bracket changed, and sets the range over which
    /// they stay valid.
    fn locate(&self, cursor: &mut CompressedCursor, offset: f32, here: &Segment) {
        let clip = self.clip;
        let data = clip.data();
        if !here.last && !cursor.next_ready && offset >= cursor.next_from {
            self.read_next(cursor, cursor.segment);
        }
        let (mut lo, mut hi) = (0.0f32, f32::INFINITY);
        let last_sample = (here.owned - 1) as f32;
        for (si, slot) in self.slots.iter().enumerate() {
            let state = &mut cursor.slots[si];
            let k = &mut state.keys;
            let mut k0 = [0u32; 4];
            let mut changed = false;
            let mut all_forward = true;
            let mut advanced = [false; 4];
            let mut inner = [false; 4];
            for lane in 0..4 {
                let (stride, count, old) = k.lane(lane);
                let key = ((offset / stride as f32) as u32).min(count - 1);
                k0[lane] = key;
                // Valid while the earlier key stays k0: [k0·stride, (k0 + 1)·stride).
                lo = lo.max((key * stride) as f32);
                inner[lane] = key + 1 < count;
                if inner[lane] {
                    hi = hi.min(((key + 1) * stride) as f32);
                }
                changed |= key != old;
                advanced[lane] = old != NO_KEY && key == old + 1;
                all_forward &= key == old || advanced[lane];
            }
            if !changed {
                continue;
            }
            let w = &state.window;
            // Forward by one key: the later keys become the earlier ones.
            let a = if all_forward {
                let m = BVec4A::from_array(advanced);
                [0, 1, 2, 3].map(|c| Vec4::select(m, w.b[c], w.a[c]))
            } else {
                self.decode(si, k, &cursor.headers, data, k0)
            };
            let k1 = [0, 1, 2, 3].map(|l| if inner[l] { k0[l] + 1 } else { k0[l] });
            let mut b = self.decode(si, k, &cursor.headers, data, k1);
            let mut p0 = [0.0f32; 4];
            let mut inv_span = [0.0f32; 4];
            let mut outer = [false; 4];
            for lane in 0..4 {
                let stride = k.stride[lane] as u32;
                let key_offset = |key: u32| ((key * stride) as f32).min(last_sample);
                p0[lane] = key_offset(k0[lane]);
                inv_span[lane] = if inner[lane] {
                    1.0 / (key_offset(k0[lane] + 1) - p0[lane])
                } else if !here.last {
                    1.0 / (here.owned as f32 - p0[lane])
                } else {
                    // The last key of the clip: hold it (the fraction is 0).
                    0.0
                };
                outer[lane] = !inner[lane];
            }
            let outer = BVec4A::from_array(outer);
            let next = &state.next_first;
            for c in 0..4 {
                let beyond = if here.last { a[c] } else { next[c] };
                b[c] = Vec4::select(outer, beyond, b[c]);
            }
            k.set_k0(k0);
            let w = Window {
                a,
                b,
                p0: Vec4::from_array(p0),
                inv_span: Vec4::from_array(inv_span),
            };
            if slot.channel == 0 {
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

    /// Keys `key[lane]` of slot `si`'s lanes (slow lanes through the reference decoder).
    #[inline(always)]
    fn decode(
        &self,
        si: usize,
        k: &LaneKeys,
        headers: &[SegKeys],
        data: &[u8],
        key: [u32; 4],
    ) -> [Vec4; 4] {
        let slot = &self.slots[si];
        let mut v = decode4(&slot.constants, k, data, key);
        if k.slow.iter().any(|&s| s) {
            for lane in 0..4 {
                let t = slot.lanes[lane];
                if t == NO_KEY || !k.slow[lane] {
                    continue;
                }
                let desc = &self.clip.tracks[self.tracks[t as usize].track as usize];
                let x = decode_key(desc, &headers[t as usize], data, key[lane]);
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
