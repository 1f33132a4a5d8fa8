//! Inertialization (Bollo, "Inertialization: High-Performance Animation Transitions in
//! Gears of War", GDC 2018): at a transition only the target is evaluated; the difference
//! between the source's last output and the target, and its velocity, decay to zero along a
//! quintic over the blend time, so pose and velocity are continuous at the start and the
//! output is exactly the target's from the blend time on.
//!
//! Per joint the offset has nine components — translation, rotation as a rotation vector
//! `log(q_source · q_target⁻¹)`, scale — each with its own quintic `x(t)` meeting
//! `x(0) = x₀`, `x'(0) = v₀`, `x(t₁) = x'(t₁) = x''(t₁) = 0`. As in Bollo, `t₁` shrinks to
//! `−5·x₀/v₀` where the offset already moves towards zero fast enough to overshoot, and the
//! initial acceleration `a₀ = (−8·v₀·t₁ − 20·x₀)/t₁²` is clamped so the curve does not
//! first move away from zero. The output is `target ⊕ x(t)` (translation and scale added,
//! rotation `exp(r(t)) · q_target`).

use crate::soa::{SoaTransform, LANES};
use glam::{Quat, Vec3};

/// Step used to measure velocities at a transition's start, seconds.
pub const VELOCITY_PROBE_SECS: f64 = 1e-3;

/// One component's decay: `x(t) = ((((A t + B) t + C) t + a₀/2) t + v₀) t + x₀` on `[0, t₁]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Quintic {
    c: [f32; 6],
    t1: f32,
}

impl Quintic {
    pub(crate) fn new(x0: f32, v0: f32, blend_secs: f32) -> Quintic {
        if x0 == 0.0 && v0 == 0.0 || blend_secs <= 0.0 {
            return Quintic::default();
        }
        let mut t1 = blend_secs;
        if x0 * v0 < 0.0 {
            t1 = t1.min(-5.0 * x0 / v0);
        }
        if t1 <= 1e-6 {
            return Quintic::default();
        }
        let mut a0 = (-8.0 * v0 * t1 - 20.0 * x0) / (t1 * t1);
        // Bollo's clamp, mirrored for negative offsets: a0 ≥ 0 for x0 > 0.
        if x0 > 0.0 {
            a0 = a0.max(0.0);
        } else if x0 < 0.0 {
            a0 = a0.min(0.0);
        }
        let t2 = t1 * t1;
        let t3 = t2 * t1;
        let t4 = t3 * t1;
        let t5 = t4 * t1;
        let a = -(a0 * t2 + 6.0 * v0 * t1 + 12.0 * x0) / (2.0 * t5);
        let b = (3.0 * a0 * t2 + 16.0 * v0 * t1 + 30.0 * x0) / (2.0 * t4);
        let c = -(3.0 * a0 * t2 + 12.0 * v0 * t1 + 20.0 * x0) / (2.0 * t3);
        Quintic {
            c: [a, b, c, 0.5 * a0, v0, x0],
            t1,
        }
    }

    #[inline]
    pub(crate) fn at(&self, t: f32) -> f32 {
        // (NaN falls through to 0 too.)
        if t.partial_cmp(&self.t1) != Some(std::cmp::Ordering::Less) {
            return 0.0;
        }
        let t = t.max(0.0);
        let c = &self.c;
        ((((c[0] * t + c[1]) * t + c[2]) * t + c[3]) * t + c[4]) * t + c[5]
    }
}

/// The nine decaying components of one joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct JointOffset {
    translation: [Quintic; 3],
    rotation: [Quintic; 3],
    scale: [Quintic; 3],
}

/// A layer's inertialization state: started at `start_secs` for `blend_secs`.
#[derive(Clone, Debug, Default)]
pub(crate) struct Inertialization {
    pub active: bool,
    pub start_secs: f64,
    pub blend_secs: f32,
    joints: usize,
    offsets: Vec<JointOffset>,
}

/// Rotation vector of a unit quaternion (shortest arc).
fn log_rotation(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = Vec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return v * 2.0;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// Unit quaternion of a rotation vector.
fn exp_rotation(r: Vec3) -> Quat {
    let angle = r.length();
    if angle < 1e-12 {
        return Quat::from_xyzw(0.5 * r.x, 0.5 * r.y, 0.5 * r.z, 1.0).normalize();
    }
    Quat::from_axis_angle(r / angle, angle)
}

impl Inertialization {
    /// No offsets yet: the first inertialized transition of a layer sizes them (252 bytes
    /// a joint, kept for later ones), so layers that never inertialize cost nothing.
    pub(crate) fn with_joints(joints: usize) -> Self {
        Inertialization {
            joints,
            ..Default::default()
        }
    }

    /// Starts decaying the offset between the source and the target at `start_secs`.
    /// `src` holds the source at `t − h`, `t`, `t + h` and `tgt` the target at `t`,
    /// `t + h`, `t + 2h` ([`VELOCITY_PROBE_SECS`]): the offset's velocity is the source's
    /// central difference minus the target's one-sided second-order difference (both
    /// O(h²); the target has no past).
    pub(crate) fn start(
        &mut self,
        start_secs: f64,
        blend_secs: f32,
        src: [&[SoaTransform]; 3],
        tgt: [&[SoaTransform]; 3],
    ) {
        let h = VELOCITY_PROBE_SECS as f32;
        self.offsets.resize(self.joints, JointOffset::default());
        for (j, o) in self.offsets.iter_mut().enumerate() {
            let (g, i) = (j / LANES, j % LANES);
            let x = [src[0][g].lane(i), src[1][g].lane(i), src[2][g].lane(i)];
            let t = [tgt[0][g].lane(i), tgt[1][g].lane(i), tgt[2][g].lane(i)];
            let central = |a: Vec3, c: Vec3| (c - a) / (2.0 * h);
            let forward = |a: Vec3, b: Vec3, c: Vec3| (-3.0 * a + 4.0 * b - c) / (2.0 * h);
            let quintics = |x0: Vec3, v: Vec3| -> [Quintic; 3] {
                [
                    Quintic::new(x0.x, v.x, blend_secs),
                    Quintic::new(x0.y, v.y, blend_secs),
                    Quintic::new(x0.z, v.z, blend_secs),
                ]
            };
            let translation = quintics(
                x[1].translation - t[0].translation,
                central(x[0].translation, x[2].translation)
                    - forward(t[0].translation, t[1].translation, t[2].translation),
            );
            let scale = quintics(
                x[1].scale - t[0].scale,
                central(x[0].scale, x[2].scale) - forward(t[0].scale, t[1].scale, t[2].scale),
            );
            // r(t) = log(X(t)·T(t)⁻¹): the partial derivatives in X and in T add up.
            let r = |xq: glam::Quat, tq: glam::Quat| log_rotation(xq * tq.conjugate());
            let (x0, t0) = (x[1].rotation, t[0].rotation);
            let rotation = quintics(
                r(x0, t0),
                central(r(x[0].rotation, t0), r(x[2].rotation, t0))
                    + forward(r(x0, t0), r(x0, t[1].rotation), r(x0, t[2].rotation)),
            );
            *o = JointOffset {
                translation,
                rotation,
                scale,
            };
        }
        self.active = blend_secs > 0.0;
        self.start_secs = start_secs;
        self.blend_secs = blend_secs;
    }

    /// Adds the offset at character time `now_secs` to `pose` (the target's); ends the
    /// inertialization at the blend time, after which `pose` is left exactly as it is.
    pub(crate) fn apply(&mut self, now_secs: f64, pose: &mut [SoaTransform]) {
        if self.active && now_secs - self.start_secs >= f64::from(self.blend_secs) {
            self.active = false;
        }
        self.peek(now_secs, pose);
    }

    /// Adds the offset at `now_secs` to `pose` without changing the state.
    pub(crate) fn peek(&self, now_secs: f64, pose: &mut [SoaTransform]) {
        let t = (now_secs - self.start_secs) as f32;
        if !self.active || t >= self.blend_secs {
            return;
        }
        for (j, o) in self.offsets.iter().enumerate() {
            let (g, i) = (j / LANES, j % LANES);
            let Some(group) = pose.get_mut(g) else {
                break;
            };
            let mut l = group.lane(i);
            let v = |q: &[Quintic; 3]| Vec3::new(q[0].at(t), q[1].at(t), q[2].at(t));
            l.translation += v(&o.translation);
            let r = v(&o.rotation);
            if r != Vec3::ZERO {
                l.rotation = (exp_rotation(r) * l.rotation).normalize();
            }
            l.scale += v(&o.scale);
            group.set_lane(i, &l);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_meets_its_boundary_conditions() {
        for &(x0, v0) in &[
            (1.0f32, 0.0f32),
            (1.0, 2.0),
            (-0.5, 3.0),
            (0.0, -1.0),
            (0.3, -0.5),
        ] {
            let q = Quintic::new(x0, v0, 0.5);
            assert!((q.at(0.0) - x0).abs() < 1e-6);
            let h = 1e-3;
            let v = (q.at(h) - q.at(0.0)) / h;
            // Forward difference: within a0·h/2 of v0.
            assert!(
                (v - v0).abs() < 0.05 * (1.0 + v0.abs() + x0.abs() * 100.0),
                "{x0} {v0} {v}"
            );
            assert_eq!(q.at(0.5), 0.0);
            assert_eq!(q.at(10.0), 0.0);
            // Smooth at t1: value and slope near zero just before.
            let before = q.at(q.t1 - 1e-3);
            assert!(before.abs() < 1e-6, "{before}");
        }
    }

    #[test]
    fn rotation_vectors_round_trip() {
        let q = Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.2, 2.0);
        let back = exp_rotation(log_rotation(q));
        assert!(back.dot(q).abs() > 1.0 - 1e-6);
    }
}
