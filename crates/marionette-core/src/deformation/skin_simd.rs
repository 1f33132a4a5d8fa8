//! Fast linear-blend skinning: a prepared, caller-owned layout of the influences
//! ([`SkinningStreams`]) and SIMD kernels over it.
//!
//! The math is that of [`skin_vertices`](crate::skin::skin_vertices), which stays the
//! reference: per vertex the blended matrix `B = Σ wᵢ · palette[jᵢ]` (influences up to the
//! first zero weight), the position `B · (p, 1)` and the normal `cof(B₃ₓ₃) · n`, negated
//! where `det(B₃ₓ₃) < 0`, normalized with `normalize_or_zero` semantics (a zero, tiny or
//! non-finite result gives `(0, 0, 0)`). Only the upper three rows of each palette matrix
//! are read (palette matrices are affine; the reference drops the fourth row too).
//!
//! # Layout
//!
//! Vertices are cut into *blocks* of at most [`LANES`] consecutive vertices, in their
//! original order, so a block's positions and normals are read and written as contiguous
//! runs and no permutation is needed. A block lists each distinct joint its vertices use
//! once (a *term*), with one weight per lane: the vertex's weight for that joint, or 0. The
//! kernel blends `B = Σ_terms W_t ⊙ broadcast(palette[j_t])` in structure-of-arrays form,
//! one lane per vertex: every matrix element is a broadcast load, no gathers, no
//! transposes. Neighbouring vertices mostly share joints (on ozz's `arnaud.glb`, 3,934
//! vertices use 3.4 distinct joints per 8), so this costs little more than blending each
//! vertex's own influences. Block boundaries are chosen at build time by dynamic
//! programming to minimise an operation-count estimate; a block whose vertices all follow
//! one joint with weight exactly 1 is *rigid* and skips the blend.
//!
//! Blocks do not run in vertex order but in *groups* (built once, see `schedule`): the
//! short blocks (fewer than [`LANES`] vertices) in vertex order, then the full blocks
//! by kind — rigid, then exactly 1, 2, … 8 terms, each a kernel variant with the term
//! loop unrolled, then more terms by count — then the last blocks, whose lanes would run
//! past the buffers. Within a group the term loop has a constant trip count, so the
//! branch that ends it no longer mispredicts once per block. Every block stores all
//! [`LANES`] lanes; a short block's extra lanes land on the vertices of the blocks after
//! it, which run later (short blocks first, in order), and full blocks write only their
//! own vertices, so their order is free.
//!
//! # Results
//!
//! Summation order and fused multiply-adds differ from the reference, so results agree
//! with it to rounding, not bit for bit: the tests hold every component within
//! `1e-6 · max(1, ‖reference‖)` (the reference vector's length: a component's rounding is
//! on the scale of the whole vector). Differences in kind:
//! - a block blends every joint any of its vertices uses, with weight 0 for the others,
//!   so a non-finite palette matrix (which the reference spreads only to the vertices that
//!   use it) also turns the other vertices of its blocks to NaN. Palettes are expected to
//!   be finite;
//! - the AVX2 kernel normalizes with the `rsqrt` estimate and one Newton step (about 2e-7
//!   relative), and gives zero for normals shorter than 1.1e-19 before normalization
//!   (only degenerate matrices make them), where the reference still normalizes.
//!
//! # Kernels
//!
//! [`SkinKernel`]: AVX2+FMA (8 lanes in one `__m256`), chosen at run time with
//! `is_x86_feature_detected!`; SSE2 (two `__m128`, x86-64's baseline, exact `1/√` like the
//! reference); and a portable kernel over two `glam::Vec4` for other targets. All share
//! one generic block kernel, so they compute the same expressions.
//!
//! Per block and term the blend is 12 broadcast loads and 12 FMAs; the positions are 9
//! FMAs, the normals' cofactor products 24, the normalization about 16 operations, and
//! loading/storing each 8 × 3 stream 3 loads or stores and 9 shuffles/blends.
//!
//! # Figures
//!
//! ozz's `arnaud.glb` (3,934 vertices, 1–5 influences, mean 1.96): 506 blocks (134
//! rigid, 75 short), 1,539 terms. On the 2-core AMD EPYC (Zen 4) VM, positions +
//! normals, best of 5 alternated runs of `examples/skin_counts` (noisy, ±10 %):
//! AVX2+FMA 2.8–3.0 ns/vertex (vertex order: 2.9–3.2), SSE2 7.0 (vertex order: 8.0);
//! positions only 1.55–1.65 (1.72–1.9). Instructions (cachegrind): 31.8 per vertex
//! (vertex order: 38.5). Tried and not kept (no measurable gain): 2 or 8 blocks per
//! pass instead of 4; handing the blended 3×3 to a separate normals pass; one 16-byte
//! broadcast and 3 in-lane shuffles per palette column instead of 12 scalar broadcasts;
//! `vpbroadcastd` instead of `vbroadcastss`. Replacing the blend's 12 palette
//! broadcasts per term by a register value (a wrong result, as an experiment) gives
//! 2.0 ns/vertex: the remaining cost is the blend's operation count, one broadcast and
//! one FMA per matrix element per term, on FP pipes shared with the rest.

use crate::local_to_model::{check_len, JobError};
use crate::mesh::Influences;
use glam::{Mat4, Vec3};

/// Vertices per block: lanes of the kernels.
pub const LANES: usize = 8;

// The kernels read palettes as 16 column-major `f32` per matrix and vertices as 3 `f32`.
const _: () = assert!(std::mem::size_of::<Mat4>() == 64 && std::mem::size_of::<Vec3>() == 12);

/// One weight per lane of a block, aligned for one vector load.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
struct LaneWeights([f32; LANES]);

/// Vertices `start .. start + len` (`1 ≤ len ≤ LANES`) and their terms
/// `first_term .. first_term + terms` in [`SkinningStreams`]' term arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Block {
    start: usize,
    first_term: usize,
    terms: u16,
    len: u8,
    /// One term, weight exactly 1 on every vertex: `B` is that palette matrix.
    rigid: bool,
}

/// Most terms a block may have to run in a [`GroupKind::Terms`] group (a kernel variant
/// with the term loop unrolled); blocks with more run in [`GroupKind::Mixed`] groups.
const MAX_UNROLLED_TERMS: u16 = 8;

/// How the blocks of a [`Group`] are run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum GroupKind {
    /// Full-width stores, a loop over each block's terms, whatever their count.
    Mixed,
    /// Full-width stores, rigid blocks (no blend).
    Rigid,
    /// Full-width stores, every block with exactly this many terms (`1 ..=
    /// MAX_UNROLLED_TERMS`), not rigid.
    Terms(u16),
    /// The last blocks, whose `LANES` lanes would run past the buffers: through stack
    /// copies, writing only the blocks' own vertices.
    Tail,
}

/// Blocks `start .. end` of [`SkinningStreams`]' block array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Group {
    kind: GroupKind,
    start: usize,
    end: usize,
}

/// The run order of `blocks` (a tiling of `0 .. n` in increasing `start` order) and its
/// groups.
///
/// Full-width stores write `LANES` vertices whatever a block's `len`: the lanes past `len`
/// (zero weights, garbage results) land on the vertices of the blocks that follow, which
/// must therefore run later. So: first the *short* blocks (`len < LANES`, lanes inside
/// the buffers) in increasing `start` order, one [`GroupKind::Mixed`] group; then the
/// *full* blocks (`len == LANES`, which write only their own vertices) in any order —
/// grouped by kind and term count, so the kernel's term loop has a constant trip count
/// within a group (no branch mispredictions, unrolled), increasing `start` within each
/// group; last the [`GroupKind::Tail`] blocks, which write exactly their own vertices.
fn schedule(n: usize, blocks: Vec<Block>) -> (Vec<Block>, Vec<Group>) {
    let kind = |b: &Block| {
        if b.start + LANES > n {
            GroupKind::Tail
        } else if usize::from(b.len) < LANES {
            GroupKind::Mixed
        } else if b.rigid {
            GroupKind::Rigid
        } else if b.terms <= MAX_UNROLLED_TERMS {
            GroupKind::Terms(b.terms)
        } else {
            GroupKind::Mixed
        }
    };
    // Run order: short, rigid, 1 ..= MAX_UNROLLED_TERMS terms, more terms (by count, so
    // the loop's trip count repeats), tail.
    let rank = |b: &Block| match kind(b) {
        GroupKind::Mixed if usize::from(b.len) < LANES => (0, 0),
        GroupKind::Rigid => (1, 0),
        GroupKind::Terms(t) => (2, t),
        GroupKind::Mixed => (3, b.terms),
        GroupKind::Tail => (4, 0),
    };
    let mut blocks = blocks;
    // Stable: increasing `start` within a rank.
    blocks.sort_by_key(rank);
    let mut groups: Vec<Group> = Vec::new();
    for (i, b) in blocks.iter().enumerate() {
        let k = kind(b);
        match groups.last_mut() {
            Some(g) if g.kind == k => g.end = i + 1,
            _ => groups.push(Group {
                kind: k,
                start: i,
                end: i + 1,
            }),
        }
    }
    (blocks, groups)
}

/// Influences re-laid for the fast skinning kernels; built once per primitive with
/// [`SkinningStreams::new`], then used every frame by [`SkinningStreams::skin`] (or
/// [`skin_vertices_fast`]). Caller-owned; skinning borrows it and allocates nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct SkinningStreams {
    vertex_count: usize,
    /// Tiling `0 .. vertex_count`, in the order the kernel runs them (see [`Group`]).
    blocks: Vec<Block>,
    /// Consecutive runs of `blocks` that one kernel variant runs, in order.
    groups: Vec<Group>,
    /// Palette index of each term.
    term_joints: Vec<u32>,
    /// Lane weights of each term.
    term_weights: Vec<LaneWeights>,
    /// Largest palette index of any term: the palette must be longer.
    max_joint: Option<u32>,
}

// Build-time cost model (vector operations on the multiply/FMA pipes per block): the
// position and normal math, plus one FMA per matrix element (12) per term.
const BLOCK_COST: u64 = 39;
const TERM_COST: u64 = 12;
const RIGID_COST: u64 = 39;

impl SkinningStreams {
    /// Prepares `influences` for the fast kernels.
    ///
    /// Each vertex uses its influences up to the first zero weight, as the reference
    /// kernel does (`Influences::new` sorts weights in decreasing order). A joint listed
    /// twice by one vertex gets the sum of its weights.
    #[must_use]
    pub fn new(influences: &Influences) -> Self {
        let n = influences.vertex_count();
        let k = influences.per_vertex;
        let vertex = |v: usize| {
            let js = &influences.joints[v * k..(v + 1) * k];
            let ws = &influences.weights[v * k..(v + 1) * k];
            js.iter()
                .zip(ws)
                .take_while(|(_, &w)| w != 0.0)
                .map(|(&j, &w)| (j, w))
        };
        // A vertex can be in a rigid block: exactly one influence, of weight 1.
        let unit: Vec<Option<u16>> = (0..n)
            .map(|v| {
                let mut it = vertex(v);
                match (it.next(), it.next()) {
                    (Some((j, 1.0)), None) => Some(j),
                    _ => None,
                }
            })
            .collect();

        // best[e]: cheapest tiling of vertices 0..e; from[e]: start of its last block.
        let mut best = vec![u64::MAX; n + 1];
        let mut from = vec![0usize; n + 1];
        best[0] = 0;
        let mut distinct: Vec<u16> = Vec::with_capacity(LANES * k);
        for e in 1..=n {
            distinct.clear();
            let mut all_unit = true;
            for len in 1..=LANES.min(e) {
                let s = e - len;
                for (j, _) in vertex(s) {
                    if !distinct.contains(&j) {
                        distinct.push(j);
                    }
                }
                all_unit &= unit[s].is_some();
                let rigid = all_unit && distinct.len() == 1;
                let cost = if rigid {
                    RIGID_COST
                } else {
                    BLOCK_COST + TERM_COST * distinct.len() as u64
                };
                let c = best[s] + cost;
                if c < best[e] {
                    best[e] = c;
                    from[e] = s;
                }
            }
        }
        let mut bounds = Vec::new();
        let mut e = n;
        while e > 0 {
            bounds.push((from[e], e));
            e = from[e];
        }
        bounds.reverse();

        let mut blocks = Vec::with_capacity(bounds.len());
        let mut term_joints = Vec::new();
        let mut term_weights: Vec<LaneWeights> = Vec::new();
        for (s, e) in bounds {
            let first_term = term_joints.len();
            for (lane, v) in (s..e).enumerate() {
                for (j, w) in vertex(v) {
                    let t = match term_joints[first_term..]
                        .iter()
                        .position(|&t| t == j as u32)
                    {
                        Some(t) => first_term + t,
                        None => {
                            term_joints.push(u32::from(j));
                            term_weights.push(LaneWeights::default());
                            term_joints.len() - 1
                        }
                    };
                    term_weights[t].0[lane] += w;
                }
            }
            let terms = term_joints.len() - first_term;
            let rigid = terms == 1 && (s..e).all(|v| unit[v].is_some());
            blocks.push(Block {
                start: s,
                first_term,
                // At most LANES · per_vertex terms; more than u16 only for absurd `per_vertex`.
                terms: u16::try_from(terms).expect("fewer than 65,536 joints per block"),
                len: (e - s) as u8,
                rigid,
            });
        }
        let (blocks, groups) = schedule(n, blocks);
        let max_joint = term_joints.iter().copied().max();
        SkinningStreams {
            vertex_count: n,
            blocks,
            groups,
            term_joints,
            term_weights,
            max_joint,
        }
    }

    /// Number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// Number of blocks (of at most [`LANES`] vertices).
    #[must_use]
    pub fn block_count(&self) -> usize {
        self.blocks.len()
    }

    /// Number of (block, joint) terms: the blend costs one vector FMA per matrix element
    /// (12) per term.
    #[must_use]
    pub fn term_count(&self) -> usize {
        self.term_joints.len()
    }

    /// Number of rigid blocks (one joint, weight 1: no blend).
    #[must_use]
    pub fn rigid_block_count(&self) -> usize {
        self.blocks.iter().filter(|b| b.rigid).count()
    }

    /// Linear-blend skinning of positions and (optionally) normals, as
    /// [`skin_vertices`](crate::skin::skin_vertices) computes them (see the module
    /// documentation for how closely), with the best kernel this CPU has
    /// ([`SkinKernel::detect`]).
    ///
    /// Inputs are bind-space, outputs in the palette's space (model space), both in the
    /// original vertex order. Normals are skinned only when both `normals` and
    /// `out_normals` are given; they come out normalized. Output slices may be longer than
    /// the vertex count (the rest is left alone). Nothing is allocated.
    ///
    /// # Errors
    /// [`JobError`] when `positions` does not have one entry per prepared vertex, an
    /// output or the normals are too short, the palette is empty, or a weighted joint is
    /// past the palette.
    pub fn skin(
        &self,
        palette: &[Mat4],
        positions: &[Vec3],
        normals: Option<&[Vec3]>,
        out_positions: &mut [Vec3],
        out_normals: Option<&mut [Vec3]>,
    ) -> Result<(), JobError> {
        self.skin_with(
            SkinKernel::detect(),
            palette,
            positions,
            normals,
            out_positions,
            out_normals,
        )
    }

    /// [`SkinningStreams::skin`] with a chosen kernel (for tests and comparisons).
    ///
    /// # Errors
    /// As [`SkinningStreams::skin`], and [`JobError::Invalid`] when this CPU lacks the
    /// kernel's instructions.
    pub fn skin_with(
        &self,
        kernel: SkinKernel,
        palette: &[Mat4],
        positions: &[Vec3],
        normals: Option<&[Vec3]>,
        out_positions: &mut [Vec3],
        out_normals: Option<&mut [Vec3]>,
    ) -> Result<(), JobError> {
        if !kernel.is_available() {
            return Err(JobError::Invalid {
                what: "skinning kernel",
                reason: format!("{} is not supported by this CPU", kernel.name()),
            });
        }
        let n = positions.len();
        if self.vertex_count != n {
            return Err(JobError::Invalid {
                what: "skinning streams",
                reason: format!("{} prepared vertices for {n} positions", self.vertex_count),
            });
        }
        check_len("skinned positions", n, out_positions.len())?;
        if palette.is_empty() {
            return Err(JobError::Invalid {
                what: "skinning palette",
                reason: "is empty".into(),
            });
        }
        if let Some(j) = self.max_joint.filter(|&j| j as usize >= palette.len()) {
            return Err(JobError::Invalid {
                what: "skinning streams",
                reason: format!("joint {j} is past the palette of {}", palette.len()),
            });
        }
        let out_positions = &mut out_positions[..n];
        match (normals, out_normals) {
            (Some(normals), Some(out_normals)) => {
                check_len("skinned normals", n, out_normals.len())?;
                check_len("normals", n, normals.len())?;
                let io = Io {
                    positions,
                    normals: &normals[..n],
                    out_positions,
                    out_normals: &mut out_normals[..n],
                };
                self.dispatch::<true>(kernel, palette, io);
            }
            _ => {
                let io = Io {
                    positions,
                    normals: &[],
                    out_positions,
                    out_normals: &mut [],
                };
                self.dispatch::<false>(kernel, palette, io);
            }
        }
        Ok(())
    }

    /// Runs `kernel`, which `skin_with` checked is available, on validated buffers.
    fn dispatch<const NORMALS: bool>(&self, kernel: SkinKernel, palette: &[Mat4], io: Io<'_>) {
        match kernel {
            #[cfg(target_arch = "x86_64")]
            SkinKernel::Avx2Fma => {
                // SAFETY: available (checked by `skin_with`): this CPU has AVX2 and FMA;
                // the streams and buffers were validated by `skin_with`.
                unsafe { x86::run_avx2::<NORMALS>(self, palette, io) }
            }
            #[cfg(target_arch = "x86_64")]
            SkinKernel::Sse2 => {
                // SAFETY: SSE2 is part of x86-64; the buffers were validated by `skin_with`.
                unsafe { self.run::<x86::Sse, NORMALS>(palette, io) }
            }
            // SAFETY: plain Rust lanes; the buffers were validated by `skin_with`.
            _ => unsafe { self.run::<portable::F8, NORMALS>(palette, io) },
        }
    }

    /// Runs every group in order.
    ///
    /// # Safety
    /// `io.positions` and `io.out_positions` hold `self.vertex_count` vertices, and so do
    /// `io.normals` and `io.out_normals` when `NORMALS`; every term joint is inside
    /// `palette`; `L`'s instructions are supported by this CPU.
    #[inline(always)]
    unsafe fn run<L: Lanes, const NORMALS: bool>(&self, palette: &[Mat4], io: Io<'_>) {
        let p = Ptrs {
            pal: palette.as_ptr().cast::<f32>(),
            pin: io.positions.as_ptr().cast::<f32>(),
            nin: io.normals.as_ptr().cast::<f32>(),
            pout: io.out_positions.as_mut_ptr().cast::<f32>(),
            nout: io.out_normals.as_mut_ptr().cast::<f32>(),
        };
        for g in &self.groups {
            let blocks = &self.blocks[g.start..g.end];
            // SAFETY: forwarded from the caller; the group's kind is that of its blocks
            // (`schedule`): full-width groups hold blocks whose `LANES` lanes are inside
            // the buffers, `Terms(t)` groups blocks of `t` terms, `Rigid` rigid blocks.
            unsafe {
                match g.kind {
                    GroupKind::Rigid => self.run_full::<L, NORMALS, 1, true>(&p, blocks),
                    GroupKind::Terms(1) => self.run_full::<L, NORMALS, 1, false>(&p, blocks),
                    GroupKind::Terms(2) => self.run_full::<L, NORMALS, 2, false>(&p, blocks),
                    GroupKind::Terms(3) => self.run_full::<L, NORMALS, 3, false>(&p, blocks),
                    GroupKind::Terms(4) => self.run_full::<L, NORMALS, 4, false>(&p, blocks),
                    GroupKind::Terms(5) => self.run_full::<L, NORMALS, 5, false>(&p, blocks),
                    GroupKind::Terms(6) => self.run_full::<L, NORMALS, 6, false>(&p, blocks),
                    GroupKind::Terms(7) => self.run_full::<L, NORMALS, 7, false>(&p, blocks),
                    GroupKind::Terms(8) => self.run_full::<L, NORMALS, 8, false>(&p, blocks),
                    GroupKind::Terms(_) | GroupKind::Mixed => {
                        self.run_full::<L, NORMALS, 0, false>(&p, blocks);
                    }
                    GroupKind::Tail => self.run_tail::<L, NORMALS>(&p, blocks),
                }
            }
        }
    }

    /// The blended matrix of block `b`: `T` terms (`0`: `b.terms`), or rigid.
    ///
    /// # Safety
    /// `pal` is the palette, holding every term joint; `b` is one of this streams'
    /// blocks, with `T` terms unless `T == 0`; `L` is supported by this CPU.
    #[inline(always)]
    unsafe fn block_matrix<L: Lanes, const T: usize, const RIGID: bool>(
        &self,
        pal: *const f32,
        b: &Block,
    ) -> [L; 12] {
        let terms = if T == 0 { usize::from(b.terms) } else { T };
        let range = b.first_term..b.first_term + terms;
        // SAFETY: every term joint is inside the palette (caller).
        unsafe {
            blend::<L, RIGID>(
                pal,
                &self.term_joints[range.clone()],
                &self.term_weights[range],
            )
        }
    }

    /// Runs blocks whose `LANES` lanes are all inside the buffers, with full-width
    /// stores. Lanes past a block's `len` read the next blocks' inputs and write outputs
    /// that the next blocks overwrite (they run later: see [`schedule`]).
    ///
    /// # Safety
    /// As [`SkinningStreams::run`] for `p`; `blocks` are this streams' blocks with
    /// `start + LANES ≤ vertex_count`, each with `T` terms unless `T == 0`, each rigid
    /// if `RIGID`.
    #[inline(always)]
    unsafe fn run_full<L: Lanes, const NORMALS: bool, const T: usize, const RIGID: bool>(
        &self,
        p: &Ptrs,
        blocks: &[Block],
    ) {
        // Two passes over each chunk of blocks: the blend, the positions and the normals'
        // cofactor products, then the normalization. Done block after block, each block's
        // whole work is one dependency chain too long for the CPU's window to overlap
        // with the next block's; split, each pass is a run of short independent chains.
        // The passes hand over through a small stack array.
        let mut raw = [[L::zero(); 4]; CHUNK];
        for chunk in blocks.chunks(CHUNK) {
            for (r, b) in raw.iter_mut().zip(chunk) {
                let o = 3 * b.start;
                // SAFETY: lanes `start .. start + LANES` are inside the buffers, which
                // hold `n` vertices of 3 floats (normals given when NORMALS) (caller).
                unsafe {
                    let m = self.block_matrix::<L, T, RIGID>(p.pal, b);
                    positions(&m, p.pin.add(o), p.pout.add(o));
                    if NORMALS {
                        *r = raw_normals(&m, p.nin.add(o));
                    }
                }
            }
            if NORMALS {
                for (r, b) in raw.iter().zip(chunk) {
                    // SAFETY: as above.
                    unsafe { L::store3(p.nout.add(3 * b.start), L::normalize_signed(r)) };
                }
            }
        }
    }

    /// Runs the last blocks through stack copies, so nothing past the buffers is
    /// touched, and only the blocks' own outputs are written.
    ///
    /// # Safety
    /// As [`SkinningStreams::run`] for `p`; `blocks` are this streams' blocks.
    #[inline(always)]
    unsafe fn run_tail<L: Lanes, const NORMALS: bool>(&self, p: &Ptrs, blocks: &[Block]) {
        for b in blocks {
            let len = usize::from(b.len);
            let o = 3 * b.start;
            let mut src = [[Vec3::ZERO; LANES]; 2];
            let mut dst = [[Vec3::ZERO; LANES]; 2];
            // SAFETY: as the caller's; vertices `start .. start + len` are inside the
            // buffers (the blocks tile them), the stack arrays hold LANES ≥ len vertices,
            // and inputs, outputs and stack arrays do not overlap.
            unsafe {
                let m = self.block_matrix::<L, 0, false>(p.pal, b);
                let copy = |from: *const f32, to: *mut Vec3| {
                    std::ptr::copy_nonoverlapping(from, to.cast::<f32>(), 3 * len);
                };
                let back = |from: &[Vec3; LANES], to: *mut f32| {
                    std::ptr::copy_nonoverlapping(from.as_ptr().cast::<f32>(), to, 3 * len);
                };
                copy(p.pin.add(o), src[0].as_mut_ptr());
                positions(&m, src[0].as_ptr().cast(), dst[0].as_mut_ptr().cast());
                back(&dst[0], p.pout.add(o));
                if NORMALS {
                    copy(p.nin.add(o), src[1].as_mut_ptr());
                    let r = raw_normals(&m, src[1].as_ptr().cast());
                    L::store3(dst[1].as_mut_ptr().cast(), L::normalize_signed(&r));
                    back(&dst[1], p.nout.add(o));
                }
            }
        }
    }
}

/// Raw pointers of one skinning call's buffers (see [`Io`]).
struct Ptrs {
    pal: *const f32,
    pin: *const f32,
    nin: *const f32,
    pout: *mut f32,
    nout: *mut f32,
}

/// Blocks per pass of [`SkinningStreams::run`].
const CHUNK: usize = 4;

/// Validated inputs and outputs of one skinning call (normals empty without normals).
struct Io<'a> {
    positions: &'a [Vec3],
    normals: &'a [Vec3],
    out_positions: &'a mut [Vec3],
    out_normals: &'a mut [Vec3],
}

/// [`SkinningStreams::skin`] as a free function, shaped like
/// [`skin_vertices`](crate::skin::skin_vertices) with the prepared streams in place of the
/// influences.
///
/// # Errors
/// As [`SkinningStreams::skin`].
pub fn skin_vertices_fast(
    palette: &[Mat4],
    streams: &SkinningStreams,
    positions: &[Vec3],
    normals: Option<&[Vec3]>,
    out_positions: &mut [Vec3],
    out_normals: Option<&mut [Vec3]>,
) -> Result<(), JobError> {
    streams.skin(palette, positions, normals, out_positions, out_normals)
}

/// The instruction sets a [`SkinningStreams`] kernel can use; all compute the same
/// expressions on the same layout (see the module documentation for how they differ).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SkinKernel {
    /// Plain Rust over `[f32; 8]` lanes, for any target (the compiler vectorizes what it
    /// can).
    Portable,
    /// SSE2 (x86-64's baseline): two 4-lane registers per 8 vertices.
    Sse2,
    /// AVX2 with FMA: one 8-lane register; chosen at run time where the CPU has both.
    Avx2Fma,
}

impl SkinKernel {
    /// Every kernel, slowest first.
    pub const ALL: [SkinKernel; 3] = [SkinKernel::Portable, SkinKernel::Sse2, SkinKernel::Avx2Fma];

    /// The fastest kernel this CPU runs (the feature check is cached by `std`).
    #[must_use]
    pub fn detect() -> SkinKernel {
        if SkinKernel::Avx2Fma.is_available() {
            SkinKernel::Avx2Fma
        } else if SkinKernel::Sse2.is_available() {
            SkinKernel::Sse2
        } else {
            SkinKernel::Portable
        }
    }

    /// Whether this CPU (and target) can run the kernel.
    #[must_use]
    pub fn is_available(self) -> bool {
        match self {
            SkinKernel::Portable => true,
            SkinKernel::Sse2 => cfg!(target_arch = "x86_64"),
            #[cfg(target_arch = "x86_64")]
            SkinKernel::Avx2Fma => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            SkinKernel::Avx2Fma => false,
        }
    }

    /// `"portable"`, `"sse2"` or `"avx2+fma"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            SkinKernel::Portable => "portable",
            SkinKernel::Sse2 => "sse2",
            SkinKernel::Avx2Fma => "avx2+fma",
        }
    }
}

/// Eight `f32` lanes, one vertex each.
///
/// Implementations may use instructions the CPU must support; they are only instantiated
/// by code paths that checked (see `run`'s safety contract).
trait Lanes: Copy {
    fn zero() -> Self;
    /// Loads one lane weight vector.
    fn weights(w: &LaneWeights) -> Self;
    /// `*p` in every lane.
    ///
    /// # Safety
    /// `p` is valid for reading one `f32`.
    unsafe fn splat(p: *const f32) -> Self;
    fn add(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    /// `self · b + c`, fused where the kernel has FMA.
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// `self · b − c`, fused where the kernel has FMA.
    fn mul_sub(self, b: Self, c: Self) -> Self;
    /// `r / |r|` for `raw = [r.x, r.y, r.z, det]`, negated where `det < 0`; `0` where
    /// `1/|r|` is not finite and positive (`normalize_or_zero`).
    fn normalize_signed(raw: &[Self; 4]) -> [Self; 3];
    /// Loads `LANES` consecutive `Vec3`s as x, y, z lanes.
    ///
    /// # Safety
    /// `p` is valid for reading `3 · LANES` floats.
    unsafe fn load3(p: *const f32) -> [Self; 3];
    /// Stores x, y, z lanes as `LANES` consecutive `Vec3`s.
    ///
    /// # Safety
    /// `p` is valid for writing `3 · LANES` floats.
    unsafe fn store3(p: *mut f32, v: [Self; 3]);
}

/// `[f(0), f(1), f(2)]`, unrolled (`array::map` can leave a loop over a stack array).
#[inline(always)]
fn map3<T>(f: impl Fn(usize) -> T) -> [T; 3] {
    [f(0), f(1), f(2)]
}

/// `a × b` on lanes.
#[inline(always)]
fn cross<L: Lanes>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [
        a[1].mul_sub(b[2], a[2].mul(b[1])),
        a[2].mul_sub(b[0], a[0].mul(b[2])),
        a[0].mul_sub(b[1], a[1].mul(b[0])),
    ]
}

/// The blended matrix of one block: `b[3c + r]` is row `r`, column `c` (column-major like
/// `Mat4`; the fourth row is not needed).
///
/// # Safety
/// `palette` points at a palette holding every joint in `joints` (16 floats per matrix);
/// `L` is supported by this CPU.
#[inline(always)]
unsafe fn blend<L: Lanes, const RIGID: bool>(
    palette: *const f32,
    joints: &[u32],
    weights: &[LaneWeights],
) -> [L; 12] {
    let mut b = [L::zero(); 12];
    if RIGID {
        // SAFETY: joints[0] is in the palette (caller), so its 16 floats are readable.
        let m = unsafe { palette.add(joints[0] as usize * 16) };
        for c in 0..4 {
            for r in 0..3 {
                // SAFETY: element (r, c) of that matrix.
                b[3 * c + r] = unsafe { L::splat(m.add(4 * c + r)) };
            }
        }
    } else {
        for (&j, w) in joints.iter().zip(weights) {
            let w = L::weights(w);
            // SAFETY: as above, for each term's joint.
            let m = unsafe { palette.add(j as usize * 16) };
            for c in 0..4 {
                for r in 0..3 {
                    // SAFETY: element (r, c) of that matrix.
                    let e = unsafe { L::splat(m.add(4 * c + r)) };
                    b[3 * c + r] = w.mul_add(e, b[3 * c + r]);
                }
            }
        }
    }
    b
}

/// Transforms one block's `LANES` positions by its blended matrix `b`: `b · (p, 1)`.
///
/// # Safety
/// `input` and `output` are valid for `3 · LANES` floats; `L` is supported by this CPU.
#[inline(always)]
unsafe fn positions<L: Lanes>(b: &[L; 12], input: *const f32, output: *mut f32) {
    // SAFETY: the caller's buffers hold LANES vertices.
    let [px, py, pz] = unsafe { L::load3(input) };
    let pos = map3(|r| b[r].mul_add(px, b[3 + r].mul_add(py, b[6 + r].mul_add(pz, b[9 + r]))));
    // SAFETY: as above.
    unsafe { L::store3(output, pos) };
}

/// One block's normals through the cofactor of `b`'s upper 3×3, not yet normalized, and
/// the determinant: `[r.x, r.y, r.z, det]`.
///
/// # Safety
/// `input` is valid for `3 · LANES` floats; `L` is supported by this CPU.
#[inline(always)]
unsafe fn raw_normals<L: Lanes>(b: &[L; 12], input: *const f32) -> [L; 4] {
    // SAFETY: the caller's buffer holds LANES vertices.
    let [nx, ny, nz] = unsafe { L::load3(input) };
    let a0 = [b[0], b[1], b[2]];
    let a1 = [b[3], b[4], b[5]];
    let a2 = [b[6], b[7], b[8]];
    // cof(A)·n = nx (a1×a2) + ny (a2×a0) + nz (a0×a1) = a1×(nx a2 − nz a0) + ny (a2×a0),
    // and det(A) = a1·(a2×a0): two cross products instead of three.
    let v = map3(|r| a2[r].mul_sub(nx, a0[r].mul(nz)));
    let y = cross(a2, a0);
    let u = cross(a1, v);
    let det = a1[0].mul_add(y[0], a1[1].mul_add(y[1], a1[2].mul(y[2])));
    [
        y[0].mul_add(ny, u[0]),
        y[1].mul_add(ny, u[1]),
        y[2].mul_add(ny, u[2]),
        det,
    ]
}

/// The portable kernel's lanes: two `glam::Vec4`, which glam maps to the target's SIMD
/// (SSE2, NEON, WASM SIMD) or to scalar code.
mod portable {
    use super::{LaneWeights, Lanes, LANES};
    use glam::Vec4;

    #[derive(Clone, Copy)]
    pub(super) struct F8([Vec4; 2]);

    impl F8 {
        #[inline(always)]
        fn map(self, b: Self, f: impl Fn(Vec4, Vec4) -> Vec4) -> Self {
            F8([f(self.0[0], b.0[0]), f(self.0[1], b.0[1])])
        }
    }

    impl Lanes for F8 {
        #[inline(always)]
        fn zero() -> Self {
            F8([Vec4::ZERO; 2])
        }
        #[inline(always)]
        fn weights(w: &LaneWeights) -> Self {
            let w = &w.0;
            F8([
                Vec4::new(w[0], w[1], w[2], w[3]),
                Vec4::new(w[4], w[5], w[6], w[7]),
            ])
        }
        #[inline(always)]
        unsafe fn splat(p: *const f32) -> Self {
            // SAFETY: the caller guarantees `p` is readable.
            F8([Vec4::splat(unsafe { *p }); 2])
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            self.map(b, |x, y| x + y)
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            self.map(b, |x, y| x * y)
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            self.mul(b).add(c)
        }
        #[inline(always)]
        fn mul_sub(self, b: Self, c: Self) -> Self {
            self.mul(b).map(c, |x, y| x - y)
        }
        #[inline(always)]
        fn normalize_signed(raw: &[Self; 4]) -> [Self; 3] {
            let half = |h: usize| {
                let [x, y, z, det] = [raw[0].0[h], raw[1].0[h], raw[2].0[h], raw[3].0[h]];
                let len2 = x * x + y * y + z * z;
                // Exactly as `normalize_or_zero`: 1/√len2, kept where 0 < it < ∞.
                let rcp = Vec4::from_array(len2.to_array().map(|l| 1.0 / l.sqrt()));
                let ok = rcp.cmpgt(Vec4::ZERO) & rcp.cmplt(Vec4::INFINITY);
                let s = Vec4::select(det.cmplt(Vec4::ZERO), -rcp, rcp);
                let scale = |v: Vec4| Vec4::select(ok, v * s, Vec4::ZERO);
                [scale(x), scale(y), scale(z)]
            };
            let (a, b) = (half(0), half(1));
            [F8([a[0], b[0]]), F8([a[1], b[1]]), F8([a[2], b[2]])]
        }
        #[inline(always)]
        unsafe fn load3(p: *const f32) -> [Self; 3] {
            // SAFETY: the caller guarantees 3·LANES readable floats.
            let v = unsafe { &*p.cast::<[f32; 3 * LANES]>() };
            let lanes = |c: usize, h: usize| {
                let o = 12 * h + c;
                Vec4::new(v[o], v[o + 3], v[o + 6], v[o + 9])
            };
            super::map3(|c| F8([lanes(c, 0), lanes(c, 1)]))
        }
        #[inline(always)]
        unsafe fn store3(p: *mut f32, v: [Self; 3]) {
            // SAFETY: the caller guarantees 3·LANES writable floats.
            let out = unsafe { &mut *p.cast::<[f32; 3 * LANES]>() };
            for h in 0..2 {
                let [x, y, z] = [v[0].0[h], v[1].0[h], v[2].0[h]];
                for i in 0..4 {
                    let o = 12 * h + 3 * i;
                    out[o] = x[i];
                    out[o + 1] = y[i];
                    out[o + 2] = z[i];
                }
            }
        }
    }
}

/// The x86-64 kernels: SSE2 (baseline) and AVX2+FMA (chosen at run time).
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Io, LaneWeights, Lanes, SkinningStreams};
    use glam::Mat4;
    use std::arch::x86_64::*;

    /// Eight lanes in one AVX register. Only created inside [`run_avx2`], which runs on
    /// CPUs with AVX2 and FMA; every method is inlined there.
    #[derive(Clone, Copy)]
    pub(super) struct Avx(__m256);

    /// # Safety
    /// The CPU supports AVX2 and FMA; as [`SkinningStreams::run`] otherwise.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn run_avx2<const NORMALS: bool>(
        streams: &SkinningStreams,
        palette: &[Mat4],
        io: Io<'_>,
    ) {
        // SAFETY: forwarded from the caller; AVX2 and FMA are enabled here.
        unsafe { streams.run::<Avx, NORMALS>(palette, io) }
    }

    /// Eight lanes in two SSE registers (SSE2 is part of x86-64, so always available).
    #[derive(Clone, Copy)]
    pub(super) struct Sse([__m128; 2]);

    /// `_mm_shuffle_ps`' immediate: lanes `a[i0], a[i1], b[i2], b[i3]`.
    const fn sh(i0: i32, i1: i32, i2: i32, i3: i32) -> i32 {
        i0 | (i1 << 2) | (i2 << 4) | (i3 << 6)
    }

    impl Sse {
        #[inline(always)]
        fn map(self, b: Self, f: impl Fn(__m128, __m128) -> __m128) -> Self {
            Sse([f(self.0[0], b.0[0]), f(self.0[1], b.0[1])])
        }
    }

    /// Four consecutive `Vec3`s (12 floats at `p`) as x, y, z lanes.
    ///
    /// # Safety
    /// `p` is valid for reading 12 floats.
    #[inline(always)]
    unsafe fn load3x4(p: *const f32) -> [__m128; 3] {
        // SAFETY: 12 readable floats (caller); SSE2 is baseline on x86-64.
        unsafe {
            // m0 = x0 y0 z0 x1, m1 = y1 z1 x2 y2, m2 = z2 x3 y3 z3.
            let m0 = _mm_loadu_ps(p);
            let m1 = _mm_loadu_ps(p.add(4));
            let m2 = _mm_loadu_ps(p.add(8));
            let x = _mm_shuffle_ps::<{ sh(0, 3, 0, 2) }>(
                m0,
                _mm_shuffle_ps::<{ sh(2, 2, 1, 1) }>(m1, m2),
            );
            let y = _mm_shuffle_ps::<{ sh(0, 2, 0, 2) }>(
                _mm_shuffle_ps::<{ sh(1, 1, 0, 0) }>(m0, m1),
                _mm_shuffle_ps::<{ sh(3, 3, 2, 2) }>(m1, m2),
            );
            let z = _mm_shuffle_ps::<{ sh(0, 2, 0, 2) }>(
                _mm_shuffle_ps::<{ sh(2, 2, 1, 1) }>(m0, m1),
                _mm_shuffle_ps::<{ sh(0, 0, 3, 3) }>(m2, m2),
            );
            [x, y, z]
        }
    }

    /// The inverse of [`load3x4`].
    ///
    /// # Safety
    /// `p` is valid for writing 12 floats.
    #[inline(always)]
    unsafe fn store3x4(p: *mut f32, [x, y, z]: [__m128; 3]) {
        // SAFETY: 12 writable floats (caller); SSE2 is baseline on x86-64.
        unsafe {
            let lo = _mm_unpacklo_ps(x, y); // x0 y0 x1 y1
            let hi = _mm_unpackhi_ps(x, y); // x2 y2 x3 y3
            let m0 = _mm_shuffle_ps::<{ sh(0, 1, 0, 2) }>(
                lo,
                _mm_shuffle_ps::<{ sh(0, 0, 2, 2) }>(z, lo),
            );
            let m1 = _mm_shuffle_ps::<{ sh(0, 2, 0, 1) }>(
                _mm_shuffle_ps::<{ sh(3, 3, 1, 1) }>(lo, z),
                hi,
            );
            let m2 = _mm_shuffle_ps::<{ sh(0, 2, 0, 2) }>(
                _mm_shuffle_ps::<{ sh(2, 2, 2, 2) }>(z, hi),
                _mm_shuffle_ps::<{ sh(3, 3, 3, 3) }>(hi, z),
            );
            _mm_storeu_ps(p, m0);
            _mm_storeu_ps(p.add(4), m1);
            _mm_storeu_ps(p.add(8), m2);
        }
    }

    // SAFETY (every `unsafe` block below): SSE2 is part of the x86-64 baseline, so these
    // intrinsics run on every x86-64 CPU; pointer contracts are the trait's.
    impl Lanes for Sse {
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY: see the impl comment.
            let z = unsafe { _mm_setzero_ps() };
            Sse([z, z])
        }
        #[inline(always)]
        fn weights(w: &LaneWeights) -> Self {
            // SAFETY: `LaneWeights` is 8 floats aligned to 32 bytes.
            unsafe { Sse([_mm_load_ps(w.0.as_ptr()), _mm_load_ps(w.0.as_ptr().add(4))]) }
        }
        #[inline(always)]
        unsafe fn splat(p: *const f32) -> Self {
            // SAFETY: `p` readable (caller); see the impl comment.
            let v = unsafe { _mm_load1_ps(p) };
            Sse([v, v])
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            // SAFETY: see the impl comment.
            self.map(b, |x, y| unsafe { _mm_add_ps(x, y) })
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            // SAFETY: see the impl comment.
            self.map(b, |x, y| unsafe { _mm_mul_ps(x, y) })
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            self.mul(b).add(c)
        }
        #[inline(always)]
        fn mul_sub(self, b: Self, c: Self) -> Self {
            // SAFETY: see the impl comment.
            self.mul(b).map(c, |x, y| unsafe { _mm_sub_ps(x, y) })
        }
        #[inline(always)]
        fn normalize_signed(raw: &[Self; 4]) -> [Self; 3] {
            let (r, det) = ([raw[0], raw[1], raw[2]], raw[3]);
            let half = |h: usize| {
                // SAFETY: see the impl comment.
                unsafe {
                    let [x, y, z] = [r[0].0[h], r[1].0[h], r[2].0[h]];
                    let len2 = _mm_add_ps(
                        _mm_add_ps(_mm_mul_ps(x, x), _mm_mul_ps(y, y)),
                        _mm_mul_ps(z, z),
                    );
                    // Exactly as `normalize_or_zero`: 1/√len2, kept where 0 < it < ∞.
                    let rcp = _mm_div_ps(_mm_set1_ps(1.0), _mm_sqrt_ps(len2));
                    let zero = _mm_setzero_ps();
                    let ok = _mm_and_ps(
                        _mm_cmpgt_ps(rcp, zero),
                        _mm_cmplt_ps(rcp, _mm_set1_ps(f32::INFINITY)),
                    );
                    let flip = _mm_and_ps(_mm_cmplt_ps(det.0[h], zero), _mm_set1_ps(-0.0));
                    let s = _mm_xor_ps(rcp, flip);
                    let scale = |v| _mm_and_ps(_mm_mul_ps(v, s), ok);
                    [scale(x), scale(y), scale(z)]
                }
            };
            let (a, b) = (half(0), half(1));
            [Sse([a[0], b[0]]), Sse([a[1], b[1]]), Sse([a[2], b[2]])]
        }
        #[inline(always)]
        unsafe fn load3(p: *const f32) -> [Self; 3] {
            // SAFETY: 24 readable floats (caller): two runs of 12.
            let (a, b) = unsafe { (load3x4(p), load3x4(p.add(12))) };
            [Sse([a[0], b[0]]), Sse([a[1], b[1]]), Sse([a[2], b[2]])]
        }
        #[inline(always)]
        unsafe fn store3(p: *mut f32, v: [Self; 3]) {
            // SAFETY: 24 writable floats (caller): two runs of 12.
            unsafe {
                store3x4(p, [v[0].0[0], v[1].0[0], v[2].0[0]]);
                store3x4(p.add(12), [v[0].0[1], v[1].0[1], v[2].0[1]]);
            }
        }
    }

    // SAFETY (every `unsafe` block below): these methods are only reached from
    // `run_avx2`, i.e. on a CPU with AVX2 and FMA; pointer contracts are the trait's.
    impl Lanes for Avx {
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY: see the impl comment.
            Avx(unsafe { _mm256_setzero_ps() })
        }
        #[inline(always)]
        fn weights(w: &LaneWeights) -> Self {
            // SAFETY: `LaneWeights` is 8 floats aligned to 32 bytes.
            Avx(unsafe { _mm256_load_ps(w.0.as_ptr()) })
        }
        #[inline(always)]
        unsafe fn splat(p: *const f32) -> Self {
            // SAFETY: `p` readable (caller); see the impl comment.
            Avx(unsafe { _mm256_broadcast_ss(&*p) })
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            // SAFETY: see the impl comment.
            Avx(unsafe { _mm256_add_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            // SAFETY: see the impl comment.
            Avx(unsafe { _mm256_mul_ps(self.0, b.0) })
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            // SAFETY: see the impl comment.
            Avx(unsafe { _mm256_fmadd_ps(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn mul_sub(self, b: Self, c: Self) -> Self {
            // SAFETY: see the impl comment.
            Avx(unsafe { _mm256_fmsub_ps(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn normalize_signed(raw: &[Self; 4]) -> [Self; 3] {
            // SAFETY: see the impl comment.
            unsafe {
                let [x, y, z, det] = [raw[0].0, raw[1].0, raw[2].0, raw[3].0];
                let len2 = _mm256_fmadd_ps(x, x, _mm256_fmadd_ps(y, y, _mm256_mul_ps(z, z)));
                // 1/√len2: the 12-bit estimate and one Newton step in correction form,
                // y₀ + y₀/2 · (1 − len2 · y₀²), within about 2e-7 (relative) of the true
                // value; the square root and division it replaces take longer than the
                // rest of the normal.
                let y0 = _mm256_rsqrt_ps(len2);
                let e = _mm256_fnmadd_ps(_mm256_mul_ps(len2, y0), y0, _mm256_set1_ps(1.0));
                let rcp = _mm256_fmadd_ps(_mm256_mul_ps(y0, _mm256_set1_ps(0.5)), e, y0);
                // normalize_or_zero keeps r where 0 < 1/√len2 < ∞, i.e. where
                // 0 < len2 < ∞ (false for NaN). Tested on len2, off the estimate's path;
                // below the smallest normal float (|r| < 1.1e-19, degenerate matrices)
                // the estimate is not reliable, so those give zero too.
                let ok = _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GE_OQ>(len2, _mm256_set1_ps(f32::MIN_POSITIVE)),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(len2, _mm256_set1_ps(f32::INFINITY)),
                );
                let zero = _mm256_setzero_ps();
                let flip =
                    _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(det, zero), _mm256_set1_ps(-0.0));
                let s = _mm256_xor_ps(rcp, flip);
                let scale = |v| Avx(_mm256_and_ps(_mm256_mul_ps(v, s), ok));
                [scale(x), scale(y), scale(z)]
            }
        }
        #[inline(always)]
        unsafe fn load3(p: *const f32) -> [Self; 3] {
            // SAFETY: 24 readable floats (caller); see the impl comment.
            unsafe {
                // m0 = x0 y0 z0 x1 y1 z1 x2 y2, m1 = z2 x3 y3 z3 x4 y4 z4 x5,
                // m2 = y5 z5 x6 y6 z6 x7 y7 z7: blend each coordinate's lanes together,
                // then one permute puts them in order.
                let m0 = _mm256_loadu_ps(p);
                let m1 = _mm256_loadu_ps(p.add(8));
                let m2 = _mm256_loadu_ps(p.add(16));
                let tx = _mm256_blend_ps::<0x24>(_mm256_blend_ps::<0x92>(m0, m1), m2);
                let ty = _mm256_blend_ps::<0x49>(_mm256_blend_ps::<0x24>(m0, m1), m2);
                let tz = _mm256_blend_ps::<0x92>(_mm256_blend_ps::<0x49>(m0, m1), m2);
                [
                    Avx(_mm256_permutevar8x32_ps(
                        tx,
                        _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5),
                    )),
                    Avx(_mm256_permutevar8x32_ps(
                        ty,
                        _mm256_setr_epi32(1, 4, 7, 2, 5, 0, 3, 6),
                    )),
                    Avx(_mm256_permutevar8x32_ps(
                        tz,
                        _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7),
                    )),
                ]
            }
        }
        #[inline(always)]
        unsafe fn store3(p: *mut f32, v: [Self; 3]) {
            // SAFETY: 24 writable floats (caller); see the impl comment.
            unsafe {
                // The inverse of `load3`.
                let x = _mm256_permutevar8x32_ps(v[0].0, _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5));
                let y = _mm256_permutevar8x32_ps(v[1].0, _mm256_setr_epi32(5, 0, 3, 6, 1, 4, 7, 2));
                let z = _mm256_permutevar8x32_ps(v[2].0, _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7));
                let m0 = _mm256_blend_ps::<0x24>(_mm256_blend_ps::<0x92>(x, y), z);
                let m1 = _mm256_blend_ps::<0x49>(_mm256_blend_ps::<0x24>(x, y), z);
                let m2 = _mm256_blend_ps::<0x92>(_mm256_blend_ps::<0x49>(x, y), z);
                _mm256_storeu_ps(p, m0);
                _mm256_storeu_ps(p.add(8), m1);
                _mm256_storeu_ps(p.add(16), m2);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skin::skin_vertices;
    use glam::{Quat, Vec4};

    /// Per component, within 1e-6 of the reference vector's length (at least 1).
    fn close(a: Vec3, b: Vec3) -> bool {
        let allowed = 1e-6 * b.length().max(1.0);
        (a - b).to_array().iter().all(|d| d.abs() <= allowed)
    }

    fn palette(n: usize) -> Vec<Mat4> {
        (0..n)
            .map(|i| {
                let f = i as f32;
                Mat4::from_scale_rotation_translation(
                    Vec3::new(1.0 + 0.1 * f, 0.8, if i % 3 == 0 { -1.2 } else { 1.1 }),
                    Quat::from_euler(glam::EulerRot::XYZ, 0.3 * f, -0.2 * f, 0.7),
                    Vec3::new(f, -0.5 * f, 2.0),
                )
            })
            .collect()
    }

    fn check(inf: &Influences, pal: &[Mat4]) {
        let n = inf.vertex_count();
        let pos: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(i as f32 * 0.1, 1.0 - i as f32 * 0.05, 0.3))
            .collect();
        let nrm: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(0.2, 1.0, -0.1 * i as f32).normalize())
            .collect();
        let (mut rp, mut rn) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
        skin_vertices(pal, inf, &pos, Some(&nrm), &mut rp, Some(&mut rn)).unwrap();
        let streams = SkinningStreams::new(inf);
        for kernel in SkinKernel::ALL.into_iter().filter(|k| k.is_available()) {
            let (mut fp, mut fn_) = (vec![Vec3::NAN; n], vec![Vec3::NAN; n]);
            streams
                .skin_with(kernel, pal, &pos, Some(&nrm), &mut fp, Some(&mut fn_))
                .unwrap();
            for v in 0..n {
                assert!(
                    close(fp[v], rp[v]),
                    "{kernel:?} pos {v}: {} vs {}",
                    fp[v],
                    rp[v]
                );
                assert!(
                    close(fn_[v], rn[v]),
                    "{kernel:?} nrm {v}: {} vs {}",
                    fn_[v],
                    rn[v]
                );
            }
            // Without normals: the same positions.
            let mut only = vec![Vec3::NAN; n];
            streams
                .skin_with(kernel, pal, &pos, None, &mut only, None)
                .unwrap();
            assert_eq!(only, fp);
        }
    }

    #[test]
    fn matches_the_reference_on_mixed_blocks() {
        // 21 vertices: rigid runs, blends, a vertex with zero weights, an odd tail.
        let mut joints = Vec::new();
        let mut weights = Vec::new();
        for v in 0..21u16 {
            let (j, w): ([u16; 3], [f32; 3]) = match v {
                0..=9 => ([2, 0, 0], [1.0, 0.0, 0.0]),
                10..=14 => ([1, 3, 2], [0.5, 0.3, 0.2]),
                15 => ([0, 0, 0], [0.0, 0.0, 0.0]),
                _ => ([v % 4, (v + 1) % 4, 0], [0.6, 0.4, 0.0]),
            };
            joints.extend(j);
            weights.extend(w);
        }
        let inf = Influences::new(3, joints, weights, 4).unwrap();
        check(&inf, &palette(4));
    }

    #[test]
    fn handles_fewer_vertices_than_lanes_and_degenerate_matrices() {
        let inf = Influences::new(
            2,
            vec![0, 1, 1, 0, 0, 0],
            vec![0.5, 0.5, 1.0, 0.0, 1.0, 0.0],
            2,
        )
        .unwrap();
        // Joint 1 is singular (normals become zero) and mirrored joint 0 flips them.
        let pal = [
            Mat4::from_scale(Vec3::new(-1.0, 2.0, 1.0)),
            Mat4::from_cols(Vec4::X, Vec4::X, Vec4::Z, Vec4::W),
        ];
        check(&inf, &pal);
    }

    /// `n` vertices whose neighbourhoods use from 1 to about 16 distinct joints (of 16),
    /// with rigid runs, so every group kind (rigid, each unrolled term count, mixed,
    /// short, tail) appears.
    fn varied(n: usize) -> Influences {
        let mut joints = Vec::new();
        let mut weights = Vec::new();
        let mut state = 0x1234_5678u32;
        let mut next = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            state >> 8
        };
        for v in 0..n {
            let spread = (v / 24) % 9; // Joints near `v / 8`, from 0 to 8 apart.
            let base = (v / 8 % 16) as u32;
            let k = if spread == 0 {
                1
            } else {
                1 + next() as usize % 4
            };
            let mut js = [0u16; 4];
            let mut ws = [0.0f32; 4];
            for i in 0..k {
                js[i] = ((base + next() % (spread as u32 + 1)) % 16) as u16;
                ws[i] = if k == 1 {
                    1.0
                } else {
                    0.1 + (next() % 100) as f32 / 100.0
                };
            }
            joints.extend(js);
            weights.extend(ws);
        }
        Influences::new(4, joints, weights, 16).unwrap()
    }

    #[test]
    fn every_group_kind_matches_the_reference_with_odd_counts() {
        for n in [1, 7, 9, 203, 1001] {
            let inf = varied(n);
            let s = SkinningStreams::new(&inf);
            // The groups tile the blocks, and the blocks the vertices.
            assert_eq!(s.groups.first().map(|g| g.start), Some(0));
            assert!(s.groups.windows(2).all(|g| g[0].end == g[1].start));
            assert_eq!(s.groups.last().map(|g| g.end), Some(s.blocks.len()));
            let mut covered: Vec<usize> = s
                .blocks
                .iter()
                .flat_map(|b| b.start..b.start + usize::from(b.len))
                .collect();
            covered.sort_unstable();
            assert_eq!(covered, (0..n).collect::<Vec<_>>());
            if n == 1001 {
                let kinds: Vec<GroupKind> = s.groups.iter().map(|g| g.kind).collect();
                for k in [GroupKind::Rigid, GroupKind::Mixed, GroupKind::Tail] {
                    assert!(kinds.contains(&k), "{k:?} in {kinds:?}");
                }
                for t in 1..=MAX_UNROLLED_TERMS {
                    assert!(
                        kinds.contains(&GroupKind::Terms(t)) || t == 1,
                        "Terms({t}) in {kinds:?}"
                    );
                }
            }
            let mut pal = palette(16);
            // A singular joint (zero normals) and a mirrored one (flipped normals).
            pal[5] = Mat4::from_cols(Vec4::X, Vec4::X, Vec4::Z, Vec4::W);
            pal[6] = Mat4::from_scale(Vec3::new(1.0, -2.0, 0.5));
            check(&inf, &pal);
        }
    }

    #[test]
    fn validates_like_the_reference() {
        let inf = Influences::new(1, vec![0, 3], vec![1.0, 1.0], 4).unwrap();
        let s = SkinningStreams::new(&inf);
        let p = [Vec3::ZERO; 2];
        let mut out = [Vec3::ZERO; 2];
        let short = &mut [Vec3::ZERO; 1];
        assert!(s.skin(&palette(3), &p, None, &mut out, None).is_err());
        assert!(s.skin(&[], &p, None, &mut out, None).is_err());
        assert!(s.skin(&palette(4), &p[..1], None, &mut out, None).is_err());
        assert!(s.skin(&palette(4), &p, None, short, None).is_err());
        assert!(s
            .skin(
                &palette(4),
                &p,
                Some(&p[..1]),
                &mut out,
                Some(&mut [Vec3::ZERO; 2])
            )
            .is_err());
        assert!(s
            .skin(&palette(4), &p, Some(&p), &mut out, Some(short))
            .is_err());
        assert!(s.skin(&palette(4), &p, None, &mut out, None).is_ok());
        assert_eq!(s.vertex_count(), 2);
    }
}
