//! Decoding the keys of four tracks at once (one SoA group's channel), with the reference
//! decoder's ([`decode_key`](super::decode_key)) operations in its order on every lane, so
//! that the values come out with the same bits — which matters for rotations, whose dropped
//! component is rebuilt from the others and is ill-conditioned where it is small.

use super::{SegKeys, TrackDesc, RAW_BITS};
use crate::soa::simd::sqrt4;
use glam::{BVec4A, IVec4, Quat, Vec4};

/// Marks a lane without a track, or a track without a decoded key.
pub(super) const NO_KEY: u32 = u32::MAX;

/// What a channel's lanes share over the whole clip: range, basis, dropped component.
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneConstants {
    /// Range minimum and extent per stored component (four lanes each).
    pub min: [Vec4; 3],
    pub ext: [Vec4; 3],
    /// The basis quaternion per lane (x, y, z, w; identity on lanes without one, which
    /// leaves a vector's bits as they are).
    pub basis: [Vec4; 4],
    pub has_basis: bool,
    /// Rotations: lanes whose dropped component is `o` (`eq[o]`), or after `o` (`lt[o]`).
    pub eq: [BVec4A; 4],
    pub lt: [BVec4A; 4],
    pub rotation: bool,
}

impl LaneConstants {
    /// Constants of the lanes `descs` (`None`: no track on that lane).
    pub(super) fn new(descs: [Option<&TrackDesc>; 4], rotation: bool) -> LaneConstants {
        let mut min = [[0.0f32; 4]; 3];
        let mut ext = [[0.0f32; 4]; 3];
        let mut basis = [[0.0f32, 0.0, 0.0, 0.0], [0.0; 4], [0.0; 4], [1.0; 4]];
        let mut eq = [[false; 4]; 4];
        let mut lt = [[false; 4]; 4];
        let mut has_basis = false;
        for (lane, d) in descs.iter().enumerate() {
            let Some(d) = d else { continue };
            for c in 0..3 {
                min[c][lane] = d.min[c];
                ext[c][lane] = d.extent[c];
            }
            if d.basis != Quat::IDENTITY {
                has_basis = true;
            }
            for (c, v) in d.basis.to_array().into_iter().enumerate() {
                basis[c][lane] = v;
            }
            for o in 0..4 {
                eq[o][lane] = o == d.dropped as usize;
                lt[o][lane] = o < d.dropped as usize;
            }
        }
        LaneConstants {
            min: min.map(Vec4::from_array),
            ext: ext.map(Vec4::from_array),
            basis: basis.map(Vec4::from_array),
            has_basis,
            eq: eq.map(BVec4A::from_array),
            lt: lt.map(BVec4A::from_array),
            rotation,
        }
    }
}

/// One channel's keys in the current segment, per lane, compact (a cursor holds one per
/// channel, so crowds read little): where the keys are, their bit counts, stride, count and
/// sub-range. The reference's constants follow from them: `inv = 1 / (2^bits − 1)` (0 for
/// a 0-bit component, which decodes as the middle of its range: `half` 0.5), `r_min =
/// r / 255`, `r_extent = r′ / 255`.
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneKeys {
    /// `1 / (2^bits − 1)` per component (0: no bits).
    pub inv: [Vec4; 3],
    /// First key's bit position in the data block.
    pub bit0: [u32; 4],
    /// Bits of each component.
    pub bits: [[u8; 4]; 3],
    /// Sub-range bytes (min x, y, z, extent x, y, z), when `ranged`.
    pub range: [[u8; 4]; 6],
    pub ranged: bool,
    pub stride: [u8; 4],
    pub key_count: [u16; 4],
    /// The earlier key of the bracket last located (`u16::MAX`: none yet).
    pub k0: [u16; 4],
    /// Lanes whose keys the reference decoder reads (raw `f32`, or wider than one 64-bit
    /// read).
    pub slow: [bool; 4],
}

impl LaneKeys {
    /// Lanes without tracks: one key at stride 1, always "located" (key 0).
    pub(super) const IDLE: LaneKeys = LaneKeys {
        inv: [Vec4::ZERO; 3],
        bit0: [0; 4],
        bits: [[0; 4]; 3],
        range: [[0; 4]; 6],
        ranged: false,
        stride: [1; 4],
        key_count: [1; 4],
        k0: [0; 4],
        slow: [false; 4],
    };

    /// Lane `lane`'s stride, key count and earlier key ([`NO_KEY`] where none).
    #[inline(always)]
    pub(super) fn lane(&self, lane: usize) -> (u32, u32, u32) {
        let k0 = self.k0[lane];
        (
            self.stride[lane] as u32,
            self.key_count[lane] as u32,
            if k0 == u16::MAX { NO_KEY } else { k0 as u32 },
        )
    }

    /// Sets lane `lane` from a track's header in a segment (its bracket not located yet).
    pub(super) fn set_lane(&mut self, lane: usize, keys: &SegKeys) {
        let cb = keys.comp_bits;
        let per_key = cb.iter().map(|&b| b as u32).sum::<u32>();
        let slow = keys.bits == RAW_BITS || per_key > 57;
        self.slow[lane] = slow;
        for (c, &bits) in cb.iter().enumerate() {
            let b = if slow { 0 } else { bits };
            self.bits[c][lane] = b;
            self.inv[c][lane] = if b == 0 {
                0.0
            } else {
                1.0 / ((1u32 << b) - 1) as f32
            };
        }
        match keys.range {
            Some(r) => {
                self.ranged = true;
                for (i, x) in r.iter().enumerate() {
                    self.range[i][lane] = *x;
                }
            }
            None => {
                // r_min 0, r_extent 1: `0 + 1 × x` is `x` exactly.
                for i in 0..3 {
                    self.range[i][lane] = 0;
                    self.range[3 + i][lane] = 255;
                }
            }
        }
        self.bit0[lane] = (keys.keys_at * 8) as u32;
        self.stride[lane] = keys.stride as u8;
        self.key_count[lane] = keys.key_count as u16;
        self.k0[lane] = u16::MAX;
    }

    /// Records the located keys.
    #[inline(always)]
    pub(super) fn set_k0(&mut self, k0: [u32; 4]) {
        self.k0 = k0.map(|k| k as u16);
    }
}

/// Up to 8 bytes at `at`, little-endian, zeros past the end.
#[inline(always)]
pub(super) fn read_u64(data: &[u8], at: usize) -> u64 {
    match data.get(at..at + 8) {
        Some(b) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        None => {
            let mut b = [0u8; 8];
            let tail = data.get(at..).unwrap_or(&[]);
            let n = tail.len().min(8);
            b[..n].copy_from_slice(&tail[..n]);
            u64::from_le_bytes(b)
        }
    }
}

/// Keys `key[lane]` of the four lanes, components in SoA (x, y, z, w of four values; a
/// rotation as a unit quaternion, a vector with w = 0). Lanes marked `slow` hold garbage:
/// the caller reads them with [`decode_key`](super::decode_key).
#[inline(always)]
pub(super) fn decode4(c: &LaneConstants, k: &LaneKeys, data: &[u8], key: [u32; 4]) -> [Vec4; 4] {
    let mut q = [[0u32; 4]; 3];
    for lane in 0..4 {
        let (b0, b1, b2) = (
            k.bits[0][lane] as u32,
            k.bits[1][lane] as u32,
            k.bits[2][lane] as u32,
        );
        let bit = k.bit0[lane] as usize + (key[lane] * (b0 + b1 + b2)) as usize;
        let word = read_u64(data, bit >> 3) >> (bit & 7);
        let mask = |b: u32| ((1u64 << b) - 1) as u32;
        q[0][lane] = (word as u32) & mask(b0);
        q[1][lane] = ((word >> b0) as u32) & mask(b1);
        q[2][lane] = ((word >> (b0 + b1)) as u32) & mask(b2);
    }
    let byte = |i: usize| IVec4::from_array(k.range[i].map(i32::from)).as_vec4() / 255.0;
    let mut v = [Vec4::ZERO; 3];
    for i in 0..3 {
        // Below 2^24: exact through i32 as through u32 (as the reference converts).
        let q = IVec4::from_array(q[i].map(|x| x as i32)).as_vec4();
        let half = Vec4::select(k.inv[i].cmpeq(Vec4::ZERO), Vec4::splat(0.5), Vec4::ZERO);
        let mut x = q * k.inv[i] + half;
        if k.ranged {
            x = byte(i) + byte(3 + i) * x;
        }
        v[i] = c.min[i] + c.ext[i] * x;
    }
    if c.has_basis {
        v = rotate4(&c.basis, v);
    }
    if !c.rotation {
        return [v[0], v[1], v[2], Vec4::ZERO];
    }
    // `(1 − x² − y² − z²).max(0).sqrt()`, term by term as the reference.
    let r = Vec4::ONE - v[0] * v[0] - v[1] * v[1] - v[2] * v[2];
    let inside = r.cmpgt(Vec4::ZERO);
    let w = sqrt4(r.max(Vec4::ZERO));
    if !inside.all() {
        // Outside the unit ball (quantization): the reference normalizes with w = 0.
        let len = sqrt4(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        let len = Vec4::select(len.cmpgt(Vec4::ZERO), len, Vec4::ONE);
        for x in &mut v {
            *x = Vec4::select(inside, *x, *x / len);
        }
    }
    [
        Vec4::select(c.eq[0], w, v[0]),
        Vec4::select(c.lt[1], v[1], Vec4::select(c.eq[1], w, v[0])),
        Vec4::select(c.lt[2], v[2], Vec4::select(c.eq[2], w, v[1])),
        Vec4::select(c.eq[3], w, v[2]),
    ]
}

/// `basis · v` per lane with glam's `Quat * Vec3` operations in their order:
/// `v (w² − b·b) + b (2 v·b) + (b × v)(2w)`, dots as `(x + y) + z`.
#[inline(always)]
fn rotate4(q: &[Vec4; 4], v: [Vec4; 3]) -> [Vec4; 3] {
    let (bx, by, bz, w) = (q[0], q[1], q[2], q[3]);
    let two = Vec4::splat(2.0);
    let b2 = bx * bx + by * by + bz * bz;
    let d = v[0] * bx + v[1] * by + v[2] * bz;
    let s = w * w - b2;
    let t = d * two;
    let u = w * two;
    let cross = [
        by * v[2] - bz * v[1],
        bz * v[0] - v[2] * bx,
        bx * v[1] - v[0] * by,
    ];
    let b = [bx, by, bz];
    [0, 1, 2].map(|i| v[i] * s + b[i] * t + cross[i] * u)
}
