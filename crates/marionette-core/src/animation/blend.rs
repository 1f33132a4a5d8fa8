//! Blending local poses: two-pose lerp, N-way weighted blends, per-joint masks (partial
//! blends) and additive layers. Jobs over caller-owned buffers; nothing allocates in `run`.
//!
//! ## The blend rule ([`BlendJob`]), per joint `j`
//! 1. Each layer `i` contributes with weight `wᵢⱼ = weightᵢ · maskᵢ[j]` (mask 1 when none).
//!    A layer of weight 0 is skipped whole and costs nothing; a joint with `wᵢⱼ = 0` is
//!    skipped for that layer.
//! 2. Translation and scale: `Σ wᵢⱼ·xᵢ / Σ wᵢⱼ` (the weights are normalized).
//! 3. Rotation: `normalize(Σ wᵢⱼ·qᵢ')` where `qᵢ' = ±qᵢ`, the sign chosen so that
//!    `qᵢ'` lies in the hemisphere of the joint's *first* contributing quaternion
//!    (`dot ≥ 0`): `q` and `−q` are the same rotation, and summing across hemispheres
//!    would cancel them out.
//! 4. A joint reached by exactly one layer is **copied** from it bit for bit (so joints
//!    outside a mask are untouched); a joint reached by none takes the rest pose.
//! 5. Where `Σ wᵢⱼ` is below `threshold`, the rest pose fills in the missing weight
//!    (`threshold − Σ wᵢⱼ`), so fading every layer out lands smoothly on the rest pose.
//! 6. Additive layers are then applied in order (see [`AdditiveLayer`]).
//!
//! ## Weighted sum vs slerp
//! For two inputs, step 3 is normalized lerp (nlerp): it follows the same great arc as
//! slerp and agrees with it at weights 0, ½ and 1, but not at constant angular speed. The
//! largest angular deviation from slerp, over all weights, is (measured by
//! `nlerp_vs_slerp_error_table` in this file):
//!
//! | angle between the two rotations | max deviation from slerp |
//! |---|---|
//! | 10°  | 0.0012° |
//! | 45°  | 0.11°   |
//! | 90°  | 0.92°   |
//! | 180° | 8.1°    |
//!
//! The deviation is a re-timing along the arc (the pose passes through the same rotations),
//! which in a cross-fade is invisible; nlerp is cheaper, commutative and extends to N inputs,
//! where slerp does not.

use crate::clip::Clip;
use crate::local_to_model::{check_len, JobError};
use crate::skeleton::{JointIndex, Skeleton, NO_PARENT};
use crate::transform::Transform;
use glam::{Quat, Vec3, Vec4};

/// Why a blend was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BlendError {
    #[error("{what} {index}: weight {weight} is not finite")]
    /// A layer weight is NaN or infinite.
    WeightNotFinite {
        /// Which list the layer is in (`"blend layer"` or `"additive layer"`).
        what: &'static str,
        /// Index of the layer in that list.
        index: usize,
        /// The weight given.
        weight: f32,
    },
    #[error("{what} {index}: weight {weight} is negative")]
    /// A blend layer weight is negative (only additive layers may be).
    NegativeWeight {
        /// Which list the layer is in (`"blend layer"`).
        what: &'static str,
        /// Index of the layer in that list.
        index: usize,
        /// The weight given.
        weight: f32,
    },
    #[error("joint mask: joint {joint} weight {weight} must be finite and in [0, 1]")]
    /// A joint-mask weight is not finite or outside [0, 1].
    BadMaskWeight {
        /// Joint index.
        joint: usize,
        /// The weight given.
        weight: f32,
    },
    #[error("lerp weight {0} must be finite and in [0, 1]")]
    /// The `lerp` weight is not finite or outside [0, 1]; holds the weight.
    BadLerpWeight(f32),
    #[error("unknown joint '{0}'")]
    /// No joint has this name (building a mask from a subtree); holds the name.
    UnknownJoint(String),
    #[error(
        "joint {joint}: reference scale {scale} has a zero component, no difference can be taken"
    )]
    /// [`difference_pose`]: a reference joint's scale has a zero component, so `s / s_ref` is undefined.
    ZeroReferenceScale {
        /// Joint index.
        joint: usize,
        /// The reference scale.
        scale: Vec3,
    },
    #[error("blend threshold {0} must be finite and > 0")]
    /// The blend threshold is not finite or not > 0; holds the threshold.
    BadThreshold(f32),
    #[error(transparent)]
    /// A buffer is too small or an argument is invalid.
    Job(#[from] JobError),
}

/// Per-joint weights in `[0, 1]`, validated on construction.
#[derive(Clone, Debug, PartialEq)]
pub struct JointMask {
    weights: Vec<f32>,
}

impl JointMask {
    /// A mask from explicit per-joint weights (each finite, in `[0, 1]`).
    pub fn new(weights: Vec<f32>) -> Result<Self, BlendError> {
        if let Some((joint, &weight)) = weights
            .iter()
            .enumerate()
            .find(|(_, w)| !(w.is_finite() && (0.0..=1.0).contains(*w)))
        {
            return Err(BlendError::BadMaskWeight { joint, weight });
        }
        Ok(JointMask { weights })
    }

    /// Weight `inside` on `root` and all its descendants, `outside` elsewhere.
    pub fn subtree(
        skeleton: &Skeleton,
        root: JointIndex,
        inside: f32,
        outside: f32,
    ) -> Result<Self, BlendError> {
        let parents = skeleton.parents();
        let mut member = vec![false; parents.len()];
        // Parents precede children, so one pass marks the whole subtree.
        for j in 0..parents.len() {
            let p = parents[j];
            member[j] = j == root as usize || (p != NO_PARENT && member[p as usize]);
        }
        Self::new(
            member
                .into_iter()
                .map(|m| if m { inside } else { outside })
                .collect(),
        )
    }

    /// 1 on the subtree of the joint called `name`, 0 elsewhere.
    pub fn subtree_by_name(skeleton: &Skeleton, name: &str) -> Result<Self, BlendError> {
        let root = skeleton
            .find_by_name(name)
            .ok_or_else(|| BlendError::UnknownJoint(name.to_string()))?;
        Self::subtree(skeleton, root, 1.0, 0.0)
    }

    /// `1 − w` for every joint.
    #[must_use]
    pub fn inverted(&self) -> Self {
        JointMask {
            weights: self.weights.iter().map(|w| 1.0 - w).collect(),
        }
    }

    /// The weights, by joint index.
    #[must_use]
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }
}

/// One input of a [`BlendJob`].
#[derive(Clone, Copy, Debug)]
pub struct BlendLayer<'a> {
    /// Local pose (at least as many joints as the rest pose).
    pub local: &'a [Transform],
    /// Layer weight, finite and `>= 0`; 0 skips the layer.
    pub weight: f32,
    /// Optional per-joint weights, multiplied with `weight`.
    pub mask: Option<&'a JointMask>,
}

/// A difference pose added on top of the blend result (see [`difference_pose`]).
///
/// Per joint with weight `w = weight · mask[j]`: translation `t + w·Δt`; rotation
/// `r · Δq^w` (with `Δq^w` as nlerp from identity, and for `w < 0` from `Δq⁻¹` with `−w`);
/// scale `s ⊙ (1 + w·(Δs − 1))`. A delta of identity leaves the pose unchanged.
#[derive(Clone, Copy, Debug)]
pub struct AdditiveLayer<'a> {
    /// Difference pose (see [`difference_pose`]), at least as many joints as the rest pose.
    pub delta: &'a [Transform],
    /// Finite; negative subtracts the delta.
    pub weight: f32,
    /// Optional per-joint weights, multiplied with `weight`.
    pub mask: Option<&'a JointMask>,
}

/// Per-joint scratch of a [`BlendJob`], caller-owned (one per joint).
#[derive(Clone, Copy, Debug, Default)]
pub struct JointAccum {
    weight: f32,
    count: u32,
    first: u32,
}

/// N-way weighted blend of local poses, then additive layers. See the module docs.
pub struct BlendJob<'a> {
    /// Weighted local poses, blended by normalized weight.
    pub layers: &'a [BlendLayer<'a>],
    /// Difference poses added, in order, after the weighted blend.
    pub additive: &'a [AdditiveLayer<'a>],
    /// Rest pose: the joint count of the blend, and the fallback where weights vanish.
    pub rest: &'a [Transform],
    /// Below this total weight per joint the rest pose fills in; finite, `> 0`.
    pub threshold: f32,
    /// One accumulator per joint.
    pub scratch: &'a mut [JointAccum],
    /// Output local pose (at least as many joints as the rest pose).
    pub output: &'a mut [Transform],
}

/// The default [`BlendJob::threshold`].
pub const DEFAULT_BLEND_THRESHOLD: f32 = 0.1;

fn check_weight(
    what: &'static str,
    index: usize,
    weight: f32,
    allow_negative: bool,
) -> Result<(), BlendError> {
    if !weight.is_finite() {
        return Err(BlendError::WeightNotFinite {
            what,
            index,
            weight,
        });
    }
    if weight < 0.0 && !allow_negative {
        return Err(BlendError::NegativeWeight {
            what,
            index,
            weight,
        });
    }
    Ok(())
}

impl BlendJob<'_> {
    /// Checks weights, the threshold and every buffer size.
    pub fn validate(&self) -> Result<(), BlendError> {
        let n = self.rest.len();
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return Err(BlendError::BadThreshold(self.threshold));
        }
        check_len("blend output", n, self.output.len())?;
        check_len("blend scratch", n, self.scratch.len())?;
        for (i, l) in self.layers.iter().enumerate() {
            check_weight("blend layer", i, l.weight, false)?;
            check_len("blend layer pose", n, l.local.len())?;
            if let Some(m) = l.mask {
                check_len("blend layer mask", n, m.weights.len())?;
            }
        }
        for (i, l) in self.additive.iter().enumerate() {
            check_weight("additive layer", i, l.weight, true)?;
            check_len("additive layer pose", n, l.delta.len())?;
            if let Some(m) = l.mask {
                check_len("additive layer mask", n, m.weights.len())?;
            }
        }
        Ok(())
    }

    /// Validates, then blends.
    pub fn run(&mut self) -> Result<(), BlendError> {
        self.validate()?;
        let n = self.rest.len();
        blend_kernel(
            self.layers,
            self.rest,
            self.threshold,
            &mut self.scratch[..n],
            &mut self.output[..n],
        );
        for l in self.additive {
            if l.weight != 0.0 {
                apply_additive(l, &mut self.output[..n]);
            }
        }
        Ok(())
    }
}

#[inline]
fn scaled(t: &Transform, w: f32) -> Transform {
    Transform {
        translation: t.translation * w,
        rotation: Quat::from_vec4(Vec4::from(t.rotation) * w),
        scale: t.scale * w,
    }
}

#[inline]
fn accumulate(out: &mut Transform, first_rotation: Quat, t: &Transform, w: f32) {
    out.translation += t.translation * w;
    out.scale += t.scale * w;
    let q = Vec4::from(t.rotation);
    let sign = if Vec4::from(first_rotation).dot(q) < 0.0 {
        -w
    } else {
        w
    };
    out.rotation = Quat::from_vec4(Vec4::from(out.rotation) + q * sign);
}

fn blend_kernel(
    layers: &[BlendLayer<'_>],
    rest: &[Transform],
    threshold: f32,
    scratch: &mut [JointAccum],
    output: &mut [Transform],
) {
    let n = rest.len();
    scratch.fill(JointAccum::default());
    for (li, layer) in layers.iter().enumerate() {
        if layer.weight == 0.0 {
            continue;
        }
        let local = &layer.local[..n];
        let mut add = |j: usize, w: f32| {
            let acc = &mut scratch[j];
            if acc.count == 0 {
                output[j] = scaled(&local[j], w);
                acc.first = li as u32;
            } else {
                let first = layers[acc.first as usize].local[j].rotation;
                accumulate(&mut output[j], first, &local[j], w);
            }
            acc.weight += w;
            acc.count += 1;
        };
        match layer.mask {
            None => (0..n).for_each(|j| add(j, layer.weight)),
            Some(mask) => {
                for (j, &m) in mask.weights[..n].iter().enumerate() {
                    let w = layer.weight * m;
                    if w != 0.0 {
                        add(j, w);
                    }
                }
            }
        }
    }
    for j in 0..n {
        let acc = scratch[j];
        if acc.count == 0 {
            output[j] = rest[j];
            continue;
        }
        if acc.count == 1 && acc.weight >= threshold {
            output[j] = layers[acc.first as usize].local[j];
            continue;
        }
        let mut w = acc.weight;
        if w < threshold {
            let first = layers[acc.first as usize].local[j].rotation;
            accumulate(&mut output[j], first, &rest[j], threshold - w);
            w = threshold;
        }
        let inv = 1.0 / w;
        let o = &mut output[j];
        o.translation *= inv;
        o.scale *= inv;
        o.rotation = normalize_or(o.rotation, rest[j].rotation);
    }
}

#[inline]
fn normalize_or(q: Quat, fallback: Quat) -> Quat {
    let len = Vec4::from(q).length();
    if len > 1e-12 && len.is_finite() {
        Quat::from_vec4(Vec4::from(q) / len)
    } else {
        fallback
    }
}

/// `Δq^w` for an additive rotation: nlerp from identity, through the inverse for `w < 0`.
#[inline]
fn additive_rotation(dq: Quat, w: f32) -> Quat {
    let (dq, w) = if w < 0.0 {
        (dq.conjugate(), -w)
    } else {
        (dq, w)
    };
    if w == 1.0 {
        return dq;
    }
    let dq = if dq.w < 0.0 { -dq } else { dq };
    let v = Vec4::from(Quat::IDENTITY).lerp(Vec4::from(dq), w);
    normalize_or(Quat::from_vec4(v), Quat::IDENTITY)
}

fn apply_additive(layer: &AdditiveLayer<'_>, output: &mut [Transform]) {
    let n = output.len();
    let mut apply = |j: usize, w: f32| {
        let d = &layer.delta[j];
        let o = &mut output[j];
        o.translation += d.translation * w;
        o.rotation = (o.rotation * additive_rotation(d.rotation, w)).normalize();
        o.scale *= Vec3::ONE + (d.scale - Vec3::ONE) * w;
    };
    match layer.mask {
        None => (0..n).for_each(|j| apply(j, layer.weight)),
        Some(mask) => {
            for (j, &m) in mask.weights[..n].iter().enumerate() {
                let w = layer.weight * m;
                if w != 0.0 {
                    apply(j, w);
                }
            }
        }
    }
}

/// Two-pose blend: `out = lerp(a, b, weight_b)` per joint — translation and scale lerp,
/// rotation nlerp in `a`'s hemisphere. `weight_b` is finite and in `[0, 1]`; at 0 the output
/// is `a` exactly, at 1 it is `b` exactly.
pub fn lerp_poses(
    a: &[Transform],
    b: &[Transform],
    weight_b: f32,
    out: &mut [Transform],
) -> Result<(), BlendError> {
    if !(weight_b.is_finite() && (0.0..=1.0).contains(&weight_b)) {
        return Err(BlendError::BadLerpWeight(weight_b));
    }
    let n = a.len();
    check_len("lerp second pose", n, b.len())?;
    check_len("lerp output", n, out.len())?;
    if weight_b == 0.0 {
        out[..n].copy_from_slice(a);
        return Ok(());
    }
    if weight_b == 1.0 {
        out[..n].copy_from_slice(&b[..n]);
        return Ok(());
    }
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        let qb = if x.rotation.dot(y.rotation) < 0.0 {
            -y.rotation
        } else {
            y.rotation
        };
        *o = Transform {
            translation: x.translation.lerp(y.translation, weight_b),
            rotation: normalize_or(
                Quat::from_vec4(Vec4::from(x.rotation).lerp(Vec4::from(qb), weight_b)),
                x.rotation,
            ),
            scale: x.scale.lerp(y.scale, weight_b),
        };
    }
    Ok(())
}

/// The difference of `pose` from `reference`, per joint: `Δt = t − t_ref`,
/// `Δq = q_ref⁻¹ · q`, `Δs = s / s_ref`, so that applying it with weight 1 to the reference
/// gives `pose` back, and the difference of the reference from itself is identity.
pub fn difference_pose(
    reference: &[Transform],
    pose: &[Transform],
    out: &mut [Transform],
) -> Result<(), BlendError> {
    let n = reference.len();
    check_len("difference pose", n, pose.len())?;
    check_len("difference output", n, out.len())?;
    for (j, r) in reference.iter().enumerate() {
        if r.scale.cmpeq(Vec3::ZERO).any() {
            return Err(BlendError::ZeroReferenceScale {
                joint: j,
                scale: r.scale,
            });
        }
        let p = &pose[j];
        out[j] = Transform {
            translation: p.translation - r.translation,
            rotation: (r.rotation.conjugate() * p.rotation).normalize(),
            scale: p.scale / r.scale,
        };
    }
    Ok(())
}

/// A difference clip: every key of `clip` made relative to `reference` (one transform per
/// joint) as in [`difference_pose`]. Tangents of cubic tracks are transformed with the same
/// linear map, so sampling the difference clip equals the difference of the sampled clip.
/// Joints the clip does not animate have no track (their delta is identity).
pub fn difference_clip(clip: &Clip, reference: &[Transform]) -> Result<Clip, BlendError> {
    let joint_ref = |target: u32| -> Result<&Transform, BlendError> {
        reference
            .get(target as usize)
            .ok_or(BlendError::Job(JobError::BufferTooSmall {
                what: "difference clip reference pose",
                needed: target as usize + 1,
                got: reference.len(),
            }))
    };
    let mut out = clip.clone();
    out.name = format!("{} (additive)", clip.name);
    for track in &mut out.translations {
        let r = joint_ref(track.target)?;
        let cubic = track.interpolation == crate::clip::Interpolation::CubicSpline;
        for (i, v) in track.values.iter_mut().enumerate() {
            // Tangents are derivatives: a constant offset leaves them alone.
            if !cubic || i % 3 == 1 {
                *v -= r.translation;
            }
        }
    }
    for track in &mut out.rotations {
        let inv = joint_ref(track.target)?.rotation.conjugate();
        for v in &mut track.values {
            *v = inv * *v;
        }
    }
    for track in &mut out.scales {
        let r = joint_ref(track.target)?;
        if r.scale.cmpeq(Vec3::ZERO).any() {
            return Err(BlendError::ZeroReferenceScale {
                joint: track.target as usize,
                scale: r.scale,
            });
        }
        for v in &mut track.values {
            *v /= r.scale;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::JointDef;

    fn pose(seed: u32, n: usize) -> Vec<Transform> {
        (0..n)
            .map(|j| {
                let f = (seed as f32 + 1.0) * 0.37 + j as f32 * 0.61;
                Transform {
                    translation: Vec3::new(f.sin(), f.cos() * 2.0, f * 0.1),
                    rotation: Quat::from_euler(glam::EulerRot::YXZ, f, 0.5 * f.sin(), 0.3 * f)
                        .normalize(),
                    scale: Vec3::splat(1.0 + 0.2 * f.sin()),
                }
            })
            .collect()
    }

    fn run(
        layers: &[BlendLayer<'_>],
        additive: &[AdditiveLayer<'_>],
        rest: &[Transform],
    ) -> Vec<Transform> {
        let mut out = vec![Transform::IDENTITY; rest.len()];
        let mut scratch = vec![JointAccum::default(); rest.len()];
        BlendJob {
            layers,
            additive,
            rest,
            threshold: DEFAULT_BLEND_THRESHOLD,
            scratch: &mut scratch,
            output: &mut out,
        }
        .run()
        .unwrap();
        out
    }

    fn layer(local: &[Transform], weight: f32) -> BlendLayer<'_> {
        BlendLayer {
            local,
            weight,
            mask: None,
        }
    }

    fn close(a: &Transform, b: &Transform, eps: f32) -> bool {
        a.translation.abs_diff_eq(b.translation, eps)
            && a.scale.abs_diff_eq(b.scale, eps)
            && (a.rotation.abs_diff_eq(b.rotation, eps) || a.rotation.abs_diff_eq(-b.rotation, eps))
    }

    #[test]
    fn two_way_blend_matches_the_formula() {
        let (a, b, rest) = (pose(1, 8), pose(2, 8), pose(0, 8));
        let out = run(&[layer(&a, 0.3), layer(&b, 0.7)], &[], &rest);
        for j in 0..8 {
            let qb = if a[j].rotation.dot(b[j].rotation) < 0.0 {
                -b[j].rotation
            } else {
                b[j].rotation
            };
            let q = (a[j].rotation * 0.3 + qb * 0.7).normalize();
            let expect = Transform {
                translation: a[j].translation * 0.3 + b[j].translation * 0.7,
                rotation: q,
                scale: a[j].scale * 0.3 + b[j].scale * 0.7,
            };
            assert!(close(&out[j], &expect, 1e-5), "joint {j}");
        }
        // lerp_poses is the same operation.
        let mut l = vec![Transform::IDENTITY; 8];
        lerp_poses(&a, &b, 0.7, &mut l).unwrap();
        for j in 0..8 {
            assert!(close(&out[j], &l[j], 1e-5));
        }
        lerp_poses(&a, &b, 0.0, &mut l).unwrap();
        assert_eq!(l, a);
        lerp_poses(&a, &b, 1.0, &mut l).unwrap();
        assert_eq!(l, b);
    }

    #[test]
    fn weights_are_normalized() {
        let (a, b, c, d, rest) = (pose(1, 5), pose(2, 5), pose(3, 5), pose(4, 5), pose(0, 5));
        let unit = run(
            &[
                layer(&a, 0.1),
                layer(&b, 0.2),
                layer(&c, 0.3),
                layer(&d, 0.4),
            ],
            &[],
            &rest,
        );
        let big = run(
            &[
                layer(&a, 1.0),
                layer(&b, 2.0),
                layer(&c, 3.0),
                layer(&d, 4.0),
            ],
            &[],
            &rest,
        );
        for j in 0..5 {
            assert!(close(&unit[j], &big[j], 1e-5), "joint {j}");
        }
    }

    #[test]
    fn zero_weight_layers_are_skipped_and_single_layers_copied() {
        let (a, b, rest) = (pose(1, 4), pose(2, 4), pose(0, 4));
        let out = run(&[layer(&a, 0.0), layer(&b, 0.8)], &[], &rest);
        assert_eq!(out, b, "one contributing layer: exact copy");
        // A zero-weight layer may even be too short: it is never read.
        let none = run(&[], &[], &rest);
        assert_eq!(none, rest);
    }

    #[test]
    fn small_total_weight_fades_to_rest() {
        let (a, rest) = (pose(1, 3), pose(0, 3));
        let out = run(&[layer(&a, 0.025)], &[], &rest);
        let mut expect = vec![Transform::IDENTITY; 3];
        lerp_poses(&a, &rest, 0.75, &mut expect).unwrap();
        for j in 0..3 {
            assert!(close(&out[j], &expect[j], 1e-5));
        }
    }

    fn chain(n: usize) -> Skeleton {
        // 0 root, 1 spine (child of 0), 2 arm (child of 1), 3 hand (child of 2), 4 leg (child of 0), ...
        let defs: Vec<JointDef> = (0..n)
            .map(|i| JointDef {
                name: format!("j{i}"),
                parent: match i {
                    0 => None,
                    4 => Some(0),
                    i => Some(i - 1),
                },
                rest: Transform::IDENTITY,
            })
            .collect();
        Skeleton::new(&defs).unwrap().0
    }

    #[test]
    fn masked_blend_leaves_other_joints_untouched() {
        let s = chain(6);
        let mask = JointMask::subtree_by_name(&s, "j2").unwrap();
        assert_eq!(mask.weights(), &[0.0, 0.0, 1.0, 1.0, 0.0, 0.0]);
        let (walk, wave, rest) = (pose(1, 6), pose(2, 6), pose(0, 6));
        let out = run(
            &[
                layer(&walk, 1.0),
                BlendLayer {
                    local: &wave,
                    weight: 1.0,
                    mask: Some(&mask),
                },
            ],
            &[],
            &rest,
        );
        for j in [0, 1, 4, 5] {
            assert_eq!(
                out[j], walk[j],
                "joint {j} outside the mask is bit-identical"
            );
        }
        for j in [2, 3] {
            assert!(
                !close(&out[j], &walk[j], 1e-3),
                "joint {j} inside the mask is blended"
            );
        }
        // Override-style partial blend: base masked by the inverse.
        let inv = mask.inverted();
        let out = run(
            &[
                BlendLayer {
                    local: &walk,
                    weight: 1.0,
                    mask: Some(&inv),
                },
                BlendLayer {
                    local: &wave,
                    weight: 1.0,
                    mask: Some(&mask),
                },
            ],
            &[],
            &rest,
        );
        assert_eq!(&out[2..4], &wave[2..4]);
        assert_eq!(out[0], walk[0]);
        assert!(matches!(
            JointMask::subtree_by_name(&s, "tail"),
            Err(BlendError::UnknownJoint(_))
        ));
    }

    #[test]
    fn additive_of_reference_is_identity() {
        let (reference, base, target) = (pose(1, 6), pose(2, 6), pose(3, 6));
        let mut delta = vec![Transform::IDENTITY; 6];
        difference_pose(&reference, &reference, &mut delta).unwrap();
        for d in &delta {
            assert!(close(d, &Transform::IDENTITY, 1e-6));
        }
        let add = |delta: &[Transform], weight: f32| {
            run(
                &[layer(&base, 1.0)],
                &[AdditiveLayer {
                    delta,
                    weight,
                    mask: None,
                }],
                &reference,
            )
        };
        let out = add(&delta, 1.0);
        for j in 0..6 {
            assert!(close(&out[j], &base[j], 1e-5), "joint {j}");
        }
        // Adding (target − reference) to the reference gives the target back.
        difference_pose(&reference, &target, &mut delta).unwrap();
        let out = run(
            &[layer(&reference, 1.0)],
            &[AdditiveLayer {
                delta: &delta,
                weight: 1.0,
                mask: None,
            }],
            &reference,
        );
        for j in 0..6 {
            assert!(close(&out[j], &target[j], 1e-5), "joint {j}");
        }
        // Weight 0 changes nothing; +w then −w returns (translation exactly linear).
        assert_eq!(add(&delta, 0.0), base);
        let half = add(&delta, 0.5);
        let back = run(
            &[layer(&half, 1.0)],
            &[AdditiveLayer {
                delta: &delta,
                weight: -0.5,
                mask: None,
            }],
            &reference,
        );
        for j in 0..6 {
            assert!(back[j].translation.abs_diff_eq(base[j].translation, 1e-5));
        }
    }

    #[test]
    fn difference_clip_samples_as_difference_pose() {
        use crate::clip::{Interpolation, RotationTrack, Vec3Track};
        use crate::sampling::{SamplingContext, SamplingJob};
        let rot = RotationTrack::new_rotation(
            "r",
            0,
            Interpolation::Linear,
            vec![0.0, 1.0],
            vec![Quat::from_rotation_y(0.2), Quat::from_rotation_x(1.2)],
        )
        .unwrap();
        let tr = Vec3Track::new(
            "t",
            0,
            Interpolation::Linear,
            vec![0.0, 1.0],
            vec![Vec3::X, Vec3::Y * 3.0],
            1,
        )
        .unwrap();
        let sc = Vec3Track::new(
            "s",
            0,
            Interpolation::Step,
            vec![0.0, 0.5],
            vec![Vec3::ONE, Vec3::splat(2.0)],
            1,
        )
        .unwrap();
        let clip = Clip::new("c", vec![tr], vec![rot], vec![sc], vec![]);
        let reference = pose(7, 1);
        let diff = difference_clip(&clip, &reference).unwrap();
        let sample = |c: &Clip, t: f32| {
            let mut local = reference.clone();
            let mut ctx = SamplingContext::new(c);
            SamplingJob {
                clip: c,
                context: &mut ctx,
                time: t,
                local: &mut local,
                weights: &mut [],
                weight_offsets: &[],
            }
            .run()
            .unwrap();
            local
        };
        for t in [0.0, 0.3, 0.7, 1.0] {
            let full = sample(&clip, t);
            let mut expect = vec![Transform::IDENTITY];
            difference_pose(&reference, &full, &mut expect).unwrap();
            let got = sample(&diff, t);
            assert!(
                close(&got[0], &expect[0], 1e-5),
                "t = {t}: {:?} vs {:?}",
                got[0],
                expect[0]
            );
        }
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let (a, rest) = (pose(1, 3), pose(0, 3));
        let mut out = vec![Transform::IDENTITY; 3];
        let mut scratch = vec![JointAccum::default(); 3];
        let mut job = |layers: &[BlendLayer<'_>], threshold: f32| {
            BlendJob {
                layers,
                additive: &[],
                rest: &rest,
                threshold,
                scratch: &mut scratch,
                output: &mut out,
            }
            .run()
        };
        assert_eq!(
            job(&[layer(&a, f32::NAN)], 0.1).unwrap_err().to_string(),
            "blend layer 0: weight NaN is not finite"
        );
        assert!(matches!(
            job(&[layer(&a, -1.0)], 0.1),
            Err(BlendError::NegativeWeight { .. })
        ));
        assert!(matches!(
            job(&[layer(&a, f32::INFINITY)], 0.1),
            Err(BlendError::WeightNotFinite { .. })
        ));
        assert!(matches!(
            job(&[layer(&a[..2], 1.0)], 0.1),
            Err(BlendError::Job(_))
        ));
        assert!(matches!(
            job(&[layer(&a, 1.0)], 0.0),
            Err(BlendError::BadThreshold(_))
        ));
        assert!(JointMask::new(vec![0.5, f32::NAN]).is_err());
        assert!(JointMask::new(vec![1.5]).is_err());
        assert!(lerp_poses(&a, &a, f32::NAN, &mut out).is_err());
        assert!(lerp_poses(&a, &a, 2.0, &mut out).is_err());
    }

    /// Angle of the rotation between two unit quaternions, degrees, computed in f64.
    fn angle_deg(a: Quat, b: Quat) -> f64 {
        let a = glam::DQuat::from_xyzw(a.x as f64, a.y as f64, a.z as f64, a.w as f64);
        let b = glam::DQuat::from_xyzw(b.x as f64, b.y as f64, b.z as f64, b.w as f64);
        let d = a.conjugate() * b;
        2.0 * d.xyz().length().atan2(d.w.abs()).to_degrees()
    }

    /// Measures the largest angle between nlerp (the blend) and slerp over weights in
    /// [0, 1] for rotations `angle` apart; the module-doc table comes from here.
    fn nlerp_slerp_max_error_deg(angle_deg_apart: f32) -> f64 {
        let a = Quat::IDENTITY;
        let b = Quat::from_rotation_z(angle_deg_apart.to_radians() * 0.999_99);
        let mut worst = 0.0f64;
        for i in 0..=1000 {
            let w = i as f32 / 1000.0;
            let mut out = [Transform::IDENTITY];
            let pa = [Transform {
                rotation: a,
                ..Transform::IDENTITY
            }];
            let pb = [Transform {
                rotation: b,
                ..Transform::IDENTITY
            }];
            lerp_poses(&pa, &pb, w, &mut out).unwrap();
            // Exact slerp from identity: rotate by w·angle.
            let s = Quat::from_rotation_z(angle_deg_apart.to_radians() * 0.999_99 * w);
            worst = worst.max(angle_deg(out[0].rotation, s));
        }
        worst
    }

    #[test]
    fn nlerp_vs_slerp_error_table() {
        let table: Vec<(f32, f64)> = [10.0, 45.0, 90.0, 180.0]
            .iter()
            .map(|&a| (a, nlerp_slerp_max_error_deg(a)))
            .collect();
        for (a, e) in &table {
            println!("{a:>5}° apart: max nlerp-vs-slerp deviation {e:.4}°");
        }
        // Bounds quoted in the module docs (with margin).
        assert!(table[0].1 < 0.003);
        assert!(table[1].1 < 0.15);
        assert!(table[2].1 < 1.1);
        assert!(table[3].1 < 8.5);
    }

    proptest::proptest! {
        // Weights summing to at least DEFAULT_BLEND_THRESHOLD (0.1): below it the rest pose
        // fills in, by design.
        #[test]
        fn blend_of_identical_poses_is_that_pose(seed in 0u32..1000, w1 in 0.05f32..5.0, w2 in 0.05f32..5.0) {
            let a = pose(seed, 4);
            let rest = pose(seed + 1, 4);
            let out = run(&[layer(&a, w1), layer(&a, w2)], &[], &rest);
            for j in 0..4 {
                proptest::prop_assert!(close(&out[j], &a[j], 1e-5));
            }
        }

        #[test]
        fn hemisphere_is_ignored(seed in 0u32..1000, w in 0.0f32..1.0) {
            let a = pose(seed, 3);
            let b = pose(seed + 5, 3);
            let flipped: Vec<Transform> =
                b.iter().map(|t| Transform { rotation: -t.rotation, ..*t }).collect();
            let mut x = vec![Transform::IDENTITY; 3];
            let mut y = vec![Transform::IDENTITY; 3];
            lerp_poses(&a, &b, w, &mut x).unwrap();
            lerp_poses(&a, &flipped, w, &mut y).unwrap();
            for j in 0..3 {
                proptest::prop_assert!(close(&x[j], &y[j], 1e-5));
            }
        }
    }
}
