//! The animator's IK step: a list of IK jobs run in order on the blended pose, after the
//! layers are composed and before the model matrices and palettes are final. The game
//! sets each job's goal (target, pole, ground, weight) whenever it likes — every frame
//! usually — and reads back whether it was reached.
//!
//! ```text
//! layers → local pose → local-to-model → IK jobs (each: solve on the model matrices,
//! correct the local pose, refresh the model matrices below it) → palettes
//! ```
//!
//! Jobs are checked when they are added ([`IkStep::push`]); goals when they are set
//! ([`IkStep::set_goal`], the kind must match the job); running allocates nothing.

use glam::{Mat4, Vec3};

use crate::ik::pose::PoseAccess;
use crate::ik::{descendants, update_model};
use crate::ik::{
    AimGoal, AimIk, ChainIk, FootPlacement, Ground, IkError, LookAtChain, TwoBoneGoal, TwoBoneIk,
};
use crate::skeleton::{JointIndex, Skeleton};
use crate::soa::SoaTransform;
use crate::transform::Transform;

/// One IK job of an [`IkStep`].
#[derive(Clone, Debug)]
pub enum IkJob {
    /// A two-bone chain (leg, arm).
    TwoBone(TwoBoneIk),
    /// One aiming joint.
    Aim(AimIk),
    /// Head, neck and spine aiming together.
    LookAt(LookAtChain),
    /// A FABRIK or CCD chain.
    Chain(ChainIk),
    /// Both feet onto the ground.
    Feet(FootPlacement),
}

impl IkJob {
    /// The highest joint the job turns or moves (everything it changes is below it).
    fn top(&self) -> JointIndex {
        match self {
            IkJob::TwoBone(j) => j.start,
            IkJob::Aim(j) => j.joint,
            IkJob::LookAt(j) => *j.joints().last().expect("non-empty"),
            IkJob::Chain(j) => j.joints()[0],
            IkJob::Feet(j) => j.pelvis(),
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            IkJob::TwoBone(_) => "two-bone",
            IkJob::Aim(_) => "aim",
            IkJob::LookAt(_) => "look-at",
            IkJob::Chain(_) => "chain",
            IkJob::Feet(_) => "feet",
        }
    }
}

/// What the game asks of one job; the variant must match the job's kind (aim goals serve
/// both [`IkJob::Aim`] and [`IkJob::LookAt`]).
#[derive(Clone, Debug)]
pub enum IkGoal {
    /// For [`IkJob::TwoBone`].
    TwoBone(TwoBoneGoal),
    /// For [`IkJob::Aim`] and [`IkJob::LookAt`].
    Aim(AimGoal),
    /// For [`IkJob::Chain`]: the end's target (model space) and the weight.
    Chain {
        /// Where the chain's end should be, model space.
        target: Vec3,
        /// Blend from no change (0) to the solution (1).
        weight: f32,
    },
    /// For [`IkJob::Feet`].
    Feet {
        /// The ground under the character.
        ground: Ground,
        /// Blend from no change (0) to feet on the ground (1).
        weight: f32,
    },
}

impl IkGoal {
    fn fits(&self, job: &IkJob) -> bool {
        matches!(
            (self, job),
            (IkGoal::TwoBone(_), IkJob::TwoBone(_))
                | (IkGoal::Aim(_), IkJob::Aim(_) | IkJob::LookAt(_))
                | (IkGoal::Chain { .. }, IkJob::Chain(_))
                | (IkGoal::Feet { .. }, IkJob::Feet(_))
        )
    }

    fn weight(&self) -> f32 {
        match self {
            IkGoal::TwoBone(g) => g.weight,
            IkGoal::Aim(g) => g.weight,
            IkGoal::Chain { weight, .. } | IkGoal::Feet { weight, .. } => *weight,
        }
    }
}

/// How a job did on the last run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IkOutcome {
    /// Whether the target was reached (see each job's result).
    pub reached: bool,
    /// How far from the goal the corrected pose is, model units: the end joint's distance
    /// from the target (two-bone, chain; the larger of the two ankles for feet), or the
    /// target's distance from the aiming ray (aim, look-at).
    pub error_m: f32,
}

#[derive(Clone, Debug)]
struct Entry {
    job: IkJob,
    goal: IkGoal,
    below: Vec<JointIndex>,
    outcome: IkOutcome,
}

/// An ordered list of IK jobs with their current goals (see the module docs). Jobs start
/// with a weight-0 goal: they change nothing until the game sets one.
#[derive(Clone, Debug, Default)]
pub struct IkStep {
    parents: Vec<JointIndex>,
    entries: Vec<Entry>,
}

impl IkStep {
    /// An empty step for `skeleton`.
    #[must_use]
    pub fn new(skeleton: &Skeleton) -> Self {
        IkStep {
            parents: skeleton.parents().to_vec(),
            entries: Vec::new(),
        }
    }

    /// Appends `job` (built on the same skeleton); returns its index for
    /// [`IkStep::set_goal`]. Jobs run in the order they were added.
    pub fn push(&mut self, skeleton: &Skeleton, job: IkJob) -> Result<usize, IkError> {
        if skeleton.parents() != self.parents.as_slice() {
            return Err(IkError::Invalid {
                what: "IK step",
                reason: "the job's skeleton is not the step's".into(),
            });
        }
        let goal = match &job {
            IkJob::TwoBone(_) => IkGoal::TwoBone(TwoBoneGoal {
                weight: 0.0,
                ..TwoBoneGoal::new(Vec3::ZERO, Vec3::Z)
            }),
            IkJob::Aim(_) | IkJob::LookAt(_) => IkGoal::Aim(AimGoal {
                weight: 0.0,
                ..AimGoal::new(Vec3::Z, Vec3::Y)
            }),
            IkJob::Chain(_) => IkGoal::Chain {
                target: Vec3::ZERO,
                weight: 0.0,
            },
            IkJob::Feet(_) => IkGoal::Feet {
                ground: Ground::FLAT,
                weight: 0.0,
            },
        };
        let below = descendants(skeleton, job.top());
        self.entries.push(Entry {
            job,
            goal,
            below,
            outcome: IkOutcome::default(),
        });
        Ok(self.entries.len() - 1)
    }

    /// The parent array of the skeleton the step was built for.
    #[must_use]
    pub fn parents(&self) -> &[JointIndex] {
        &self.parents
    }

    /// Number of jobs.
    #[must_use]
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the step has no job.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Job `job`.
    #[must_use]
    pub fn job(&self, job: usize) -> Option<&IkJob> {
        self.entries.get(job).map(|e| &e.job)
    }

    /// Sets job `job`'s goal (from the next run on). Fails on an unknown job or a goal of
    /// another kind; allocates nothing otherwise.
    pub fn set_goal(&mut self, job: usize, goal: IkGoal) -> Result<(), IkError> {
        let count = self.entries.len();
        let entry = self.entries.get_mut(job).ok_or_else(|| IkError::Invalid {
            what: "IK goal",
            reason: format!("job {job} does not exist ({count} jobs)"),
        })?;
        if !goal.fits(&entry.job) {
            return Err(IkError::Invalid {
                what: "IK goal",
                reason: format!("job {job} is a {} job", entry.job.kind()),
            });
        }
        entry.goal = goal;
        Ok(())
    }

    /// How job `job` did on the last run (default before any).
    #[must_use]
    pub fn outcome(&self, job: usize) -> IkOutcome {
        self.entries.get(job).map(|e| e.outcome).unwrap_or_default()
    }

    /// Runs every job on an AoS pose: `local` is corrected and `model` (its model
    /// matrices, up to date on entry) kept up to date.
    pub fn apply(&mut self, local: &mut [Transform], model: &mut [Mat4]) {
        self.run(local, model);
    }

    /// [`IkStep::apply`] on an SoA pose (what the animator runs).
    pub fn apply_soa(&mut self, local: &mut [SoaTransform], model: &mut [Mat4]) {
        self.run(local, model);
    }

    /// Runs job `job` alone on an AoS pose (as [`IkStep::apply`] does for each job in
    /// turn); nothing for an unknown job.
    pub fn apply_one(&mut self, job: usize, local: &mut [Transform], model: &mut [Mat4]) {
        if let Some(e) = self.entries.get_mut(job) {
            run_entry(&self.parents, e, local, model);
        }
    }

    fn run<P: PoseAccess + ?Sized>(&mut self, local: &mut P, model: &mut [Mat4]) {
        for e in &mut self.entries {
            run_entry(&self.parents, e, local, model);
        }
    }
}

/// One job on the pose: solve, correct, refresh the model matrices below it.
fn run_entry<P: PoseAccess + ?Sized>(
    parents: &[JointIndex],
    e: &mut Entry,
    local: &mut P,
    model: &mut [Mat4],
) {
    let w = e.goal.weight();
    if w.is_nan() || w <= 0.0 {
        e.outcome = IkOutcome::default();
        return;
    }
    let refresh = |local: &P, model: &mut [Mat4]| {
        update_model(parents, &e.below, |j| local.get(j), model);
    };
    e.outcome = match (&e.job, &e.goal) {
        (IkJob::TwoBone(ik), IkGoal::TwoBone(goal)) => {
            let c = ik.solve(model, goal);
            local.rotate(ik.start as usize, c.start);
            local.rotate(ik.mid as usize, c.mid);
            refresh(local, model);
            IkOutcome {
                reached: c.reached,
                error_m: (model[ik.end as usize].w_axis.truncate() - goal.target).length(),
            }
        }
        (IkJob::Aim(ik), IkGoal::Aim(goal)) => {
            let c = ik.solve(model, goal);
            local.rotate(ik.joint as usize, c.rotation);
            refresh(local, model);
            IkOutcome {
                reached: c.reached,
                error_m: ray_miss(&model[ik.joint as usize], ik.axes(), goal.target),
            }
        }
        (IkJob::LookAt(ik), IkGoal::Aim(goal)) => {
            let c = ik.solve(model, goal);
            for (&j, &q) in ik.joints().iter().zip(&c.rotations) {
                local.rotate(j as usize, q);
            }
            refresh(local, model);
            let head = ik.joints()[0] as usize;
            IkOutcome {
                reached: c.reached,
                error_m: ray_miss(&model[head], ik.axes(), goal.target),
            }
        }
        (IkJob::Chain(ik), IkGoal::Chain { target, weight }) => {
            let r = ik.solve_pose(model, local, *target, *weight);
            refresh(local, model);
            IkOutcome {
                reached: r.reached,
                error_m: r.error_m,
            }
        }
        (IkJob::Feet(ik), IkGoal::Feet { ground, weight }) => {
            let r = ik.solve_pose(local, model, ground, *weight);
            IkOutcome {
                reached: r.reached[0] && r.reached[1],
                error_m: r.error_m,
            }
        }
        // `set_goal` keeps goals matched to their jobs.
        _ => IkOutcome::default(),
    };
}

/// Distance from `target` to the ray a joint aims along (from its offset, along its
/// forward axis), model units.
fn ray_miss(joint: &Mat4, axes: &crate::ik::AimAxes, target: Vec3) -> f32 {
    let origin = joint.transform_point3(axes.offset);
    let forward = joint.transform_vector3(axes.forward).normalize_or_zero();
    let to = target - origin;
    let along = to.dot(forward);
    if along <= 0.0 {
        to.length()
    } else {
        (to - forward * along).length()
    }
}
