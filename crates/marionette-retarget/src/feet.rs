//! Holding foot contacts on the target ([`crate::FeetMode::Hold`]).
//!
//! For each foot joint with contacts, frame by frame on the retargeted keys:
//!
//! - **During a contact** the foot is pulled to its held position
//!   ([`FootReport::held_positions`]) by two-bone IK on its leg `[upper, lower, foot]`
//!   ([`FootReport::leg`]), or by its own translation where it is placed by position
//!   (no leg, a translation track).
//! - **Around a contact** the pull fades in and out over [`HOLD_BLEND_SECS`] on each side
//!   (smoothstep of the distance to the contact, in frames), so the foot leaves the held
//!   position gradually. A contact that starts at most two blend lengths after the
//!   previous one ended continues that hold (position and gap), so a flicker of the
//!   detection does not move the foot.
//! - **The ground** is the lowest joint at rest: the foot (its joint and every joint
//!   below it) is lifted where it would go under it, in or out of contact.
//! - **The knee** keeps its bending plane: the pole is the direction from the hip–ankle
//!   line to the knee at that frame (the previous frame's where the leg is straight), and
//!   the hinge axis comes from the same pose ([`mid_axis_from_pose`]); the chain is
//!   softened as far as the pull goes ([`HOLD_SOFTEN`] at full pull) so a nearly
//!   straight leg does not snap.
//! - **The foot's model-space rotation** is kept from the unheld pose: only the upper and
//!   lower leg turn, the foot's local rotation compensates.
//!
//! A foot joint below another held foot joint (a toe below its ankle) is not held by a
//! chain of its own: it moves with the ankle while the ankle is held, and where the
//! ankle's pull is less than full (the heel lifting), the toe's contact pulls the ankle
//! by the toe's offset from where it was last held, so the foot turns about the toe.

use crate::contacts::{self, FootReport};
use glam::{DVec3, Mat4, Quat, Vec3};
use marionette_core::ik::{mid_axis_from_pose, two_bone, TwoBoneGoal, TwoBoneSettings};
use marionette_core::{JointIndex, Skeleton, Transform, NO_PARENT};

/// Length of the fade in before and out after each held contact, seconds (12 frames at
/// 120 Hz; at least one frame).
pub const HOLD_BLEND_SECS: f64 = 0.1;

/// Softening of the held legs at full pull ([`TwoBoneSettings::soften`]): beyond this
/// share of the leg's length the ankle falls gradually behind the target instead of
/// snapping straight. It scales with the pull (none where nothing pulls), so a leg the
/// hold does not touch keeps its reach.
pub const HOLD_SOFTEN: f32 = 0.97;

/// The retargeted keys, per target joint (empty where the joint has no track).
pub(crate) struct Keys<'a> {
    /// Rotation keys.
    pub rotations: &'a mut [Vec<Quat>],
    /// Translation keys.
    pub translations: &'a mut [Vec<Vec3>],
    /// Scale keys.
    pub scales: &'a [Vec<Vec3>],
}

impl Keys<'_> {
    /// The local pose at frame `f`: `rest` where a joint has no key.
    fn pose(&self, f: usize, rest: &[Transform], local: &mut [Transform]) {
        for (k, l) in local.iter_mut().enumerate() {
            *l = rest[k];
            if let Some(q) = self.rotations[k].get(f) {
                l.rotation = *q;
            }
            if let Some(t) = self.translations[k].get(f) {
                l.translation = *t;
            }
            if let Some(s) = self.scales[k].get(f) {
                l.scale = *s;
            }
        }
    }
}

/// How one foot is held.
enum Hold {
    /// Two-bone IK on `[upper, lower, foot]`.
    Leg([usize; 3]),
    /// The foot's own translation.
    Position(usize),
}

fn is_below(parents: &[JointIndex], ancestor: usize, mut j: usize) -> bool {
    while parents[j] != NO_PARENT {
        j = parents[j] as usize;
        if j == ancestor {
            return true;
        }
    }
    false
}

fn model_pose(parents: &[JointIndex], local: &[Transform], m: &mut [Mat4], g: &mut [Quat]) {
    for j in 0..parents.len() {
        let l = &local[j];
        let lm = Mat4::from_scale_rotation_translation(l.scale, l.rotation, l.translation);
        (m[j], g[j]) = match parents[j] {
            NO_PARENT => (lm, l.rotation),
            p => (m[p as usize] * lm, (g[p as usize] * l.rotation).normalize()),
        };
    }
}

/// A knee's hinge: its axis in its own space and the side, about it, the knee points to.
#[derive(Clone, Copy)]
struct Hinge {
    axis: Vec3,
    side: f32,
}

/// The knee's offset from the hip–ankle line.
fn bend_of(a: &Mat4, b: &Mat4, c: &Mat4) -> Vec3 {
    let (pa, pb, pc) = (
        a.w_axis.truncate(),
        b.w_axis.truncate(),
        c.w_axis.truncate(),
    );
    let line = (pc - pa).normalize_or_zero();
    (pb - pa) - line * (pb - pa).dot(line)
}

/// The knee's forward direction: across the hinge axis (model space) and the hip–ankle
/// line, on the `side` the knee bends to; zero where undefined. Defined by the knee's
/// orientation, so it holds for a straight or overextended leg.
fn knee_forward(a: &Mat4, b: &Mat4, c: &Mat4, axis: Vec3, side: f32) -> Vec3 {
    let hinge = b.transform_vector3(axis);
    let line = (c.w_axis - a.w_axis).truncate();
    (side * hinge.cross(line)).normalize_or_zero()
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The held positions of `report` with short gaps bridged: a contact that starts at most
/// `2 · blend_frames` frames after the previous one ended continues that hold (its
/// position, and through the gap), so a flicker of the detection does not move the foot.
fn bridged(report: &FootReport, blend_frames: usize) -> Vec<Option<DVec3>> {
    let mut held = report.held_positions.clone();
    let mut last: Option<(usize, DVec3)> = None;
    let mut f = 0;
    while f < held.len() {
        let Some(h) = held[f] else {
            f += 1;
            continue;
        };
        let start = f;
        while f < held.len() && held[f] == Some(h) {
            f += 1;
        }
        if let Some((end, p)) = last {
            if start - end <= 2 * blend_frames + 1 {
                held[end..f].iter_mut().for_each(|x| *x = Some(p));
                last = Some((f - 1, p));
                continue;
            }
        }
        last = Some((f - 1, h));
    }
    held
}

/// Per frame, the pulls towards held positions `held`: `(weight, position)` of the hold
/// ending before and the one starting after (weight 1 inside a hold).
fn pulls(held: &[Option<DVec3>], blend_frames: usize) -> Vec<[(f64, DVec3); 2]> {
    let n = held.len();
    let none = (0.0, DVec3::ZERO);
    let mut out = vec![[none; 2]; n];
    let weight = |d: usize| smoothstep(1.0 - d as f64 / (blend_frames + 1) as f64);
    let mut last: Option<(usize, DVec3)> = None;
    for f in 0..n {
        if let Some(h) = held[f] {
            out[f][0] = (1.0, h);
            last = Some((f, h));
        } else if let Some((e, h)) = last {
            if f - e <= blend_frames {
                out[f][0] = (weight(f - e), h);
            }
        }
    }
    let mut next: Option<(usize, DVec3)> = None;
    for f in (0..n).rev() {
        if let Some(h) = held[f] {
            next = Some((f, h));
        } else if let Some((s, h)) = next {
            if s - f <= blend_frames {
                out[f][1] = (weight(s - f), h);
            }
        }
    }
    out
}

/// Where the foot goes at one frame: the unheld position pulled by `pull`.
fn pulled(unheld: DVec3, pull: &[(f64, DVec3); 2]) -> DVec3 {
    let [(w1, h1), (w2, h2)] = *pull;
    let sum = w1 + w2;
    if sum <= 1.0 {
        unheld + w1 * (h1 - unheld) + w2 * (h2 - unheld)
    } else {
        (w1 * h1 + w2 * h2) / sum
    }
}

/// Holds the contacts of `feet` on the keys of `target` (sampled at `times_secs`), with
/// the ground at height `ground_y`. Returns, per report, its target joint's model-space
/// path after the hold.
pub(crate) fn hold(
    target: &Skeleton,
    times_secs: &[f64],
    ground_y: f64,
    feet: &[FootReport],
    keys: Keys<'_>,
) -> Vec<Vec<DVec3>> {
    let parents = target.parents();
    let nt = target.joint_count();
    let frames = times_secs.len();
    let index_of = |name: &str| target.names().iter().position(|n| n == name);
    let targets: Vec<Option<usize>> = feet.iter().map(|f| index_of(&f.target_joint)).collect();
    let has_rot = |k: usize| keys.rotations[k].len() == frames;
    // How each foot is held, or not.
    let holds: Vec<Option<Hold>> = feet
        .iter()
        .zip(&targets)
        .map(|(report, &k)| {
            let k = k?;
            if report.contacts.len() != frames || report.held_positions.len() != frames {
                return None;
            }
            match report.leg {
                Some(leg) => {
                    let leg = leg.map(|j| j as usize);
                    leg.iter().all(|&j| has_rot(j)).then_some(Hold::Leg(leg))
                }
                None => (keys.translations[k].len() == frames).then_some(Hold::Position(k)),
            }
        })
        .collect();
    // A foot below another held foot (a toe below its ankle) follows it: its contacts
    // pull the held foot where the held foot's own do not.
    let lead: Vec<Option<usize>> = (0..feet.len())
        .map(|i| {
            let k = targets[i]?;
            (0..feet.len()).find(|&o| {
                o != i && holds[o].is_some() && targets[o].is_some_and(|a| is_below(parents, a, k))
            })
        })
        .collect();
    let holds: Vec<Option<Hold>> = holds
        .into_iter()
        .zip(&lead)
        .map(|(h, l)| if l.is_some() { None } else { h })
        .collect();
    let step_secs = if frames > 1 {
        (times_secs[frames - 1] - times_secs[0]) / (frames - 1) as f64
    } else {
        1.0
    };
    let blend_frames = ((HOLD_BLEND_SECS / step_secs).round() as usize).max(1);
    let held: Vec<Vec<Option<DVec3>>> = feet.iter().map(|f| bridged(f, blend_frames)).collect();
    let pull: Vec<Vec<[(f64, DVec3); 2]>> = held.iter().map(|h| pulls(h, blend_frames)).collect();
    // The joints of each foot, itself and below (for the ground).
    let foot_joints: Vec<Vec<usize>> = targets
        .iter()
        .map(|&k| match k {
            Some(k) => (k..nt)
                .filter(|&j| j == k || is_below(parents, k, j))
                .collect(),
            None => Vec::new(),
        })
        .collect();

    let rest = target.rest_pose();
    let mut local = rest.to_vec();
    let (mut m, mut g) = (vec![Mat4::IDENTITY; nt], vec![Quat::IDENTITY; nt]);
    // Each knee's hinge: its local axis and the side it bends to, from the frame where the
    // leg is bent most (unheld).
    let mut hinges: Vec<Option<Hinge>> = vec![None; feet.len()];
    let mut most_bent = vec![0.0f64; feet.len()];
    for f in 0..frames {
        keys.pose(f, rest, &mut local);
        model_pose(parents, &local, &mut m, &mut g);
        for (i, hold) in holds.iter().enumerate() {
            let Some(Hold::Leg([a, b, c])) = *hold else {
                continue;
            };
            let bend = bend_of(&m[a], &m[b], &m[c]);
            let thigh = (m[b].w_axis - m[a].w_axis).truncate().length();
            let share = f64::from(bend.length() / thigh.max(f32::MIN_POSITIVE));
            if share > most_bent[i] {
                if let Some(axis) = mid_axis_from_pose(&m[a], &m[b], &m[c], bend) {
                    most_bent[i] = share;
                    let forward = knee_forward(&m[a], &m[b], &m[c], axis, 1.0);
                    let side = if forward.dot(bend) < 0.0 { -1.0 } else { 1.0 };
                    hinges[i] = Some(Hinge { axis, side });
                }
            }
        }
    }
    let mut poles: Vec<Option<Vec3>> = vec![None; feet.len()];
    // Where each following foot is held in its current contact, on the held result.
    let mut anchors: Vec<Option<DVec3>> = vec![None; feet.len()];
    let mut paths: Vec<Vec<DVec3>> = vec![Vec::with_capacity(frames); feet.len()];
    for f in 0..frames {
        keys.pose(f, rest, &mut local);
        model_pose(parents, &local, &mut m, &mut g);
        for (i, hold) in holds.iter().enumerate() {
            let (Some(hold), Some(k)) = (hold, targets[i]) else {
                continue;
            };
            let p = |m: &Mat4| m.w_axis.truncate().as_dvec3();
            let unheld = p(&m[k]);
            let own = pulled(unheld, &pull[i][f]) - unheld;
            let own_weight = (pull[i][f][0].0 + pull[i][f][1].0).min(1.0);
            let mut goal = unheld + own;
            let mut toe_weight = 0.0f64;
            // Following feet pull where this one's own pull does not: a toe in contact
            // holds the foot turning about it once the ankle lets go.
            for t in (0..feet.len()).filter(|&t| lead[t] == Some(i)) {
                let Some(kt) = targets[t] else { continue };
                let after = p(&m[kt]) + own;
                if held[t][f].is_some() {
                    let starts = f == 0 || held[t][f - 1].is_none();
                    if starts || anchors[t].is_none() || own_weight >= 1.0 {
                        anchors[t] = Some(after);
                    }
                }
                let [(w1, h1), next] = pull[t][f];
                let toe_pull = [(w1, anchors[t].unwrap_or(h1)), next];
                toe_weight = toe_weight.max((w1 + next.0).min(1.0));
                goal += (1.0 - own_weight) * (pulled(after, &toe_pull) - after);
            }
            // The foot's lowest joint stays on or above the ground.
            let lowest = foot_joints[i]
                .iter()
                .map(|&j| p(&m[j]).y)
                .fold(f64::INFINITY, f64::min);
            goal.y = goal.y.max(ground_y + (unheld.y - lowest));
            if (goal - unheld).length() < 1e-9 {
                continue;
            }
            match *hold {
                Hold::Leg([a, b, c]) => {
                    let Some(hinge) = hinges[i] else { continue };
                    let forward = knee_forward(&m[a], &m[b], &m[c], hinge.axis, hinge.side);
                    if forward != Vec3::ZERO {
                        poles[i] = Some(forward);
                    }
                    let Some(pole) = poles[i] else { continue };
                    let settings = TwoBoneSettings {
                        mid_axis: hinge.axis,
                        // Softened as far as the pull goes: no change where nothing pulls.
                        soften: 1.0 - (1.0 - HOLD_SOFTEN) * own_weight.max(toe_weight) as f32,
                    };
                    let ik = TwoBoneGoal::new(goal.as_vec3(), pole);
                    let correction = two_bone(&m[a], &m[b], &m[c], &settings, &ik);
                    let foot_model = g[c];
                    local[a].rotation = (local[a].rotation * correction.start).normalize();
                    local[b].rotation = (local[b].rotation * correction.mid).normalize();
                    model_pose(parents, &local, &mut m, &mut g);
                    let up = match parents[c] {
                        NO_PARENT => Quat::IDENTITY,
                        q => g[q as usize],
                    };
                    local[c].rotation = (up.inverse() * foot_model).normalize();
                    for j in [a, b, c] {
                        keys.rotations[j][f] = local[j].rotation;
                    }
                }
                Hold::Position(c) => {
                    let up = match parents[c] {
                        NO_PARENT => Mat4::IDENTITY,
                        q => m[q as usize],
                    };
                    local[c].translation = up.inverse().transform_point3(goal.as_vec3());
                    keys.translations[c][f] = local[c].translation;
                }
            }
            model_pose(parents, &local, &mut m, &mut g);
        }
        for (i, &k) in targets.iter().enumerate() {
            if let Some(k) = k {
                paths[i].push(m[k].w_axis.truncate().as_dvec3());
            }
        }
    }
    // Keep consecutive rotation keys in one hemisphere.
    for track in keys.rotations.iter_mut() {
        for f in 1..track.len() {
            if track[f - 1].dot(track[f]) < 0.0 {
                track[f] = -track[f];
            }
        }
    }
    paths
}

/// Re-measures `report` on the held path `positions` (its target joint, model space):
/// sliding during contacts and the lowest height.
pub(crate) fn measure(report: &mut FootReport, positions: &[DVec3]) {
    if positions.len() != report.contacts.len() {
        return;
    }
    let (mean, max) = contacts::sliding_per_sample(positions, &report.contacts);
    report.sliding_mean_mm = mean;
    report.sliding_max_mm = max;
    report.lowest_height = positions.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(contacts: &[bool], positions: &[DVec3]) -> FootReport {
        FootReport {
            source_joint: "a".into(),
            target_joint: "b".into(),
            contacts: contacts.to_vec(),
            sliding_mean_mm: 0.0,
            sliding_max_mm: 0.0,
            source_sliding_mean_mm: 0.0,
            lowest_height: 0.0,
            held_positions: contacts::held_positions(positions, contacts),
            leg: None,
        }
    }

    #[test]
    fn pulls_fade_over_the_blend_and_short_gaps_are_bridged() {
        // Contacts 10..20 and 23..30 (a 3-frame gap), then 60..70; x = frame index.
        let contacts: Vec<bool> = (0..80)
            .map(|f| (10..20).contains(&f) || (23..30).contains(&f) || (60..70).contains(&f))
            .collect();
        let positions: Vec<DVec3> = (0..80).map(|f| DVec3::new(f as f64, 0.0, 0.0)).collect();
        let r = report(&contacts, &positions);
        let held = bridged(&r, 2);
        // The second contact and the gap continue the first hold.
        assert!((10..30).all(|f| held[f] == Some(DVec3::new(10.0, 0.0, 0.0))));
        assert_eq!(held[60], Some(DVec3::new(60.0, 0.0, 0.0)));
        assert_eq!(held[30], None);
        let p = pulls(&held, 2);
        // Inside: full pull; fading over 2 frames after (smoothstep of 2/3, 1/3), none beyond.
        assert_eq!(p[15][0].0, 1.0);
        assert!((p[30][0].0 - smoothstep(2.0 / 3.0)).abs() < 1e-12);
        assert!((p[31][0].0 - smoothstep(1.0 / 3.0)).abs() < 1e-12);
        assert_eq!(p[32][0].0, 0.0);
        // Fading in before the third contact, towards its position.
        assert!((p[59][1].0 - smoothstep(2.0 / 3.0)).abs() < 1e-12);
        assert_eq!(p[59][1].1, DVec3::new(60.0, 0.0, 0.0));
        assert_eq!(p[57][1].0, 0.0);
        // Pulled positions are continuous at the blend's ends.
        let u = DVec3::new(5.0, 0.0, 0.0);
        assert_eq!(pulled(u, &p[32]), u);
        assert_eq!(pulled(u, &p[15]), DVec3::new(10.0, 0.0, 0.0));
    }
}
