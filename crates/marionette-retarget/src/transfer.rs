//! The transfer itself: source poses → target local poses, sample by sample.

use crate::contacts::{self, ContactSettings, FootReport};
use crate::error::RetargetError;
use crate::map::JointMap;
use glam::{DMat4, DQuat, DVec3};
use marionette_core::clip::Track;
use marionette_core::sampling::sample_clip;
use marionette_core::{Clip, Interpolation, JointIndex, Skeleton, Transform, NO_PARENT};

/// What to do about foot contacts detected on the source.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FeetMode {
    /// Transfer the motion as it is; contacts are detected and measured
    /// ([`Retargeted::feet`]).
    #[default]
    Off,
    /// Hold each contact on the target at [`FootReport::held_positions`] (two-bone IK on
    /// [`FootReport::leg`], or the joint's own translation where it is placed by position),
    /// blended in and out at the contacts' ends, feet kept above the ground
    /// ([`crate::feet`]); the reports measure the held result.
    Hold,
}

/// Options of [`retarget`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RetargetSettings {
    /// Foot contacts: measured only, or held.
    pub feet: FeetMode,
    /// Turn each target bone that leads to exactly one mapped child so that it points
    /// where the source bone points at rest, before transferring (default true). Without
    /// it, rotations are transferred relative to the rest poses as they are.
    pub align_rest_directions: bool,
    /// Target joints without a source that lie on a chain between two mapped joints
    /// (a spine joint more than the source has) turn, in model space, by a share of the
    /// turn between the mapped joints at the chain's ends, in proportion to their depth
    /// along it (default true). Without it they keep their rest rotation and the mapped
    /// joint below takes the whole bend.
    pub distribute_unmapped: bool,
    /// Contact detection thresholds.
    pub contacts: ContactSettings,
}

impl Default for RetargetSettings {
    fn default() -> Self {
        RetargetSettings {
            feet: FeetMode::Off,
            align_rest_directions: true,
            distribute_unmapped: true,
            contacts: ContactSettings::default(),
        }
    }
}

/// A retargeted clip and what was measured on the way.
#[derive(Clone, Debug)]
pub struct Retargeted {
    /// The clip on the target skeleton: LINEAR tracks at the source's key times, rotations
    /// for every mapped joint, translations for the roots of the mapped hierarchy (and
    /// joints whose source translation is animated), scales where the source's are.
    pub clip: Clip,
    /// The target's hips (the mapped joint with the most mapped joints below it).
    pub target_hips: JointIndex,
    /// The source's hips.
    pub source_hips: JointIndex,
    /// Target hip height / source hip height (each above its lowest joint at rest).
    pub hip_height_ratio: f64,
    /// The key times of the result, seconds.
    pub times_secs: Vec<f32>,
    /// Contacts and sliding of each foot joint of the map that drives a target joint.
    pub feet: Vec<FootReport>,
}

fn dq(q: glam::Quat) -> DQuat {
    q.as_dquat()
}

fn dmat(t: &Transform) -> DMat4 {
    DMat4::from_scale_rotation_translation(
        t.scale.as_dvec3(),
        dq(t.rotation).normalize(),
        t.translation.as_dvec3(),
    )
}

/// Model matrices and model rotations (scale left out) of a local pose.
fn model_pose(parents: &[JointIndex], local: &[Transform], m: &mut [DMat4], g: &mut [DQuat]) {
    for j in 0..parents.len() {
        let l = &local[j];
        let (pm, pg) = match parents[j] {
            NO_PARENT => (DMat4::IDENTITY, DQuat::IDENTITY),
            p => (m[p as usize], g[p as usize]),
        };
        m[j] = pm * dmat(l);
        g[j] = (pg * dq(l.rotation)).normalize();
    }
}

/// Retargets `clip` (on `source`) onto `target` through `map`.
pub fn retarget(
    source: &Skeleton,
    clip: &Clip,
    target: &Skeleton,
    map: &JointMap,
    settings: &RetargetSettings,
) -> Result<Retargeted, RetargetError> {
    let (ns, nt) = (source.joint_count(), target.joint_count());
    let clip_error = |reason: String| RetargetError::Clip {
        clip: clip.name.clone(),
        reason,
    };
    let joint_targets = clip
        .translations
        .iter()
        .map(|t| t.target)
        .chain(clip.rotations.iter().map(|t| t.target))
        .chain(clip.scales.iter().map(|t| t.target));
    for target_joint in joint_targets {
        if target_joint as usize >= ns {
            return Err(clip_error(format!(
                "a track targets joint {target_joint}, but the source skeleton has {ns}"
            )));
        }
    }
    if map.pairs.is_empty() {
        return Err(RetargetError::NothingMatched("the joint map".into()));
    }
    let mut src_of: Vec<Option<JointIndex>> = vec![None; nt];
    for &(k, j) in &map.pairs {
        if k as usize >= nt || j as usize >= ns {
            return Err(RetargetError::NothingMatched(format!(
                "the joint map (pair {k} ← {j} is out of range)"
            )));
        }
        src_of[k as usize] = Some(j);
    }
    let (sp, tp) = (source.parents(), target.parents());
    // Topmost mapped ancestor-or-self of each target joint.
    let mut top: Vec<Option<JointIndex>> = vec![None; nt];
    for k in 0..nt {
        let above = match tp[k] {
            NO_PARENT => None,
            p => top[p as usize],
        };
        top[k] = above.or(src_of[k].map(|_| k as JointIndex));
    }
    let is_top = |k: usize| src_of[k].is_some() && top[k] == Some(k as JointIndex);
    let mut below = vec![0usize; nt];
    for k in 0..nt {
        if let (Some(_), Some(t)) = (src_of[k], top[k]) {
            below[t as usize] += 1;
        }
    }
    let target_hips = (0..nt)
        .filter(|&k| is_top(k))
        .max_by_key(|&k| (below[k], usize::MAX - k))
        .unwrap_or(0);
    let source_hips = src_of[target_hips].unwrap_or(0) as usize;

    // Rest poses in model space.
    let (mut ms0, mut gs0) = (vec![DMat4::IDENTITY; ns], vec![DQuat::IDENTITY; ns]);
    model_pose(sp, source.rest_pose(), &mut ms0, &mut gs0);
    let (mut mt0, mut gt0) = (vec![DMat4::IDENTITY; nt], vec![DQuat::IDENTITY; nt]);
    model_pose(tp, target.rest_pose(), &mut mt0, &mut gt0);
    let pos = |m: &DMat4| m.w_axis.truncate();
    let source_low = ms0.iter().map(|m| pos(m).y).fold(f64::INFINITY, f64::min);
    let target_low = (0..nt)
        .filter(|&k| top[k].is_some())
        .map(|k| pos(&mt0[k]).y)
        .fold(f64::INFINITY, f64::min);
    let h_s = pos(&ms0[source_hips]).y - source_low;
    let h_t = pos(&mt0[target_hips]).y - target_low;
    if !(h_s > 0.0 && h_s.is_finite()) {
        return Err(RetargetError::HipHeight {
            side: "source",
            joint: source.names()[source_hips].clone(),
        });
    }
    if !(h_t > 0.0 && h_t.is_finite()) {
        return Err(RetargetError::HipHeight {
            side: "target",
            joint: target.names()[target_hips].clone(),
        });
    }
    let ratio = h_t / h_s;

    // Rest alignment and the constant factor of each mapped joint:
    // G_target(t) = G_source(t) · C, C = G_source_rest⁻¹ · A · G_target_rest.
    let is_source_ancestor = |a: usize, mut d: usize| {
        while d != NO_PARENT as usize {
            if d == a {
                return true;
            }
            d = sp[d] as usize;
        }
        false
    };
    let mut first_mapped_below: Vec<Vec<usize>> = vec![Vec::new(); nt];
    for k in 0..nt {
        if src_of[k].is_none() {
            continue;
        }
        let mut p = tp[k];
        while p != NO_PARENT {
            if src_of[p as usize].is_some() {
                first_mapped_below[p as usize].push(k);
                break;
            }
            p = tp[p as usize];
        }
    }
    let mut c = vec![DQuat::IDENTITY; nt];
    for k in 0..nt {
        let Some(j) = src_of[k] else { continue };
        let j = j as usize;
        let mut align = DQuat::IDENTITY;
        if settings.align_rest_directions {
            if let [m] = first_mapped_below[k][..] {
                let jm = src_of[m].unwrap_or(0) as usize;
                let dt = pos(&mt0[m]) - pos(&mt0[k]);
                let ds = pos(&ms0[jm]) - pos(&ms0[j]);
                if is_source_ancestor(j, jm) && dt.length() > 1e-9 * h_t && ds.length() > 1e-9 * h_s
                {
                    align = DQuat::from_rotation_arc(dt.normalize(), ds.normalize());
                }
            }
        }
        c[k] = (gs0[j].inverse() * align * gt0[k]).normalize();
    }

    // Unmapped target joints on a chain between two mapped joints: (top, bottom, share).
    let mut between: Vec<Option<(usize, usize, f64)>> = vec![None; nt];
    if settings.distribute_unmapped {
        let mut mapped_below: Vec<Vec<usize>> = vec![Vec::new(); nt];
        for m in 0..nt {
            if src_of[m].is_none() {
                continue;
            }
            let mut p = tp[m];
            while p != NO_PARENT && src_of[p as usize].is_none() {
                mapped_below[p as usize].push(m);
                p = tp[p as usize];
            }
        }
        let depth = target.depths();
        for k in 0..nt {
            let [b] = mapped_below[k][..] else { continue };
            let mut a = tp[k];
            while a != NO_PARENT && src_of[a as usize].is_none() {
                a = tp[a as usize];
            }
            if a != NO_PARENT {
                let (a, da) = (a as usize, f64::from(depth[a as usize]));
                let share = (f64::from(depth[k]) - da) / (f64::from(depth[b]) - da);
                between[k] = Some((a, b, share));
            }
        }
    }

    // The source's key times.
    let mut times: Vec<f32> = clip
        .translations
        .iter()
        .flat_map(|t| t.times.iter())
        .chain(clip.rotations.iter().flat_map(|t| t.times.iter()))
        .chain(clip.scales.iter().flat_map(|t| t.times.iter()))
        .copied()
        .collect();
    times.sort_by(f32::total_cmp);
    times.dedup();
    if times.is_empty() {
        times.push(0.0);
    }
    let mut joint_clip = clip.clone();
    joint_clip.weights.clear();
    let mut translated_s = vec![false; ns];
    clip.translations
        .iter()
        .for_each(|t| translated_s[t.target as usize] = true);
    let mut scaled_s = vec![false; ns];
    clip.scales
        .iter()
        .for_each(|t| scaled_s[t.target as usize] = true);
    let translated_t: Vec<bool> = (0..nt)
        .map(|k| src_of[k].is_some_and(|j| is_top(k) || translated_s[j as usize]))
        .collect();
    let scaled_t: Vec<bool> = (0..nt)
        .map(|k| src_of[k].is_some_and(|j| scaled_s[j as usize]))
        .collect();

    let frames = times.len();
    let mut rot_keys: Vec<Vec<glam::Quat>> = vec![Vec::new(); nt];
    let mut pos_keys: Vec<Vec<glam::Vec3>> = vec![Vec::new(); nt];
    let mut scale_keys: Vec<Vec<glam::Vec3>> = vec![Vec::new(); nt];
    // Paths of the foot joints: (source joint, target joint, source positions, target positions).
    let mut feet: Vec<(usize, usize, Vec<DVec3>, Vec<DVec3>)> = map
        .feet
        .iter()
        .filter_map(|&j| {
            let k = src_of.iter().position(|&s| s == Some(j))?;
            Some((
                j as usize,
                k,
                Vec::with_capacity(frames),
                Vec::with_capacity(frames),
            ))
        })
        .collect();

    let mut cursors = vec![0u32; joint_clip.track_count()];
    let mut local_s = source.rest_pose().to_vec();
    let (mut ms, mut gs) = (vec![DMat4::IDENTITY; ns], vec![DQuat::IDENTITY; ns]);
    let (mut mt, mut gt) = (vec![DMat4::IDENTITY; nt], vec![DQuat::IDENTITY; nt]);
    let rest_s = source.rest_pose();
    let rest_t = target.rest_pose();
    for &time in &times {
        local_s.copy_from_slice(rest_s);
        sample_clip(&joint_clip, &mut cursors, time, &mut local_s, &mut [], &[]);
        model_pose(sp, &local_s, &mut ms, &mut gs);
        for k in 0..nt {
            let (pm, pg) = match tp[k] {
                NO_PARENT => (DMat4::IDENTITY, DQuat::IDENTITY),
                p => (mt[p as usize], gt[p as usize]),
            };
            let rest = &rest_t[k];
            let mut rotation = dq(rest.rotation);
            let mut translation = rest.translation.as_dvec3();
            let mut scale = rest.scale.as_dvec3();
            if let Some(j) = src_of[k] {
                let j = j as usize;
                let g = (gs[j] * c[k]).normalize();
                rotation = (pg.inverse() * g).normalize();
                if is_top(k) {
                    let p = ratio * pos(&ms[j]);
                    translation = pm.inverse().transform_point3(p);
                } else if translated_s[j] {
                    let delta = (local_s[j].translation - rest_s[j].translation).as_dvec3();
                    let delta_model = match sp[j] {
                        NO_PARENT => delta,
                        p => ms[p as usize].transform_vector3(delta),
                    };
                    translation += pm.inverse().transform_vector3(ratio * delta_model);
                }
                if scaled_s[j] {
                    scale *= local_s[j].scale.as_dvec3() / rest_s[j].scale.as_dvec3();
                }
            }
            if let Some((a, b, share)) = between[k] {
                // Model-space turns away from rest of the chain's ends, interpolated.
                let turn_a = gt[a] * gt0[a].inverse();
                let g_b = gs[src_of[b].unwrap_or(0) as usize] * c[b];
                let turn_b = g_b * gt0[b].inverse();
                let g = (turn_a.slerp(turn_b, share) * gt0[k]).normalize();
                rotation = (pg.inverse() * g).normalize();
            }
            gt[k] = (pg * rotation).normalize();
            mt[k] = pm * DMat4::from_scale_rotation_translation(scale, rotation, translation);
            if src_of[k].is_some() || between[k].is_some() {
                let q = rotation.as_quat().normalize();
                let q = match rot_keys[k].last() {
                    Some(prev) if prev.dot(q) < 0.0 => -q,
                    _ => q,
                };
                rot_keys[k].push(q);
            }
            if translated_t[k] {
                pos_keys[k].push(translation.as_vec3());
            }
            if scaled_t[k] {
                scale_keys[k].push(scale.as_vec3());
            }
        }
        for (j, k, ps, pt) in &mut feet {
            ps.push(ratio * pos(&ms[*j]));
            pt.push(pos(&mt[*k]));
        }
    }

    let times_f64: Vec<f64> = times.iter().map(|&t| f64::from(t)).collect();
    let mut feet: Vec<FootReport> = feet
        .into_iter()
        .map(|(j, k, ps, pt)| {
            // Detection on the source path (scaled onto the target, so thresholds are in
            // target hip heights).
            let contacts = contacts::detect(&times_f64, &ps, h_t, &settings.contacts);
            let held_positions = contacts::held_positions(&pt, &contacts);
            // The leg: the foot's mapped parent chain, two joints up.
            let mapped_above = |k: usize| {
                let mut p = tp[k];
                while p != NO_PARENT && src_of[p as usize].is_none() {
                    p = tp[p as usize];
                }
                (p != NO_PARENT).then_some(p)
            };
            let leg = mapped_above(k)
                .and_then(|lower| Some([mapped_above(lower as usize)?, lower, k as JointIndex]));
            let (mean, max) = contacts::sliding_per_sample(&pt, &contacts);
            let (source_mean, _) = contacts::sliding_per_sample(&ps, &contacts);
            FootReport {
                source_joint: source.names()[j].clone(),
                target_joint: target.names()[k].clone(),
                sliding_mean_mm: mean,
                sliding_max_mm: max,
                source_sliding_mean_mm: source_mean,
                lowest_height: pt.iter().map(|p| p.y).fold(f64::INFINITY, f64::min),
                contacts,
                held_positions,
                leg,
            }
        })
        .collect();
    if settings.feet == FeetMode::Hold {
        let keys = crate::feet::Keys {
            rotations: &mut rot_keys,
            translations: &mut pos_keys,
            scales: &scale_keys,
        };
        let held = crate::feet::hold(target, &times_f64, target_low, &feet, keys);
        for (report, path) in feet.iter_mut().zip(&held) {
            crate::feet::measure(report, path);
        }
    }

    let mut rotations = Vec::new();
    let mut translations = Vec::new();
    let mut scales = Vec::new();
    let bad = |e: marionette_core::ClipError| clip_error(e.to_string());
    for k in 0..nt {
        let label = |what: &str| format!("retargeted {what} of '{}'", target.names()[k]);
        if !rot_keys[k].is_empty() {
            let keys = std::mem::take(&mut rot_keys[k]);
            rotations.push(
                Track::new_rotation(
                    &label("rotation"),
                    k as u32,
                    Interpolation::Linear,
                    times.clone(),
                    keys,
                )
                .map_err(bad)?,
            );
        }
        if !pos_keys[k].is_empty() {
            let keys = std::mem::take(&mut pos_keys[k]);
            translations.push(
                Track::new(
                    &label("translation"),
                    k as u32,
                    Interpolation::Linear,
                    times.clone(),
                    keys,
                    1,
                )
                .map_err(bad)?,
            );
        }
        if !scale_keys[k].is_empty() {
            let keys = std::mem::take(&mut scale_keys[k]);
            scales.push(
                Track::new(
                    &label("scale"),
                    k as u32,
                    Interpolation::Linear,
                    times.clone(),
                    keys,
                    1,
                )
                .map_err(bad)?,
            );
        }
    }
    let out = Clip::new(
        clip.name.clone(),
        translations,
        rotations,
        scales,
        Vec::new(),
    );

    Ok(Retargeted {
        clip: out,
        target_hips: target_hips as JointIndex,
        source_hips: source_hips as JointIndex,
        hip_height_ratio: ratio,
        times_secs: times,
        feet,
    })
}
