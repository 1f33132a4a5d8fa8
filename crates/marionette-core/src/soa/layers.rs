//! Layer blending on SoA poses, four joints per instruction: N-way weighted accumulation
//! ([`accumulate_soa`] then [`finish_accum_soa`]), override layers ([`override_soa`]) and
//! additive layers with the delta taken on the fly ([`additive_soa`]).
//!
//! The scalar [`crate::blend::BlendJob`] (with [`crate::blend::BlendLayer`],
//! [`crate::blend::AdditiveLayer`], [`crate::blend::difference_pose`] and
//! [`crate::blend::lerp_poses`]) is the reference and defines the rules; these kernels are
//! what ships, held to it within 1e-6 by the tests below. Inputs are validated by the caller
//! (weights finite, blend weights `>= 0`, masks in `[0, 1]`, reference scales non-zero):
//! nothing here returns an error or allocates (except [`soa_mask`], a setup helper), and
//! slices are walked with `zip`, so unequal lengths (a debug assertion) cannot panic.
//!
//! Where the rules differ from `BlendJob`:
//! - **Hemisphere.** `BlendJob` adds each rotation in the hemisphere of the joint's *first*
//!   contributor; [`accumulate_soa`] uses the hemisphere of the *running sum* (a lane's
//!   first contribution, onto a zero sum, is added as is). The two agree whenever every
//!   rotation of a joint (the rest pose included, if it fills in) lies within 90° of the
//!   others, which is where the tests compare them.
//! - **Single contributor.** `BlendJob` copies a joint reached by one layer bit for bit;
//!   the accumulator keeps no count, so such a lane is `(w·x)/w` (within rounding).
//! - **Rounding.** [`finish_accum_soa`] divides by the summed weight (the rest fill's
//!   included) where `BlendJob` multiplies by `1/threshold` or `1/Σw`; so an identity
//!   (padding) lane divides back to identity exactly. Measured within 2.5e-7 of `BlendJob` (x86_64).

use super::pose::{group_count, SoaQuat, SoaTransform, SoaVec3, LANES};
use super::simd::sqrt4;
use glam::{BVec4A, Vec4};

/// Running weighted sum of SoA poses (one accumulator group per pose group).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoaAccum {
    /// Σ weight · translation, per lane.
    pub translation: SoaVec3,
    /// Σ weight · rotation per lane, each added in the hemisphere of the running sum (not normalized).
    pub rotation: SoaQuat,
    /// Σ weight · scale, per lane.
    pub scale: SoaVec3,
    /// Σ of the lane weights added so far.
    pub weight: Vec4,
}

const ZERO3: SoaVec3 = SoaVec3 {
    x: Vec4::ZERO,
    y: Vec4::ZERO,
    z: Vec4::ZERO,
};

impl SoaAccum {
    /// The empty sum: reset every accumulator to this before a frame's first pose.
    pub const ZERO: SoaAccum = SoaAccum {
        translation: ZERO3,
        rotation: SoaQuat {
            x: Vec4::ZERO,
            y: Vec4::ZERO,
            z: Vec4::ZERO,
            w: Vec4::ZERO,
        },
        scale: ZERO3,
        weight: Vec4::ZERO,
    };
}

/// `acc += w · pose` per lane, with `w = weight · mask[g]` (`mask`: one `Vec4` of lane
/// weights in `[0, 1]` per group; 1 when `None`). `weight` is finite and `>= 0`; 0 returns
/// at once. Each rotation is added in the hemisphere of the lane's running sum (as is onto
/// a zero sum; see the module docs for how this relates to `BlendJob`).
pub fn accumulate_soa(
    acc: &mut [SoaAccum],
    pose: &[SoaTransform],
    weight: f32,
    mask: Option<&[Vec4]>,
) {
    debug_assert_eq!(acc.len(), pose.len(), "accumulator and pose groups");
    if weight == 0.0 {
        return;
    }
    for_each_group(acc, pose, weight, mask, accumulate_group);
}

/// `out = acc / Σw` per lane: translation and scale divided by the lane's weight, rotation
/// normalized (`rest`'s where its length vanishes). Where `Σw < threshold`, `rest` is first
/// added with the missing weight `threshold − Σw` (as `BlendJob`); a lane nothing reached
/// (`Σw = 0`) is `rest` exactly. `threshold` is finite and `> 0`.
pub fn finish_accum_soa(
    acc: &[SoaAccum],
    rest: &[SoaTransform],
    threshold: f32,
    out: &mut [SoaTransform],
) {
    debug_assert_eq!(acc.len(), rest.len(), "accumulator and rest groups");
    debug_assert_eq!(acc.len(), out.len(), "accumulator and output groups");
    let thr = Vec4::splat(threshold);
    for ((o, a), r) in out.iter_mut().zip(acc).zip(rest) {
        let untouched = a.weight.cmpeq(Vec4::ZERO);
        let fill = Vec4::select(a.weight.cmplt(thr), thr - a.weight, Vec4::ZERO);
        let mut a = *a;
        // Adding 0 changes nothing; the total becomes `Σw + fill`, the very sum the scale
        // of an identity lane reaches, so padding lanes divide back to exactly 1. Where
        // every lane has its weight (the usual case), nothing is added at all: an
        // accumulator built from `SoaAccum::ZERO` holds no −0, so `+ rest · 0` would
        // change no bit.
        if fill.cmpne(Vec4::ZERO).any() {
            accumulate_group(&mut a, r, fill);
        }
        let w = a.weight;
        let div = |v: &SoaVec3| SoaVec3 {
            x: v.x / w,
            y: v.y / w,
            z: v.z / w,
        };
        *o = SoaTransform {
            translation: select3(untouched, &r.translation, &div(&a.translation)),
            rotation: selectq(
                untouched,
                &r.rotation,
                &normalize_or(&a.rotation, &r.rotation),
            ),
            scale: select3(untouched, &r.scale, &div(&a.scale)),
        };
    }
}

/// Override layer: `out = lerp(out, layer, α)` per lane with `α = weight · mask[g]` in
/// `[0, 1]` — translation and scale lerp, rotation nlerp in `out`'s hemisphere (as
/// [`crate::blend::lerp_poses`]). Lanes with `α = 0` keep `out` bit for bit; lanes with
/// `α = 1` get `layer` bit for bit.
pub fn override_soa(
    out: &mut [SoaTransform],
    layer: &[SoaTransform],
    weight: f32,
    mask: Option<&[Vec4]>,
) {
    debug_assert_eq!(out.len(), layer.len(), "output and layer groups");
    if weight == 0.0 {
        return;
    }
    if weight == 1.0 && mask.is_none() {
        out.iter_mut().zip(layer).for_each(|(o, l)| *o = *l);
        return;
    }
    for_each_group(out, layer, weight, mask, override_group);
}

/// Additive layer, delta taken on the fly: with `Δ = difference_pose(reference, pose)`
/// (`Δt = t − t_ref`, `Δq = q_ref⁻¹·q`, `Δs = s / s_ref`) and `w = weight · mask[g]`,
/// `out = out ∘ Δ^w` by [`crate::blend::AdditiveLayer`]'s rule: `t + w·Δt`,
/// `normalize(r · Δq^w)` (`Δq^w` nlerp from identity, from `Δq⁻¹` with `−w` when `w < 0`),
/// `s ⊙ (1 + w·(Δs − 1))`. `weight` is finite (negative subtracts); lanes with `w = 0`
/// keep `out` bit for bit.
pub fn additive_soa(
    out: &mut [SoaTransform],
    pose: &[SoaTransform],
    reference: &[SoaTransform],
    weight: f32,
    mask: Option<&[Vec4]>,
) {
    debug_assert_eq!(out.len(), pose.len(), "output and pose groups");
    debug_assert_eq!(out.len(), reference.len(), "output and reference groups");
    if weight == 0.0 {
        return;
    }
    for_each_group(
        out,
        pose.iter().zip(reference),
        weight,
        mask,
        |o, (p, r), w| additive_group(o, p, r, w),
    );
}

/// A per-joint mask ([`crate::blend::JointMask::weights`], one weight per joint) as one
/// `Vec4` per group; padding lanes are 0, so masked kernels leave them alone.
#[must_use]
pub fn soa_mask(weights: &[f32]) -> Vec<Vec4> {
    let mut groups = vec![Vec4::ZERO; group_count(weights.len())];
    for (g, chunk) in groups.iter_mut().zip(weights.chunks(LANES)) {
        let mut lanes = [0.0; LANES];
        lanes[..chunk.len()].copy_from_slice(chunk);
        *g = Vec4::from_array(lanes);
    }
    groups
}

/// `out[i] = out[i] + (layer[i] − out[i])·weight` for every `i` (morph weights and float
/// curves of an override layer). At `weight` 0 `out` is unchanged, at 1 it is `layer`
/// exactly.
pub fn lerp_weights(out: &mut [f32], layer: &[f32], weight: f32) {
    debug_assert_eq!(out.len(), layer.len(), "weights of output and layer");
    if weight == 0.0 {
        return;
    }
    if weight == 1.0 {
        out.iter_mut().zip(layer).for_each(|(o, &l)| *o = l);
        return;
    }
    for (o, &l) in out.iter_mut().zip(layer) {
        *o += (l - *o) * weight;
    }
}

/// Calls `f(a, b, w)` for each group with its lane weights `weight · mask[g]`.
#[inline(always)]
fn for_each_group<A, B>(
    a: &mut [A],
    b: impl IntoIterator<Item = B>,
    weight: f32,
    mask: Option<&[Vec4]>,
    mut f: impl FnMut(&mut A, B, Vec4),
) {
    let w = Vec4::splat(weight);
    match mask {
        None => a.iter_mut().zip(b).for_each(|(a, b)| f(a, b, w)),
        Some(mask) => {
            debug_assert_eq!(mask.len(), a.len(), "mask groups");
            // Groups outside the mask are skipped whole (every kernel leaves a lane of
            // weight 0 unchanged).
            a.iter_mut()
                .zip(b)
                .zip(mask)
                .filter(|(_, m)| **m != Vec4::ZERO)
                .for_each(|((a, b), &m)| f(a, b, w * m));
        }
    }
}

#[inline(always)]
fn accumulate_group(acc: &mut SoaAccum, p: &SoaTransform, w: Vec4) {
    let add = |s: &SoaVec3, v: &SoaVec3| SoaVec3 {
        x: s.x + v.x * w,
        y: s.y + v.y * w,
        z: s.z + v.z * w,
    };
    acc.translation = add(&acc.translation, &p.translation);
    acc.scale = add(&acc.scale, &p.scale);
    // `<` rather than the sign bit: a zero sum's dot is ±0, and adds as is.
    let d = acc.rotation.dot(&p.rotation);
    let s = Vec4::select(d.cmplt(Vec4::ZERO), -w, w);
    let (r, q) = (&acc.rotation, &p.rotation);
    acc.rotation = SoaQuat {
        x: r.x + q.x * s,
        y: r.y + q.y * s,
        z: r.z + q.z * s,
        w: r.w + q.w * s,
    };
    acc.weight += w;
}

#[inline(always)]
fn override_group(o: &mut SoaTransform, l: &SoaTransform, a: Vec4) {
    let keep = a.cmpeq(Vec4::ZERO);
    let take = a.cmpeq(Vec4::ONE);
    let wa = Vec4::ONE - a;
    // `x·(1 − α) + y·α`, glam's `lerp`, as `lerp_poses` computes it.
    let lerp3 = |x: &SoaVec3, y: &SoaVec3| SoaVec3 {
        x: x.x * wa + y.x * a,
        y: x.y * wa + y.y * a,
        z: x.z * wa + y.z * a,
    };
    let (qa, qb) = (&o.rotation, &l.rotation);
    let neg = qa.dot(qb).cmplt(Vec4::ZERO);
    let qb_near = selectq(neg, &negate(qb), qb);
    let q = qa.weighted_sum(wa, &qb_near, a);
    let blended = SoaTransform {
        translation: lerp3(&o.translation, &l.translation),
        rotation: normalize_or(&q, qa),
        scale: lerp3(&o.scale, &l.scale),
    };
    let blended = select_transform(keep, o, &blended);
    *o = select_transform(take, l, &blended);
}

#[inline(always)]
fn additive_group(o: &mut SoaTransform, p: &SoaTransform, r: &SoaTransform, w: Vec4) {
    let (pt, rt) = (&p.translation, &r.translation);
    let dt = SoaVec3 {
        x: pt.x - rt.x,
        y: pt.y - rt.y,
        z: pt.z - rt.z,
    };
    // A product of unit quaternions: unit within rounding (the result is normalized below).
    let dq = mul(&conjugate(&r.rotation), &p.rotation);
    let ds = SoaVec3 {
        x: p.scale.x / r.scale.x,
        y: p.scale.y / r.scale.y,
        z: p.scale.z / r.scale.z,
    };
    // Δq^w: through Δq⁻¹ with |w| for w < 0; Δq itself at |w| = 1; else nlerp from
    // identity towards Δq in the identity's hemisphere.
    let inverse = w.cmplt(Vec4::ZERO);
    let aw = w.abs();
    let dq = selectq(inverse, &conjugate(&dq), &dq);
    let near = selectq(dq.w.cmplt(Vec4::ZERO), &negate(&dq), &dq);
    let v = SoaQuat {
        x: near.x * aw,
        y: near.y * aw,
        z: near.z * aw,
        w: (Vec4::ONE - aw) + near.w * aw,
    };
    let pow = selectq(aw.cmpeq(Vec4::ONE), &dq, &normalize_or(&v, &IDENTITY_Q));
    let q = normalize(&mul(&o.rotation, &pow));
    let (t, s) = (&o.translation, &o.scale);
    let added = SoaTransform {
        translation: SoaVec3 {
            x: t.x + dt.x * w,
            y: t.y + dt.y * w,
            z: t.z + dt.z * w,
        },
        rotation: q,
        scale: SoaVec3 {
            x: s.x * (Vec4::ONE + (ds.x - Vec4::ONE) * w),
            y: s.y * (Vec4::ONE + (ds.y - Vec4::ONE) * w),
            z: s.z * (Vec4::ONE + (ds.z - Vec4::ONE) * w),
        },
    };
    *o = select_transform(w.cmpeq(Vec4::ZERO), o, &added);
}

const IDENTITY_Q: SoaQuat = SoaTransform::IDENTITY.rotation;

/// `q / |q|` per lane, as glam's `Quat::normalize`.
#[inline(always)]
fn normalize(q: &SoaQuat) -> SoaQuat {
    let len = sqrt4(q.dot(q));
    SoaQuat {
        x: q.x / len,
        y: q.y / len,
        z: q.z / len,
        w: q.w / len,
    }
}

/// `q / |q|` per lane; `fallback`'s lane where `|q|` is (near) zero or not finite.
#[inline(always)]
fn normalize_or(q: &SoaQuat, fallback: &SoaQuat) -> SoaQuat {
    let len = sqrt4(q.dot(q));
    let ok = len.cmpgt(Vec4::splat(1e-12)) & len.is_finite_mask();
    selectq(ok, &normalize(q), fallback)
}

/// Per-lane Hamilton product `l · r`, summed in the order of glam's SSE2 `Quat::mul`.
#[inline(always)]
fn mul(l: &SoaQuat, r: &SoaQuat) -> SoaQuat {
    SoaQuat {
        x: (l.w * r.x + l.x * r.w) + (l.y * r.z - l.z * r.y),
        y: (l.w * r.y - l.x * r.z) + (l.y * r.w + l.z * r.x),
        z: (l.w * r.z + l.x * r.y) + (l.z * r.w - l.y * r.x),
        w: (l.w * r.w - l.x * r.x) - (l.y * r.y + l.z * r.z),
    }
}

#[inline(always)]
fn conjugate(q: &SoaQuat) -> SoaQuat {
    SoaQuat {
        x: -q.x,
        y: -q.y,
        z: -q.z,
        w: q.w,
    }
}

#[inline(always)]
fn negate(q: &SoaQuat) -> SoaQuat {
    SoaQuat {
        x: -q.x,
        y: -q.y,
        z: -q.z,
        w: -q.w,
    }
}

#[inline(always)]
fn select3(m: BVec4A, a: &SoaVec3, b: &SoaVec3) -> SoaVec3 {
    SoaVec3 {
        x: Vec4::select(m, a.x, b.x),
        y: Vec4::select(m, a.y, b.y),
        z: Vec4::select(m, a.z, b.z),
    }
}

#[inline(always)]
fn selectq(m: BVec4A, a: &SoaQuat, b: &SoaQuat) -> SoaQuat {
    SoaQuat {
        x: Vec4::select(m, a.x, b.x),
        y: Vec4::select(m, a.y, b.y),
        z: Vec4::select(m, a.z, b.z),
        w: Vec4::select(m, a.w, b.w),
    }
}

#[inline(always)]
fn select_transform(m: BVec4A, a: &SoaTransform, b: &SoaTransform) -> SoaTransform {
    SoaTransform {
        translation: select3(m, &a.translation, &b.translation),
        rotation: selectq(m, &a.rotation, &b.rotation),
        scale: select3(m, &a.scale, &b.scale),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blend::{
        difference_pose, lerp_poses, AdditiveLayer, BlendJob, BlendLayer, JointAccum, JointMask,
        DEFAULT_BLEND_THRESHOLD,
    };
    use crate::soa::{from_soa, to_soa};
    use crate::transform::Transform;
    use glam::{Quat, Vec3};
    use proptest::prelude::*;

    /// Deterministic pseudo-random numbers (the LCG of `soa/tests.rs`).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32) / (1u64 << 24) as f32
        }
        fn range(&mut self, lo: f32, hi: f32) -> f32 {
            lo + (hi - lo) * self.next()
        }
        /// A rotation by at most `max_angle` radians about a random axis.
        fn rotation(&mut self, max_angle: f32) -> Quat {
            let axis = Vec3::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5);
            Quat::from_axis_angle(axis.normalize_or(Vec3::X), self.next() * max_angle)
        }
        /// 0, 1 or something between `lo` and `hi`.
        fn weight(&mut self, lo: f32, hi: f32) -> f32 {
            match (self.next() * 8.0) as u32 {
                0 => 0.0,
                1 => 1.0,
                _ => self.range(lo, hi),
            }
        }
        /// No mask, or per-joint weights of 0, 1 and fractions.
        fn mask(&mut self, joints: usize) -> Option<JointMask> {
            (self.next() < 0.7).then(|| {
                let w = (0..joints)
                    .map(|_| match (self.next() * 4.0) as u32 {
                        0 => 0.0,
                        1 => 1.0,
                        _ => self.next(),
                    })
                    .collect();
                JointMask::new(w).unwrap()
            })
        }
    }

    /// A random pose; joint `j`'s rotation lies within `spread` radians of `bases[j]` (with
    /// a random sign), translations in `[-1, 1)`, scales in `[0.5, 1.5)`.
    fn pose(rng: &mut Rng, bases: &[Quat], spread: f32) -> Vec<Transform> {
        bases
            .iter()
            .map(|&b| {
                let q = (b * rng.rotation(spread)).normalize();
                Transform {
                    translation: Vec3::new(rng.next(), rng.next(), rng.next()) * 2.0 - Vec3::ONE,
                    rotation: if rng.next() < 0.5 { q } else { -q },
                    scale: Vec3::new(rng.next(), rng.next(), rng.next()) + Vec3::splat(0.5),
                }
            })
            .collect()
    }

    fn bases(rng: &mut Rng, joints: usize) -> Vec<Quat> {
        (0..joints).map(|_| rng.rotation(6.3)).collect()
    }

    fn soa(p: &[Transform]) -> Vec<SoaTransform> {
        let mut s = vec![SoaTransform::IDENTITY; group_count(p.len())];
        to_soa(p, &mut s);
        s
    }

    /// The first `joints` joints of `s`, after checking that the padding lanes are identity.
    fn aos(s: &[SoaTransform], joints: usize) -> Vec<Transform> {
        for j in joints..s.len() * LANES {
            assert_eq!(
                s[j / LANES].lane(j % LANES),
                Transform::IDENTITY,
                "padding lane {j}"
            );
        }
        let mut p = vec![Transform::IDENTITY; joints];
        from_soa(s, &mut p);
        p
    }

    fn components(t: &Transform) -> [f32; 10] {
        let (a, q, s) = (t.translation, t.rotation, t.scale);
        [a.x, a.y, a.z, q.x, q.y, q.z, q.w, s.x, s.y, s.z]
    }

    fn bits(t: &Transform) -> [u32; 10] {
        components(t).map(f32::to_bits)
    }

    /// Largest absolute component difference (rotations compared as they are, sign included).
    fn err(a: &[Transform], b: &[Transform]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(b)
            .flat_map(|(x, y)| components(x).into_iter().zip(components(y)))
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f32::max)
    }

    fn blend_job(
        layers: &[BlendLayer<'_>],
        additive: &[AdditiveLayer<'_>],
        rest: &[Transform],
        threshold: f32,
    ) -> Vec<Transform> {
        let mut out = vec![Transform::IDENTITY; rest.len()];
        let mut scratch = vec![JointAccum::default(); rest.len()];
        BlendJob {
            layers,
            additive,
            rest,
            threshold,
            scratch: &mut scratch,
            output: &mut out,
        }
        .run()
        .unwrap();
        out
    }

    /// Accumulates `(pose, weight, mask)` layers and finishes, on SoA poses.
    fn soa_blend(
        layers: &[(&[Transform], f32, Option<&JointMask>)],
        rest: &[Transform],
        threshold: f32,
    ) -> Vec<Transform> {
        let mut acc = vec![SoaAccum::ZERO; group_count(rest.len())];
        for &(p, w, m) in layers {
            let mask = m.map(|m| soa_mask(m.weights()));
            accumulate_soa(&mut acc, &soa(p), w, mask.as_deref());
        }
        let mut out = vec![SoaTransform::IDENTITY; acc.len()];
        finish_accum_soa(&acc, &soa(rest), threshold, &mut out);
        aos(&out, rest.len())
    }

    const TOLERANCE: f32 = 1e-6;

    /// N-way blend vs `BlendJob`, every rotation of a joint within 80° of the others.
    fn check_accumulate(seed: u64, joints: usize, count: usize, threshold: f32) {
        let mut rng = Rng(seed);
        let bases = bases(&mut rng, joints);
        let rest = pose(&mut rng, &bases, 0.7);
        let poses: Vec<_> = (0..count).map(|_| pose(&mut rng, &bases, 0.7)).collect();
        let weights: Vec<f32> = (0..count)
            .map(|_| {
                if rng.next() < 0.2 {
                    rng.range(0.0, 0.05) // Below the default threshold.
                } else {
                    rng.weight(0.0, 2.0)
                }
            })
            .collect();
        let masks: Vec<_> = (0..count).map(|_| rng.mask(joints)).collect();
        let layers: Vec<BlendLayer<'_>> = (0..count)
            .map(|i| BlendLayer {
                local: &poses[i],
                weight: weights[i],
                mask: masks[i].as_ref(),
            })
            .collect();
        let expected = blend_job(&layers, &[], &rest, threshold);
        let soa_layers: Vec<_> = (0..count)
            .map(|i| (&poses[i][..], weights[i], masks[i].as_ref()))
            .collect();
        let got = soa_blend(&soa_layers, &rest, threshold);
        let e = err(&got, &expected);
        assert!(e <= TOLERANCE, "seed {seed}: error {e:e}");
        for j in 0..joints {
            let reached = layers
                .iter()
                .any(|l| l.weight * l.mask.map_or(1.0, |m| m.weights()[j]) != 0.0);
            if !reached {
                assert_eq!(bits(&got[j]), bits(&rest[j]), "joint {j}: rest, exactly");
            }
        }
    }

    /// Override vs `lerp_poses` joint by joint (weight · mask per joint).
    fn check_override(seed: u64, joints: usize) {
        let mut rng = Rng(seed);
        let (b1, b2) = (bases(&mut rng, joints), bases(&mut rng, joints));
        let (base, layer) = (pose(&mut rng, &b1, 0.0), pose(&mut rng, &b2, 0.0));
        let weight = rng.weight(0.0, 1.0);
        let mask = rng.mask(joints);
        let mut out = soa(&base);
        let m = mask.as_ref().map(|m| soa_mask(m.weights()));
        override_soa(&mut out, &soa(&layer), weight, m.as_deref());
        let got = aos(&out, joints);
        let mut expected = base.clone();
        for j in 0..joints {
            let alpha = weight * mask.as_ref().map_or(1.0, |m| m.weights()[j]);
            let r = j..j + 1;
            lerp_poses(&base[r.clone()], &layer[r.clone()], alpha, &mut expected[r]).unwrap();
            if alpha == 0.0 {
                assert_eq!(bits(&got[j]), bits(&base[j]), "joint {j}: α 0 keeps out");
            }
            if alpha == 1.0 {
                assert_eq!(
                    bits(&got[j]),
                    bits(&layer[j]),
                    "joint {j}: α 1 copies layer"
                );
            }
        }
        let e = err(&got, &expected);
        assert!(e <= TOLERANCE, "seed {seed}: error {e:e}");
    }

    /// Additive vs `BlendJob` with `AdditiveLayer { delta: difference_pose(..) }`.
    fn check_additive(seed: u64, joints: usize) {
        let mut rng = Rng(seed);
        let b: Vec<_> = (0..3).map(|_| bases(&mut rng, joints)).collect();
        let base = pose(&mut rng, &b[0], 0.0);
        let target = pose(&mut rng, &b[1], 0.0);
        let reference = pose(&mut rng, &b[2], 0.0);
        let weight = match (rng.next() * 6.0) as u32 {
            0 => -1.0,
            1 => rng.range(-1.5, 0.0),
            _ => rng.weight(-1.5, 1.5),
        };
        let mask = rng.mask(joints);
        let mut delta = vec![Transform::IDENTITY; joints];
        difference_pose(&reference, &target, &mut delta).unwrap();
        let expected = blend_job(
            &[BlendLayer {
                local: &base,
                weight: 1.0,
                mask: None,
            }],
            &[AdditiveLayer {
                delta: &delta,
                weight,
                mask: mask.as_ref(),
            }],
            &reference,
            DEFAULT_BLEND_THRESHOLD,
        );
        let mut out = soa(&base);
        let m = mask.as_ref().map(|m| soa_mask(m.weights()));
        additive_soa(
            &mut out,
            &soa(&target),
            &soa(&reference),
            weight,
            m.as_deref(),
        );
        let got = aos(&out, joints);
        for j in 0..joints {
            if weight * mask.as_ref().map_or(1.0, |m| m.weights()[j]) == 0.0 {
                assert_eq!(
                    bits(&got[j]),
                    bits(&base[j]),
                    "joint {j}: weight 0 keeps out"
                );
            }
        }
        let e = err(&got, &expected);
        assert!(e <= TOLERANCE, "seed {seed} weight {weight}: error {e:e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]
        #[test]
        fn accumulate_matches_blend_job(
            seed in any::<u64>(),
            joints in 1usize..19,
            count in 1usize..6,
            threshold in prop_oneof![Just(DEFAULT_BLEND_THRESHOLD), 0.01f32..2.5],
        ) {
            check_accumulate(seed, joints, count, threshold);
        }

        #[test]
        fn override_matches_lerp_poses(seed in any::<u64>(), joints in 1usize..19) {
            check_override(seed, joints);
        }

        #[test]
        fn additive_matches_blend_job(seed in any::<u64>(), joints in 1usize..19) {
            check_additive(seed, joints);
        }
    }

    #[test]
    fn threshold_fills_in_rest_as_blend_job() {
        let mut rng = Rng(11);
        let bases = bases(&mut rng, 7);
        let (a, b, rest) = (
            pose(&mut rng, &bases, 0.7),
            pose(&mut rng, &bases, 0.7),
            pose(&mut rng, &bases, 0.7),
        );
        // One layer at 0.025 of 0.1: a quarter of it, three quarters rest.
        let got = soa_blend(&[(&a, 0.025, None)], &rest, DEFAULT_BLEND_THRESHOLD);
        let mut expected = a.clone();
        lerp_poses(&a, &rest, 0.75, &mut expected).unwrap();
        assert!(err(&got, &expected) <= TOLERANCE);
        let job = blend_job(
            &[BlendLayer {
                local: &a,
                weight: 0.025,
                mask: None,
            }],
            &[],
            &rest,
            DEFAULT_BLEND_THRESHOLD,
        );
        assert!(err(&got, &job) <= TOLERANCE);
        // Two masked layers summing to less than a high threshold, some joints to 0.
        let (ma, mb) = (
            JointMask::new(vec![0.0, 0.5, 1.0, 0.25, 0.0, 1.0, 0.75]).unwrap(),
            JointMask::new(vec![0.0, 1.0, 0.0, 0.5, 1.0, 1.0, 0.1]).unwrap(),
        );
        let threshold = 1.5;
        let got = soa_blend(
            &[(&a, 0.6, Some(&ma)), (&b, 0.7, Some(&mb))],
            &rest,
            threshold,
        );
        let job = blend_job(
            &[
                BlendLayer {
                    local: &a,
                    weight: 0.6,
                    mask: Some(&ma),
                },
                BlendLayer {
                    local: &b,
                    weight: 0.7,
                    mask: Some(&mb),
                },
            ],
            &[],
            &rest,
            threshold,
        );
        assert!(err(&got, &job) <= TOLERANCE, "{:e}", err(&got, &job));
        assert_eq!(bits(&got[0]), bits(&rest[0]), "no weight at all: rest");
        // Enough weight: the rest pose plays no part.
        let got = soa_blend(&[(&a, 0.3, None), (&b, 0.9, None)], &rest, 1.0);
        let mut expected = a.clone();
        lerp_poses(&a, &b, 0.75, &mut expected).unwrap();
        assert!(err(&got, &expected) <= TOLERANCE);
    }

    #[test]
    fn rotations_add_in_the_running_sums_hemisphere() {
        // q3 is more than 90° from the first contributor q1 but near the heavier q2: the
        // running sum (the rule here) keeps q3's sign, "first contributor" would flip it.
        let q1 = Quat::from_rotation_z(0.0);
        let q2 = Quat::from_rotation_z(2.0);
        let q3 = Quat::from_rotation_z(3.6);
        assert!(q1.dot(q3) < 0.0 && (q1 * 0.1 + q2 * 0.8).dot(q3) > 0.0);
        let one = |q: Quat| {
            [Transform {
                rotation: q,
                ..Transform::IDENTITY
            }]
        };
        let (p1, p2, p3) = (one(q1), one(q2), one(q3));
        let got = soa_blend(
            &[(&p1, 0.1, None), (&p2, 0.8, None), (&p3, 0.5, None)],
            &p1,
            0.1,
        );
        let expected = (q1 * 0.1 + q2 * 0.8 + q3 * 0.5).normalize();
        assert!(got[0].rotation.abs_diff_eq(expected, TOLERANCE));
        // Sign flips of the inputs change nothing but (perhaps) the output's sign.
        let got_flipped = soa_blend(
            &[(&p1, 0.1, None), (&p2, 0.8, None), (&one(-q3), 0.5, None)],
            &p1,
            0.1,
        );
        assert!(got_flipped[0].rotation.abs_diff_eq(expected, TOLERANCE));
    }

    #[test]
    fn weight_zero_and_empty_masks_change_nothing() {
        let mut rng = Rng(5);
        let b = bases(&mut rng, 6);
        let (base, layer) = (pose(&mut rng, &b, 3.0), pose(&mut rng, &b, 3.0));
        let (s, l) = (soa(&base), soa(&layer));
        let zero = soa_mask(&[0.0; 6]);
        let mut out = s.clone();
        override_soa(&mut out, &l, 0.0, None);
        override_soa(&mut out, &l, 1.0, Some(&zero));
        additive_soa(&mut out, &l, &s, 0.0, None);
        additive_soa(&mut out, &l, &s, -0.7, Some(&zero));
        assert_eq!(out, s);
        let mut acc = vec![SoaAccum::ZERO; s.len()];
        accumulate_soa(&mut acc, &s, 0.0, None);
        accumulate_soa(&mut acc, &s, 2.0, Some(&zero));
        assert!(acc.iter().all(|a| a.weight == Vec4::ZERO));
        override_soa(&mut out, &l, 1.0, None);
        assert_eq!(out, l, "weight 1 without mask: a copy");
    }

    #[test]
    fn soa_mask_pads_with_zero() {
        let m = soa_mask(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
        assert_eq!(
            m,
            vec![Vec4::new(0.1, 0.2, 0.3, 0.4), Vec4::new(0.5, 0.6, 0.0, 0.0)]
        );
        assert!(soa_mask(&[]).is_empty());
    }

    #[test]
    fn lerp_weights_follows_the_formula() {
        let layer = [1.0, -2.0, 0.5, 0.3];
        let start = [0.0, 2.0, 0.5, 0.1];
        let mut out = start;
        lerp_weights(&mut out, &layer, 0.25);
        for i in 0..4 {
            assert_eq!(out[i], start[i] + (layer[i] - start[i]) * 0.25);
        }
        let mut out = start;
        lerp_weights(&mut out, &layer, 0.0);
        assert_eq!(out, start);
        lerp_weights(&mut out, &layer, 1.0);
        assert_eq!(out, layer);
    }
}
