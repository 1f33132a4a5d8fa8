//! `--ik SPEC`: IK jobs applied to the sampled pose, for checking IK from outside.
//!
//! ```text
//! two-bone:START,MID,END@X,Y,Z[,pole=X,Y,Z][,twist=RAD][,soften=R][,weight=W]
//! aim:JOINT@X,Y,Z[,forward=X,Y,Z][,up=X,Y,Z][,offset=X,Y,Z][,pole=X,Y,Z][,twist=RAD][,weight=W]
//! fabrik:J1,J2,...,JN@X,Y,Z[,iterations=N][,tolerance=D][,weight=W]
//! ccd:J1,J2,...,JN@X,Y,Z[,iterations=N][,tolerance=D][,weight=W]
//! ```
//!
//! Targets are model-space; joints are names or `#index`. The two-bone pole defaults to
//! the middle joint's side in the sampled pose and the hinge axis comes from the rest pose
//! (or, for a straight rest chain, from the pole); aim axes are in the joint's space
//! (defaults forward +Z, up +Y, pole model +Y).

use glam::Vec3;
use marionette_core::animator::{IkGoal, IkJob, IkStep};
use marionette_core::ik::{
    mid_axis_from_pose, AimAxes, AimGoal, AimIk, ChainIk, ChainSettings, ChainSolver, TwoBoneGoal,
    TwoBoneIk, TwoBoneSettings,
};
use marionette_core::{Model, PoseBuffers};
use serde::Serialize;

/// One `--ik` result of a sample.
#[derive(Serialize)]
pub struct IkOut {
    pub spec: String,
    pub reached: bool,
    pub error: f32,
}

/// The parsed `--ik` options: a step of jobs with constant goals, plus what is resolved
/// from each sampled pose (the default two-bone pole).
pub struct IkSpecs {
    specs: Vec<String>,
    step: IkStep,
    /// Per job: `Some(goal)` for a two-bone job whose pole comes from the pose.
    pose_poles: Vec<Option<TwoBoneGoal>>,
}

fn joint(model: &Model, spec: &str, name: &str) -> Result<u32, String> {
    let skeleton = &model.skeleton;
    skeleton
        .find_by_name(name)
        .or_else(|| {
            name.strip_prefix('#')
                .and_then(|i| i.parse::<u32>().ok())
                .filter(|&i| (i as usize) < skeleton.joint_count())
        })
        .ok_or_else(|| format!("--ik {spec}: no joint '{name}' in the skeleton"))
}

/// `key=x,y,z,...` options after the target: the tokens following a `key=` belong to it.
fn options(spec: &str, tokens: &[&str]) -> Result<Vec<(String, Vec<f32>)>, String> {
    let mut out: Vec<(String, Vec<f32>)> = Vec::new();
    for t in tokens {
        let (key, value) = match t.split_once('=') {
            Some((k, v)) => (Some(k), v),
            None => (None, *t),
        };
        let x: f32 = value
            .trim()
            .parse()
            .map_err(|_| format!("--ik {spec}: '{value}' is not a number"))?;
        if !x.is_finite() {
            return Err(format!("--ik {spec}: '{value}' is not a finite number"));
        }
        match key {
            Some(k) => out.push((k.trim().to_string(), vec![x])),
            None => match out.last_mut() {
                Some((_, v)) => v.push(x),
                None => return Err(format!("--ik {spec}: a value without a key")),
            },
        }
    }
    Ok(out)
}

fn vec3(spec: &str, key: &str, v: &[f32]) -> Result<Vec3, String> {
    match v {
        [x, y, z] => Ok(Vec3::new(*x, *y, *z)),
        _ => Err(format!(
            "--ik {spec}: {key} needs 3 numbers, got {}",
            v.len()
        )),
    }
}

fn scalar(spec: &str, key: &str, v: &[f32]) -> Result<f32, String> {
    match v {
        [x] => Ok(*x),
        _ => Err(format!(
            "--ik {spec}: {key} needs 1 number, got {}",
            v.len()
        )),
    }
}

impl IkSpecs {
    /// Parses every `--ik` value against `model`'s skeleton.
    pub fn parse(model: &Model, specs: &[String]) -> Result<Option<IkSpecs>, String> {
        if specs.is_empty() {
            return Ok(None);
        }
        let skeleton = &model.skeleton;
        let mut step = IkStep::new(skeleton);
        let mut pose_poles = Vec::new();
        let mut rest = model.pose_buffers();
        rest.local.copy_from_slice(model.rest_local());
        model.finish_pose(&mut rest).map_err(|e| e.to_string())?;
        for spec in specs {
            let (kind, rest_of) = spec
                .split_once(':')
                .ok_or_else(|| format!("--ik {spec}: expected KIND:JOINTS@X,Y,Z"))?;
            let (joints, args) = rest_of
                .split_once('@')
                .ok_or_else(|| format!("--ik {spec}: expected JOINTS@X,Y,Z after '{kind}:'"))?;
            let joints = joints
                .split(',')
                .map(|n| joint(model, spec, n.trim()))
                .collect::<Result<Vec<u32>, String>>()?;
            let tokens: Vec<&str> = args.split(',').collect();
            if tokens.len() < 3 || tokens[..3].iter().any(|t| t.contains('=')) {
                return Err(format!("--ik {spec}: the target needs 3 numbers after '@'"));
            }
            let target = tokens[..3]
                .iter()
                .map(|t| {
                    t.trim()
                        .parse::<f32>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| format!("--ik {spec}: '{t}' is not a finite number"))
                })
                .collect::<Result<Vec<f32>, String>>()?;
            let target = vec3(spec, "target", &target)?;
            let opts = options(spec, &tokens[3..])?;
            let err = |e: marionette_core::ik::IkError| format!("--ik {spec}: {e}");
            let unknown = |k: &str| format!("--ik {spec}: unknown option '{k}' for {kind}");
            match kind {
                "two-bone" => {
                    let [s, m, e] = joints[..] else {
                        return Err(format!(
                            "--ik {spec}: two-bone needs 3 joints, got {}",
                            joints.len()
                        ));
                    };
                    let mut goal = TwoBoneGoal::new(target, Vec3::ZERO);
                    let mut pole = None;
                    let mut soften = 1.0;
                    for (k, v) in &opts {
                        match k.as_str() {
                            "pole" => pole = Some(vec3(spec, k, v)?),
                            "twist" => goal.twist_rad = scalar(spec, k, v)?,
                            "soften" => soften = scalar(spec, k, v)?,
                            "weight" => goal.weight = scalar(spec, k, v)?,
                            _ => return Err(unknown(k)),
                        }
                    }
                    let r = |j: u32| &rest.model[j as usize];
                    // Without a pole: bend as at rest, towards model +Z if it is straight.
                    let hint = pole.unwrap_or(Vec3::Z);
                    let mid_axis = mid_axis_from_pose(r(s), r(m), r(e), hint).ok_or_else(|| {
                        format!("--ik {spec}: the chain has no bend and no usable pole")
                    })?;
                    let ik =
                        TwoBoneIk::new(skeleton, s, m, e, TwoBoneSettings { mid_axis, soften })
                            .map_err(err)?;
                    step.push(skeleton, IkJob::TwoBone(ik)).map_err(err)?;
                    match pole {
                        Some(p) => {
                            goal.pole = p;
                            pose_poles.push(None);
                            let i = step.len() - 1;
                            step.set_goal(i, IkGoal::TwoBone(goal)).map_err(err)?;
                        }
                        None => pose_poles.push(Some(goal)),
                    }
                }
                "aim" => {
                    let [j] = joints[..] else {
                        return Err(format!(
                            "--ik {spec}: aim needs 1 joint, got {}",
                            joints.len()
                        ));
                    };
                    let mut axes = AimAxes {
                        forward: Vec3::Z,
                        ..AimAxes::default()
                    };
                    let mut goal = AimGoal::new(target, Vec3::Y);
                    for (k, v) in &opts {
                        match k.as_str() {
                            "forward" => axes.forward = vec3(spec, k, v)?.normalize_or_zero(),
                            "up" => axes.up = vec3(spec, k, v)?,
                            "offset" => axes.offset = vec3(spec, k, v)?,
                            "pole" => goal.pole = vec3(spec, k, v)?,
                            "twist" => goal.twist_rad = scalar(spec, k, v)?,
                            "weight" => goal.weight = scalar(spec, k, v)?,
                            _ => return Err(unknown(k)),
                        }
                    }
                    let ik = AimIk::new(skeleton, j, axes).map_err(err)?;
                    let i = step.push(skeleton, IkJob::Aim(ik)).map_err(err)?;
                    step.set_goal(i, IkGoal::Aim(goal)).map_err(err)?;
                    pose_poles.push(None);
                }
                "fabrik" | "ccd" => {
                    let mut settings = ChainSettings {
                        solver: if kind == "ccd" {
                            ChainSolver::Ccd
                        } else {
                            ChainSolver::Fabrik
                        },
                        ..ChainSettings::default()
                    };
                    let mut weight = 1.0;
                    for (k, v) in &opts {
                        match k.as_str() {
                            "iterations" => {
                                let n = scalar(spec, k, v)?;
                                if !(1.0..=10_000.0).contains(&n) || n.fract() != 0.0 {
                                    return Err(format!(
                                        "--ik {spec}: iterations must be a whole number in 1..=10000"
                                    ));
                                }
                                settings.max_iterations = n as u32;
                            }
                            "tolerance" => settings.tolerance_m = scalar(spec, k, v)?,
                            "weight" => weight = scalar(spec, k, v)?,
                            _ => return Err(unknown(k)),
                        }
                    }
                    let ik = ChainIk::new(skeleton, &joints, &[], settings).map_err(err)?;
                    let i = step.push(skeleton, IkJob::Chain(ik)).map_err(err)?;
                    step.set_goal(i, IkGoal::Chain { target, weight })
                        .map_err(err)?;
                    pose_poles.push(None);
                }
                _ => {
                    return Err(format!(
                        "--ik {spec}: unknown kind '{kind}' (two-bone, aim, fabrik, ccd)"
                    ))
                }
            }
        }
        Ok(Some(IkSpecs {
            specs: specs.to_vec(),
            step,
            pose_poles,
        }))
    }

    /// Applies every job in order to the sampled pose in `buffers` (local pose, the model
    /// matrices below each corrected joint, and palettes updated) and reports each.
    pub fn apply(
        &mut self,
        model: &Model,
        buffers: &mut PoseBuffers,
    ) -> Result<Vec<IkOut>, String> {
        let mut out = Vec::with_capacity(self.specs.len());
        for (i, spec) in self.specs.iter().enumerate() {
            if let Some(goal) = self.pose_poles[i] {
                // The default pole: the middle joint's side of the start → end line now.
                if let Some(IkJob::TwoBone(ik)) = self.step.job(i) {
                    let p = |j: u32| buffers.model[j as usize].w_axis.truncate();
                    let (s, m, e) = (p(ik.start), p(ik.mid), p(ik.end));
                    let d = e - s;
                    let side = (m - s) - d * ((m - s).dot(d) / d.length_squared().max(1e-30));
                    let pole = if side.length_squared() > 1e-12 {
                        side
                    } else {
                        Vec3::Z
                    };
                    self.step
                        .set_goal(i, IkGoal::TwoBone(TwoBoneGoal { pole, ..goal }))
                        .map_err(|e| e.to_string())?;
                }
            }
            // One job at a time, so each pose-derived pole sees the jobs before it.
            self.step
                .apply_one(i, &mut buffers.local, &mut buffers.model);
            let o = self.step.outcome(i);
            out.push(IkOut {
                spec: spec.clone(),
                reached: o.reached,
                error: o.error_m,
            });
        }
        // The jobs kept the model matrices up to date below each corrected joint; the
        // others stay as sampled, bit for bit.
        model.finish_palettes(buffers).map_err(|e| e.to_string())?;
        Ok(out)
    }
}
