//! Decoding the keys of four tracks at once (one SoA group's channel), with the reference
//! decoder's ([`decode_key`](super::decode_key)) operations in its order on every lane, so
//! that the values come out with the same bits — which matters for rotations, whose dropped
//! component is rebuilt from the others and is ill-conditioned where it is small.

use super::{key_bytes, SegKeys, TrackDesc, TrackKind, RAW_BITS};
use crate::soa::simd::sqrt4;
use glam::{BVec4A, Quat, Vec4};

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

/// One animated track's header in one segment, as a sampler keeps it for every segment (so
/// that entering a segment parses nothing): 20 bytes.
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneHeader {
    /// Byte offset of the first key in the data block.
    pub keys_at: u32,
    pub key_count: u16,
    pub stride: u16,
    /// Bits of the widest component, or [`RAW_BITS`]; bits of each component.
    pub bits: u8,
    pub comp_bits: [u8; 3],
    pub adaptive: bool,
    pub ranged: bool,
    /// Sub-range bytes (min x, y, z, extent x, y, z), when `ranged`.
    pub range: [u8; 6],
}

impl LaneHeader {
    /// The header as parsed from the buffer.
    pub(super) fn new(k: &SegKeys) -> LaneHeader {
        LaneHeader {
            keys_at: k.keys_at as u32,
            key_count: k.key_count as u16,
            stride: k.stride as u16,
            bits: k.bits,
            comp_bits: k.comp_bits,
            adaptive: k.adaptive,
            ranged: k.range.is_some(),
            range: k.range.unwrap_or([0; 6]),
        }
    }

    /// The parsed header again, for the reference decoder.
    pub(super) fn seg_keys(&self, kind: TrackKind) -> SegKeys {
        let keys_at = self.keys_at as usize;
        SegKeys {
            bits: self.bits,
            comp_bits: self.comp_bits,
            adaptive: self.adaptive,
            stride: self.stride as u32,
            range: self.ranged.then_some(self.range),
            key_count: self.key_count as u32,
            keys_at,
            end: keys_at + key_bytes(kind, self.bits, self.comp_bits, self.key_count as u32),
        }
    }
}

/// `r / 255` for every byte `r`, as the reference computes it.
const BY_255: [f32; 256] = {
    let mut t = [0.0f32; 256];
    let mut r = 0;
    while r < 256 {
        t[r] = r as f32 / 255.0;
        r += 1;
    }
    t
};

/// One slot's keys in one segment, per lane: where the keys are, their layout, stride,
/// count and sub-range (a sampler holds one per slot and segment). The
/// reference's constants follow from the header: `inv = 1 / (2^bits − 1)` (0 for a 0-bit
/// component, which decodes as the middle of its range: `half` 0.5), `r_min = r / 255`,
/// `r_extent = r′ / 255`.
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneKeys {
    /// `1 / (2^bits − 1)` per component (0: no bits), and what is added to the scaled
    /// value (0.5 where there are no bits).
    pub inv: [Vec4; 3],
    pub half: [Vec4; 3],
    /// Sub-range minimum and extent per component (`r / 255`), when `ranged`.
    pub r_min: [Vec4; 3],
    pub r_ext: [Vec4; 3],
    /// Key spacing on the segment's grid and the last key's index, as exact small integers
    /// in `f32`.
    pub stride: Vec4,
    pub last: Vec4,
    /// First key's bit position in the data block, and bits per key.
    pub bit0: [u32; 4],
    pub per_key: [u32; 4],
    /// Masks of each component's bits, and the shifts to the second and third.
    pub mask: [[u32; 4]; 3],
    pub shift: [[u32; 4]; 2],
    /// Every lane's keys end at least 8 bytes before the data block does (and below 2^31
    /// bytes), so a key's 64-bit word can be loaded without a bounds check per lane.
    pub far_from_end: bool,
    pub ranged: bool,
    /// Lanes whose keys the reference decoder reads (raw `f32`, or wider than one 64-bit
    /// read).
    pub slow: [bool; 4],
}

/// `1 / (2^b − 1)` for `b` bits (0 for none), as the reference computes it.
const INV: [f32; 26] = {
    let mut t = [0.0f32; 26];
    let mut b = 1;
    while b < 26 {
        t[b] = 1.0 / ((1u32 << b) - 1) as f32;
        b += 1;
    }
    t
};

impl LaneKeys {
    /// Lanes without tracks: one key at stride 1, always "located" (key 0).
    pub(super) const IDLE: LaneKeys = LaneKeys {
        inv: [Vec4::ZERO; 3],
        half: [Vec4::splat(0.5); 3],
        r_min: [Vec4::ZERO; 3],
        r_ext: [Vec4::ONE; 3],
        stride: Vec4::ONE,
        last: Vec4::ZERO,
        bit0: [0; 4],
        per_key: [0; 4],
        mask: [[0; 4]; 3],
        shift: [[0; 4]; 2],
        far_from_end: true,
        ranged: false,
        slow: [false; 4],
    };

    /// Sets lane `lane` from a track's header in a segment;
    /// `data_len` is the data block's size.
    #[inline]
    pub(super) fn set_lane(&mut self, lane: usize, h: &LaneHeader, data_len: usize) {
        let cb = h.comp_bits;
        let per_key = cb[0] as u32 + cb[1] as u32 + cb[2] as u32;
        let slow = h.bits == RAW_BITS || per_key > 57;
        self.slow[lane] = slow;
        let b = if slow { [0; 3] } else { cb };
        for c in 0..3 {
            self.inv[c].as_mut()[lane] = INV[b[c] as usize];
            self.half[c].as_mut()[lane] = if b[c] == 0 { 0.5 } else { 0.0 };
            self.mask[c][lane] = ((1u64 << b[c]) - 1) as u32;
        }
        self.shift[0][lane] = b[0] as u32;
        self.shift[1][lane] = (b[0] + b[1]) as u32;
        self.per_key[lane] = (b[0] + b[1] + b[2]) as u32;
        let end = h.keys_at as usize + (h.key_count as usize * per_key as usize).div_ceil(8);
        // (Idle lanes read the block's first 8 bytes; slow lanes read nothing here.)
        self.far_from_end &= end + 8 <= data_len && data_len >= 8 && end < 1 << 31;
        if h.ranged {
            self.ranged = true;
        }
        for c in 0..3 {
            // Without a sub-range: r_min 0, r_extent 1, so `0 + 1 × x` is `x` exactly.
            let (lo, ext) = if h.ranged {
                (h.range[c], h.range[3 + c])
            } else {
                (0, 255)
            };
            self.r_min[c].as_mut()[lane] = BY_255[lo as usize];
            self.r_ext[c].as_mut()[lane] = BY_255[ext as usize];
        }
        self.bit0[lane] = h.keys_at * 8;
        self.stride.as_mut()[lane] = h.stride as f32;
        self.last.as_mut()[lane] = (h.key_count - 1) as f32;
    }
}

/// Lanes of `v` (exact integers in `[0, 2^31)`) as integers.
#[inline(always)]
pub(super) fn to_u32(v: Vec4) -> [u32; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128i, _mm_cvttps_epi32};
        // SAFETY: SSE2 is part of every x86_64 CPU (the target's baseline); `__m128i` and
        // `[u32; 4]` are 16 plain bytes.
        unsafe { std::mem::transmute::<__m128i, [u32; 4]>(_mm_cvttps_epi32(v.into())) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        v.to_array().map(|x| x as u32)
    }
}

/// Four `u32`s below 2^24 as exact `f32`s (as the reference converts).
#[inline(always)]
fn to_vec4(q: [u32; 4]) -> Vec4 {
    glam::UVec4::from_array(q).as_ivec4().as_vec4()
}

/// The quantized components of keys `key` (exact integers in `f32`) of the four lanes.
#[inline(always)]
fn extract(k: &LaneKeys, data: &[u8], key: Vec4, avx2: bool) -> [Vec4; 3] {
    #[cfg(target_arch = "x86_64")]
    if avx2 && k.far_from_end {
        // SAFETY: the CPU has AVX2 (the caller detected it); every lane's key lies inside
        // its keys, which end at least 8 bytes before `data` does (`far_from_end`).
        return unsafe { extract_avx2(k, data, key) };
    }
    let _ = avx2;
    let key = to_u32(key);
    let mut q = [[0u32; 4]; 3];
    for lane in 0..4 {
        let bit = k.bit0[lane] as usize + (key[lane] * k.per_key[lane]) as usize;
        let word = read_u64(data, bit >> 3) >> (bit & 7);
        q[0][lane] = (word as u32) & k.mask[0][lane];
        q[1][lane] = ((word >> k.shift[0][lane]) as u32) & k.mask[1][lane];
        q[2][lane] = ((word >> k.shift[1][lane]) as u32) & k.mask[2][lane];
    }
    q.map(to_vec4)
}

/// [`extract`] with AVX2: the four 64-bit words in one gather, the components by
/// per-lane shifts and masks.
///
/// # Safety
/// The CPU must support AVX2; each lane's word (8 bytes at its key's byte) must lie inside
/// `data`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn extract_avx2(k: &LaneKeys, data: &[u8], key: Vec4) -> [Vec4; 3] {
    use std::arch::x86_64::*;
    let load = |x: &[u32; 4]| _mm_loadu_si128(x.as_ptr().cast());
    let bit = _mm_add_epi32(
        load(&k.bit0),
        _mm_mullo_epi32(_mm_cvttps_epi32(key.into()), load(&k.per_key)),
    );
    let byte = _mm_srli_epi32::<3>(bit);
    let words = _mm256_i32gather_epi64::<1>(data.as_ptr().cast(), byte);
    let words = _mm256_srlv_epi64(
        words,
        _mm256_cvtepu32_epi64(_mm_and_si128(bit, _mm_set1_epi32(7))),
    );
    // The low 32 bits of each 64-bit lane, packed.
    let low = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    let component = |shift: Option<&[u32; 4]>, mask: &[u32; 4]| {
        let w = match shift {
            Some(s) => _mm256_srlv_epi64(words, _mm256_cvtepu32_epi64(load(s))),
            None => words,
        };
        let q = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(w, low));
        Vec4::from(_mm_cvtepi32_ps(_mm_and_si128(q, load(mask))))
    };
    [
        component(None, &k.mask[0]),
        component(Some(&k.shift[0]), &k.mask[1]),
        component(Some(&k.shift[1]), &k.mask[2]),
    ]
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
pub(super) fn decode4(
    c: &LaneConstants,
    k: &LaneKeys,
    data: &[u8],
    key: Vec4,
    avx2: bool,
) -> [Vec4; 4] {
    let q = extract(k, data, key, avx2);
    let mut v = [Vec4::ZERO; 3];
    for i in 0..3 {
        let q = q[i];
        let mut x = q * k.inv[i] + k.half[i];
        if k.ranged {
            x = k.r_min[i] + k.r_ext[i] * x;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 extraction against the scalar one, on random bit widths, sub-ranges,
    /// offsets and keys (where the CPU has AVX2; elsewhere the scalar path is the only one).
    #[test]
    fn avx2_extraction_matches_the_scalar_one() {
        if crate::soa::SimdLevel::cpu_best() != crate::soa::SimdLevel::Avx2Fma {
            return;
        }
        let mut seed = 0x2545_F491u32;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        let data: Vec<u8> = (0..4096).map(|_| next() as u8).collect();
        for _ in 0..2000 {
            let mut k = LaneKeys::IDLE;
            for lane in 0..4 {
                let comp_bits = [0, 1, 2].map(|_| (next() % 20) as u8);
                let key_count = 1 + (next() % 17) as u16;
                let h = LaneHeader {
                    keys_at: next() % 3000,
                    key_count,
                    stride: 1,
                    bits: comp_bits.iter().copied().max().unwrap(),
                    comp_bits,
                    adaptive: true,
                    ranged: false,
                    range: [0; 6],
                };
                k.set_lane(lane, &h, data.len());
            }
            assert!(k.far_from_end);
            let key =
                Vec4::from_array([0, 1, 2, 3].map(|l| (next() % (k.last[l] as u32 + 1)) as f32));
            // SAFETY: AVX2 checked above; keys inside their tracks, far from the end.
            let fast = unsafe { extract_avx2(&k, &data, key) };
            let plain = extract(&k, &data, key, false);
            for c in 0..3 {
                assert_eq!(
                    fast[c].to_array().map(f32::to_bits),
                    plain[c].to_array().map(f32::to_bits)
                );
            }
        }
    }
}
