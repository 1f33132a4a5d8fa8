//! AVX2 + FMA versions of the affine products (x86_64 only; callers check
//! [`SimdLevel::detect`](super::SimdLevel::detect) first).
//!
//! A 256-bit register holds two matrix columns; `P · L` takes six in-lane broadcasts and six
//! fused multiply-adds for the four columns, where SSE2 takes twelve shuffles, twelve
//! multiplies and nine adds. Every helper carries the target features itself (rather than
//! being a closure), so that it inlines into its AVX2 callers.

use super::pose::SoaTransform;
use glam::{Mat4, Vec4};
use std::arch::x86_64::*;

/// Columns `(lo, hi)` in one register.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn pair(lo: Vec4, hi: Vec4) -> __m256 {
    _mm256_insertf128_ps(_mm256_castps128_ps256(lo.into()), hi.into(), 1)
}

/// `px·c.x + py·c.y + pz·c.z` for the two columns in `c`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn linear_part(px: __m256, py: __m256, pz: __m256, c: __m256) -> __m256 {
    let x = _mm256_permute_ps(c, 0b00_00_00_00);
    let y = _mm256_permute_ps(c, 0b01_01_01_01);
    let z = _mm256_permute_ps(c, 0b10_10_10_10);
    _mm256_fmadd_ps(px, x, _mm256_fmadd_ps(py, y, _mm256_mul_ps(pz, z)))
}

/// `p · (c01 c23)` for affine matrices (last rows 0, 0, 0, 1), written to `out`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn mul_affine_avx(p: &Mat4, c01: __m256, c23: __m256, out: &mut Mat4) {
    let px = pair(p.x_axis, p.x_axis);
    let py = pair(p.y_axis, p.y_axis);
    let pz = pair(p.z_axis, p.z_axis);
    let o01 = linear_part(px, py, pz, c01);
    // The translation column adds p's; the third column adds nothing.
    let o23 = _mm256_add_ps(linear_part(px, py, pz, c23), pair(Vec4::ZERO, p.w_axis));
    let dst: &mut [f32; 16] = out.as_mut();
    _mm256_storeu_ps(dst.as_mut_ptr(), o01);
    _mm256_storeu_ps(dst.as_mut_ptr().add(8), o23);
}

/// Loads a matrix's columns as two pairs.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load_pairs(m: &Mat4) -> (__m256, __m256) {
    let src: &[f32; 16] = m.as_ref();
    (
        _mm256_loadu_ps(src.as_ptr()),
        _mm256_loadu_ps(src.as_ptr().add(8)),
    )
}

/// [`super::affine_palette_kernel`] with AVX2 + FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA. (Indexing is checked: a bad joint panics.)
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn affine_palette_avx(
    joints: &[u32],
    inverse_bind: &[Mat4],
    model: &[Mat4],
    palette: &mut [Mat4],
) {
    for ((out, &j), ibm) in palette.iter_mut().zip(joints).zip(inverse_bind) {
        let (c01, c23) = load_pairs(ibm);
        mul_affine_avx(&model[j as usize], c01, c23, out);
    }
}

/// `SoaTransform` fields as `f32` offsets: translation x, y, z, rotation x, y, z, w, scale
/// x, y, z, four lanes each (`#[repr(C)]` of ten `Vec4`s, no padding).
const FIELDS: usize = 10;
const _: () = assert!(std::mem::size_of::<SoaTransform>() == FIELDS * 16);

/// Field `k` of groups `g` (low half) and `g + 1` (high half).
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load_field_pair(pair: &[SoaTransform], k: usize) -> __m256 {
    let base = pair.as_ptr().cast::<f32>();
    _mm256_loadu2_m128(base.add(4 * FIELDS + 4 * k), base.add(4 * k))
}

#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn store_field_pair(pair: &mut [SoaTransform], k: usize, v: __m256) {
    let base = pair.as_mut_ptr().cast::<f32>();
    _mm256_storeu2_m128(base.add(4 * FIELDS + 4 * k), base.add(4 * k), v);
}

/// [`super::lerp_soa_kernel`] on pairs of groups, eight joints per instruction: the same
/// steps with fused multiply-adds, and the rotations scaled by one reciprocal of their
/// length (rounding differs from the baseline's division by a few ulps).
///
/// # Safety
/// The CPU must support AVX2 and FMA; `a`, `b` and `out` hold the same even number of
/// groups.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn lerp_pairs_avx(
    a: &[SoaTransform],
    b: &[SoaTransform],
    weight_b: f32,
    out: &mut [SoaTransform],
) {
    let (wa, wb) = (_mm256_set1_ps(1.0 - weight_b), _mm256_set1_ps(weight_b));
    let sign = _mm256_set1_ps(-0.0);
    let one = _mm256_set1_ps(1.0);
    for ((x, y), o) in a
        .chunks_exact(2)
        .zip(b.chunks_exact(2))
        .zip(out.chunks_exact_mut(2))
    {
        let lerp = |k: usize| {
            _mm256_fmadd_ps(
                load_field_pair(y, k),
                wb,
                _mm256_mul_ps(load_field_pair(x, k), wa),
            )
        };
        for k in [0, 1, 2, 7, 8, 9] {
            store_field_pair(o, k, lerp(k));
        }
        let qa = [3, 4, 5, 6].map(|k| load_field_pair(x, k));
        let qb = [3, 4, 5, 6].map(|k| load_field_pair(y, k));
        let dot = |p: &[__m256; 4], q: &[__m256; 4]| {
            _mm256_add_ps(
                _mm256_fmadd_ps(p[0], q[0], _mm256_mul_ps(p[2], q[2])),
                _mm256_fmadd_ps(p[1], q[1], _mm256_mul_ps(p[3], q[3])),
            )
        };
        // Flip b into a's hemisphere by the dot product's sign bit.
        let flip = _mm256_and_ps(dot(&qa, &qb), sign);
        let q: [__m256; 4] = std::array::from_fn(|c| {
            _mm256_fmadd_ps(_mm256_xor_ps(qb[c], flip), wb, _mm256_mul_ps(qa[c], wa))
        });
        let len = _mm256_sqrt_ps(dot(&q, &q));
        let inv = _mm256_div_ps(one, len);
        let ok = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(len, _mm256_set1_ps(1e-12)),
            _mm256_cmp_ps::<_CMP_LT_OQ>(len, _mm256_set1_ps(f32::INFINITY)),
        );
        for (c, v) in q.iter().enumerate() {
            store_field_pair(o, 3 + c, _mm256_mul_ps(*v, inv));
        }
        if _mm256_movemask_ps(ok) != 0xFF {
            // Degenerate lanes keep a's rotation, as the scalar blend does.
            degenerate_pair(x, o, _mm256_movemask_ps(ok));
        }
    }
}

#[cold]
fn degenerate_pair(a: &[SoaTransform], out: &mut [SoaTransform], ok_mask: i32) {
    for lane in 0..8 {
        if ok_mask & (1 << lane) == 0 {
            let (g, i) = (lane / 4, lane % 4);
            out[g].rotation.set_lane(i, a[g].rotation.lane(i));
        }
    }
}

/// One group's local matrices in column pairs: `a[r]` holds row `r` of columns 0 and 1
/// (low half: column 0 of the four joints, high half: column 1), `b[r]` of columns 2 and 3
/// (the translation).
struct GroupPairs {
    a: [__m256; 3],
    b: [__m256; 3],
}

/// `v` unchanged, through an empty `asm!` the compiler cannot see into: a group's column
/// pairs are built once, instead of being rebuilt (insert + broadcast) at every use.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn opaque(mut v: __m256) -> __m256 {
    std::arch::asm!("/* {0} */", inout(ymm_reg) v, options(pure, nomem, nostack, preserves_flags));
    v
}

/// `(lo | lo)`, as one `vinsertf128` (1-cycle latency; left to itself the compiler picks a
/// lane-crossing permute).
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn dup_low(v: __m256) -> __m256 {
    let o;
    std::arch::asm!(
        "vinsertf128 {o}, {v}, {v:x}, 1",
        o = lateout(ymm_reg) o,
        v = in(ymm_reg) v,
        options(pure, nomem, nostack, preserves_flags)
    );
    o
}

/// The four local matrices of `t` (`T · R · S`, glam's quaternion → matrix with the scale
/// folded into fused multiply-adds), as column pairs.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn group_pairs(t: &SoaTransform) -> GroupPairs {
    let v = |v: Vec4| -> __m128 { v.into() };
    let q = &t.rotation;
    let (x, y, z, w) = (v(q.x), v(q.y), v(q.z), v(q.w));
    let (x2, y2, z2) = (_mm_add_ps(x, x), _mm_add_ps(y, y), _mm_add_ps(z, z));
    let (xx, yy, zz) = (_mm_mul_ps(x, x2), _mm_mul_ps(y, y2), _mm_mul_ps(z, z2));
    let (xy, xz, yz) = (_mm_mul_ps(x, y2), _mm_mul_ps(x, z2), _mm_mul_ps(y, z2));
    let (sx, sy, sz) = (v(t.scale.x), v(t.scale.y), v(t.scale.z));
    // (1 − (a + b))·s, (c + a·b)·s and (c − a·b)·s.
    let diag = |a, b, s| _mm_fnmadd_ps(_mm_add_ps(a, b), s, s);
    let plus = |a, b, c, s| _mm_mul_ps(_mm_fmadd_ps(a, b, c), s);
    let minus = |a, b, c, s| _mm_mul_ps(_mm_fnmadd_ps(a, b, c), s);
    let tr = &t.translation;
    let p = |lo: __m128, hi: __m128| opaque(_mm256_set_m128(hi, lo));
    GroupPairs {
        a: [
            p(diag(yy, zz, sx), minus(w, z2, xy, sy)),
            p(plus(w, z2, xy, sx), diag(xx, zz, sy)),
            p(minus(w, y2, xz, sx), plus(w, x2, yz, sy)),
        ],
        b: [
            p(plus(w, y2, xz, sz), v(tr.x)),
            p(minus(w, x2, yz, sz), v(tr.y)),
            p(diag(xx, yy, sz), v(tr.z)),
        ],
    }
}

/// `parent · local` for joint `$j`, lane `$imm & 3` of group `$g` (`$imm` is that lane's
/// in-lane broadcast pattern): the parent's columns duplicated across both halves, six
/// broadcasts of the local elements, six fused multiply-adds. `$prev` holds the previous
/// joint's model matrix as two column pairs and becomes `$j`'s. (A macro: a helper
/// function with its own target features does not inline eight times.)
macro_rules! joint_avx {
    ($imm:literal, $j:expr, $p:expr, $g:expr, $root:expr, $output:expr, $prev:expr) => {{
        let (j, p, g, output): (usize, u32, &GroupPairs, &mut [Mat4]) = ($j, $p, $g, $output);
        // Usually the previous joint (depth-first order): from registers, not through a
        // store and a reload.
        let (p01, p23) = if p as usize + 1 == j {
            $prev
        } else if p == crate::skeleton::NO_PARENT {
            $root
        } else {
            load_pairs(&output[p as usize])
        };
        let px = dup_low(p01);
        let py = _mm256_permute2f128_ps::<0x11>(p01, p01);
        let pz = dup_low(p23);
        let pw = _mm256_blend_ps::<0xF0>(_mm256_setzero_ps(), p23);
        let b = |h: __m256| _mm256_permute_ps::<$imm>(h);
        let c01 = _mm256_fmadd_ps(
            pz,
            b(g.a[2]),
            _mm256_fmadd_ps(py, b(g.a[1]), _mm256_mul_ps(px, b(g.a[0]))),
        );
        let c23 = _mm256_fmadd_ps(
            pz,
            b(g.b[2]),
            _mm256_fmadd_ps(py, b(g.b[1]), _mm256_fmadd_ps(px, b(g.b[0]), pw)),
        );
        let dst: &mut [f32; 16] = output[j].as_mut();
        _mm256_storeu_ps(dst.as_mut_ptr(), c01);
        _mm256_storeu_ps(dst.as_mut_ptr().add(8), c23);
        $prev = (c01, c23);
    }};
}

/// [`super::soa_local_to_model`] with AVX2 + FMA: each group's local matrices in column
/// pairs, then per joint the affine product with its parent two columns per instruction.
/// The parent is the previous joint (kept in registers) for most joints of a depth-first
/// skeleton; any other is reloaded with the stores' own width, so store-to-load forwarding
/// applies. Roots take `root` as their parent (for an affine `root`, the baseline's 4×4
/// product). Fused multiply-adds round differently from the baseline (within 1e-6
/// relative in the tests).
///
/// # Safety
/// The CPU must support AVX2 and FMA. (Indexing is checked: short buffers or bad parents
/// panic.)
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn local_to_model_avx(
    parents: &[u32],
    local: &[SoaTransform],
    root: Mat4,
    output: &mut [Mat4],
) {
    let n = parents.len();
    let output = &mut output[..n];
    let local = &local[..n.div_ceil(4)];
    let root = load_pairs(&root);
    let mut prev = root;
    let full = n / 4;
    for (gi, t) in local.iter().enumerate() {
        let g = group_pairs(t);
        let j = 4 * gi;
        if gi < full {
            // One bounds check for the group's four parents.
            let pg: [u32; 4] = parents[j..j + 4].try_into().expect("four parents");
            joint_avx!(0x00, j, pg[0], &g, root, output, prev);
            joint_avx!(0x55, j + 1, pg[1], &g, root, output, prev);
            joint_avx!(0xAA, j + 2, pg[2], &g, root, output, prev);
            joint_avx!(0xFF, j + 3, pg[3], &g, root, output, prev);
        } else {
            // The last, partial group: one to three joints.
            joint_avx!(0x00, j, parents[j], &g, root, output, prev);
            if j + 1 < n {
                joint_avx!(0x55, j + 1, parents[j + 1], &g, root, output, prev);
            }
            if j + 2 < n {
                joint_avx!(0xAA, j + 2, parents[j + 2], &g, root, output, prev);
            }
        }
    }
}
