//! Sampling a [`SoaClip`] into an SoA pose, four joints per instruction.
//!
//! [`sample_soa`] is the SIMD kernel; [`sample_soa_reference`] computes the same pose joint by
//! joint with the scalar [`slerp_shortest`] and `Vec3` lerp, and is what tests hold the
//! kernel to.

use super::clip::{Channel, RotationPath, SoaClip, SoaCursor, CONSTANT};
use super::pose::{SoaQuat, SoaTransform, LANES};
use super::simd::sqrt4;
use crate::local_to_model::{check_len, JobError};
use crate::sampling::{slerp_shortest, EBERLY_U as U, EBERLY_V as V};
use crate::transform::Transform;
use glam::Vec4;

/// Samples a [`SoaClip`] at a clip-local time into an SoA pose (every joint of the
/// skeleton: unanimated ones get the rest pose).
pub struct SoaSamplingJob<'a> {
    /// The clip to sample.
    pub clip: &'a SoaClip,
    /// This playing instance's cursor (4 bytes; reset with `SoaCursor::default()`).
    pub cursor: &'a mut SoaCursor,
    /// Clip-local time, seconds; finite. Outside `[0, duration]` the end samples hold.
    pub time: f32,
    /// At least [`SoaClip::group_count`] groups.
    pub output: &'a mut [SoaTransform],
}

impl SoaSamplingJob<'_> {
    /// Checks the time and the output size.
    pub fn validate(&self) -> Result<(), JobError> {
        if !self.time.is_finite() {
            return Err(JobError::Invalid {
                what: "SoA sampling time",
                reason: format!("{} is not finite", self.time),
            });
        }
        check_len(
            "SoA sampling output",
            self.clip.group_count(),
            self.output.len(),
        )
    }

    /// Validates, then samples.
    pub fn run(&mut self) -> Result<(), JobError> {
        self.validate()?;
        sample_soa(self.clip, self.cursor, self.time, self.output);
        Ok(())
    }
}

/// Eberly's per-term coefficients `U[i]·t² − V[i]` for `t = α` and `t = 1 − α`, computed once
/// per sampled time: every group interpolates with the same fraction (STEP lanes, which
/// hold, take the nlerp form and do not use them).
pub(crate) struct SlerpCoefficients {
    alpha: Vec4,
    one_minus: Vec4,
    for_alpha: [Vec4; 8],
    for_one_minus: [Vec4; 8],
}

impl SlerpCoefficients {
    #[inline(always)]
    fn new(alpha: f32) -> Self {
        let one_minus = 1.0 - alpha;
        let (a2, b2) = (alpha * alpha, one_minus * one_minus);
        SlerpCoefficients {
            alpha: Vec4::splat(alpha),
            one_minus: Vec4::splat(one_minus),
            for_alpha: std::array::from_fn(|i| Vec4::splat(U[i] * a2 - V[i])),
            for_one_minus: std::array::from_fn(|i| Vec4::splat(U[i] * b2 - V[i])),
        }
    }

    /// The coefficients of a fraction per lane (the same arithmetic on each lane as
    /// [`SlerpCoefficients::new`] on one fraction).
    #[inline(always)]
    pub(crate) fn lanes(alpha: Vec4) -> Self {
        let one_minus = Vec4::ONE - alpha;
        let (a2, b2) = (alpha * alpha, one_minus * one_minus);
        SlerpCoefficients {
            alpha,
            one_minus,
            for_alpha: std::array::from_fn(|i| Vec4::splat(U[i]) * a2 - Vec4::splat(V[i])),
            for_one_minus: std::array::from_fn(|i| Vec4::splat(U[i]) * b2 - Vec4::splat(V[i])),
        }
    }
}

/// `sin(t·θ) / sin θ` per lane for `cos θ = x` (`xm1 = x − 1`), from the coefficients of
/// `t` — the same operations, in the same order, as the scalar weight.
#[inline(always)]
fn eberly_weight4(t: Vec4, coefficients: &[Vec4; 8], xm1: Vec4) -> Vec4 {
    let mut acc = Vec4::ONE;
    for c in coefficients.iter().rev() {
        acc = Vec4::ONE + *c * xm1 * acc;
    }
    t * acc
}

/// Normalized lerp of four quaternions (`a + (b − a)·α`, then `· 1/|q|`).
#[inline(always)]
pub(crate) fn nlerp4(a: &SoaQuat, b: &SoaQuat, alpha: Vec4) -> SoaQuat {
    let q = SoaQuat {
        x: a.x + (b.x - a.x) * alpha,
        y: a.y + (b.y - a.y) * alpha,
        z: a.z + (b.z - a.z) * alpha,
        w: a.w + (b.w - a.w) * alpha,
    };
    // Divided, as glam's `normalize` divides (bit-identical to the scalar nlerp).
    let len = sqrt4(q.dot(&q));
    SoaQuat {
        x: q.x / len,
        y: q.y / len,
        z: q.z / len,
        w: q.w / len,
    }
}

/// `slerp_shortest` on four lanes whose cosines are all ≥ 1/√2 (keys in one hemisphere).
#[inline(always)]
pub(crate) fn polynomial_slerp4(
    a: &SoaQuat,
    b: &SoaQuat,
    alpha: Vec4,
    k: &SlerpCoefficients,
) -> SoaQuat {
    let d = a.dot(b);
    // Lanes that hold (STEP, or exactly on a sample) take the nlerp form too: it returns `a`.
    let near = d.cmpgt(Vec4::splat(super::clip::NLERP_COS)) | alpha.cmpeq(Vec4::ZERO);
    let xm1 = d - Vec4::ONE;
    let wa = eberly_weight4(k.one_minus, &k.for_one_minus, xm1);
    let wb = eberly_weight4(k.alpha, &k.for_alpha, xm1);
    // Near lanes take nlerp's form exactly; the others slerp's weighted sum.
    let lerped = SoaQuat {
        x: Vec4::select(near, a.x + (b.x - a.x) * alpha, a.x * wa + b.x * wb),
        y: Vec4::select(near, a.y + (b.y - a.y) * alpha, a.y * wa + b.y * wb),
        z: Vec4::select(near, a.z + (b.z - a.z) * alpha, a.z * wa + b.z * wb),
        w: Vec4::select(near, a.w + (b.w - a.w) * alpha, a.w * wa + b.w * wb),
    };
    let len2 = lerped.dot(&lerped);
    // nlerp divides by the length (as glam's `normalize`); slerp takes one Newton step of
    // 1/|q|.
    let divisor = Vec4::select(near, sqrt4(len2), Vec4::ONE);
    let factor = Vec4::select(near, Vec4::ONE, Vec4::splat(1.5) - Vec4::splat(0.5) * len2);
    SoaQuat {
        x: lerped.x / divisor * factor,
        y: lerped.y / divisor * factor,
        z: lerped.z / divisor * factor,
        w: lerped.w / divisor * factor,
    }
}

/// Trigonometric slerp, lane by lane (keys more than 90° apart: rare in sampled motion).
#[cold]
pub(crate) fn trigonometric_slerp4(a: &SoaQuat, b: &SoaQuat, alpha: Vec4) -> SoaQuat {
    let mut out = *a;
    for i in 0..LANES {
        out.set_lane(i, slerp_shortest(a.lane(i), b.lane(i), alpha[i]));
    }
    out
}

/// The SoA sampling kernel: `output` must hold at least `clip.group_count()` groups (the
/// job checks). Allocates nothing.
///
/// (An AVX2 build of this kernel, and one interpolating two groups' rotations eight lanes
/// at a time, measured no faster on ozz's data: the time goes to loads and stores more than
/// to arithmetic. See BENCHMARKS.md.)
pub fn sample_soa(clip: &SoaClip, cursor: &mut SoaCursor, time: f32, output: &mut [SoaTransform]) {
    let at = clip.locate(time, cursor);
    let (k0, k1) = (clip.sample_keys(at.s0), clip.sample_keys(at.s1));
    let alpha = Vec4::splat(at.alpha);
    let coefficients = SlerpCoefficients::new(at.alpha);
    // Everything that does not change (and the padding lanes) at once, then the animated
    // channels only: no per-group branches on what is constant.
    let output = &mut output[..clip.groups.len()];
    output.copy_from_slice(&clip.constant);
    let paths = clip.paths_from(at.s0);
    for &g in &clip.animated_rotations {
        let g = g as usize;
        let r = &clip.groups[g].rotation;
        let (a, b) = (clip.load_quat(r, &k0), clip.load_quat(r, &k1));
        let alpha = alpha * r.lerp_lanes;
        output[g].rotation = match paths[g] {
            RotationPath::Nlerp => nlerp4(&a, &b, alpha),
            RotationPath::Polynomial => polynomial_slerp4(&a, &b, alpha, &coefficients),
            RotationPath::Trigonometric => trigonometric_slerp4(&a, &b, alpha),
        };
    }
    for &(g, which) in &clip.animated_vectors {
        let (g, layout) = (g as usize, &clip.groups[g as usize]);
        let ch = if which == 1 {
            &layout.translation
        } else {
            &layout.scale
        };
        let a = clip.load_vec3(ch, &k0);
        let v = a.lerp(&clip.load_vec3(ch, &k1), alpha * ch.lerp_lanes);
        if which == 1 {
            output[g].translation = v;
        } else {
            output[g].scale = v;
        }
    }
}

/// The scalar reference of [`sample_soa`]: the same samples and fraction, joint by joint,
/// with [`slerp_shortest`] and `Vec3` lerp, into an AoS pose of `clip.joint_count()` joints.
pub fn sample_soa_reference(
    clip: &SoaClip,
    cursor: &mut SoaCursor,
    time: f32,
    output: &mut [Transform],
) -> Result<(), JobError> {
    if !time.is_finite() {
        return Err(JobError::Invalid {
            what: "SoA sampling time",
            reason: format!("{time} is not finite"),
        });
    }
    check_len("SoA reference output", clip.joint_count(), output.len())?;
    let at = clip.locate(time, cursor);
    for (j, out) in output.iter_mut().enumerate().take(clip.joint_count()) {
        let (g, i) = (j / LANES, j % LANES);
        let (layout, constant) = (&clip.groups[g], clip.constant[g].lane(i));
        let r = &layout.rotation;
        out.rotation = if r.offset == CONSTANT {
            constant.rotation
        } else {
            let q = |s| {
                let c = |k| clip.lane_component(r, s, k, i, 4);
                glam::Quat::from_xyzw(c(0), c(1), c(2), c(3))
            };
            let alpha = at.alpha * r.lerp_lanes[i];
            if alpha == 0.0 {
                // A lane that holds (STEP, or exactly on a sample) returns its key,
                // normalized, as the kernel does (slerp at 0 is the same up to rounding).
                q(at.s0).normalize()
            } else {
                slerp_shortest(q(at.s0), q(at.s1), alpha)
            }
        };
        let v3 = |ch: &Channel, fallback: glam::Vec3| {
            if ch.offset == CONSTANT {
                fallback
            } else {
                let v = |s| {
                    let c = |k| clip.lane_component(ch, s, k, i, 3);
                    glam::Vec3::new(c(0), c(1), c(2))
                };
                let (a, b) = (v(at.s0), v(at.s1));
                a + (b - a) * (at.alpha * ch.lerp_lanes[i])
            }
        };
        out.translation = v3(&layout.translation, constant.translation);
        out.scale = v3(&layout.scale, constant.scale);
    }
    Ok(())
}
