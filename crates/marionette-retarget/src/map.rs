//! Which target joint is driven by which source joint: naming conventions, same-name
//! matching and user map files.

use crate::error::RetargetError;
use marionette_core::{JointIndex, Skeleton};
use std::collections::{BTreeMap, HashMap};

/// A joint's part in a humanoid skeleton, shared by the built-in conventions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[allow(missing_docs)]
pub enum Role {
    Hips,
    Spine,
    Chest,
    UpperChest,
    Neck,
    UpperNeck,
    Head,
    LeftHipJoint,
    LeftUpperLeg,
    LeftLowerLeg,
    LeftFoot,
    LeftToes,
    RightHipJoint,
    RightUpperLeg,
    RightLowerLeg,
    RightFoot,
    RightToes,
    LeftShoulder,
    LeftUpperArm,
    LeftLowerArm,
    LeftHand,
    LeftFingerBase,
    LeftFingers,
    LeftThumb,
    RightShoulder,
    RightUpperArm,
    RightLowerArm,
    RightHand,
    RightFingerBase,
    RightFingers,
    RightThumb,
}

impl Role {
    /// The roles whose joints touch the ground in contacts (feet and toes).
    pub const FEET: [Role; 4] = [
        Role::LeftFoot,
        Role::LeftToes,
        Role::RightFoot,
        Role::RightToes,
    ];
}

/// A naming convention: the joint name of each role it has.
#[derive(Clone, Copy, Debug)]
pub struct Convention {
    /// Display name, e.g. `"CMU MotionBuilder-friendly"`.
    pub name: &'static str,
    /// `(role, joint name)`; names compare case-insensitively, after any `namespace:`
    /// prefix (`mixamorig:Hips`) is dropped.
    pub joints: &'static [(Role, &'static str)],
}

use Role::*;

/// The built-in conventions, tried on each skeleton; the one matching most joint names wins
/// (ties go to the earlier entry).
pub const CONVENTIONS: &[Convention] = &[
    Convention {
        name: "CMU MotionBuilder-friendly",
        joints: &[
            (Hips, "Hips"),
            (Spine, "LowerBack"),
            (Chest, "Spine"),
            (UpperChest, "Spine1"),
            (Neck, "Neck"),
            (UpperNeck, "Neck1"),
            (Head, "Head"),
            (LeftHipJoint, "LHipJoint"),
            (LeftUpperLeg, "LeftUpLeg"),
            (LeftLowerLeg, "LeftLeg"),
            (LeftFoot, "LeftFoot"),
            (LeftToes, "LeftToeBase"),
            (RightHipJoint, "RHipJoint"),
            (RightUpperLeg, "RightUpLeg"),
            (RightLowerLeg, "RightLeg"),
            (RightFoot, "RightFoot"),
            (RightToes, "RightToeBase"),
            (LeftShoulder, "LeftShoulder"),
            (LeftUpperArm, "LeftArm"),
            (LeftLowerArm, "LeftForeArm"),
            (LeftHand, "LeftHand"),
            (LeftFingerBase, "LeftFingerBase"),
            (LeftFingers, "LFingers"),
            (LeftThumb, "LThumb"),
            (RightShoulder, "RightShoulder"),
            (RightUpperArm, "RightArm"),
            (RightLowerArm, "RightForeArm"),
            (RightHand, "RightHand"),
            (RightFingerBase, "RightFingerBase"),
            (RightFingers, "RFingers"),
            (RightThumb, "RThumb"),
        ],
    },
    Convention {
        name: "CMU 3dsMax-friendly",
        joints: &[
            (Hips, "Hips"),
            (Spine, "lowerback"),
            (Chest, "Chest"),
            (UpperChest, "Chest2"),
            (Neck, "lowerneck"),
            (UpperNeck, "Neck"),
            (Head, "Head"),
            (LeftHipJoint, "LHipJoint"),
            (LeftUpperLeg, "LeftHip"),
            (LeftLowerLeg, "LeftKnee"),
            (LeftFoot, "LeftAnkle"),
            (LeftToes, "LeftToe"),
            (RightHipJoint, "RHipJoint"),
            (RightUpperLeg, "RightHip"),
            (RightLowerLeg, "RightKnee"),
            (RightFoot, "RightAnkle"),
            (RightToes, "RightToe"),
            (LeftShoulder, "LeftCollar"),
            (LeftUpperArm, "LeftShoulder"),
            (LeftLowerArm, "LeftElbow"),
            (LeftHand, "LeftWrist"),
            (LeftFingerBase, "lhand"),
            (LeftFingers, "LFingers"),
            (LeftThumb, "LThumb"),
            (RightShoulder, "RightCollar"),
            (RightUpperArm, "RightShoulder"),
            (RightLowerArm, "RightElbow"),
            (RightHand, "RightWrist"),
            (RightFingerBase, "rhand"),
            (RightFingers, "RFingers"),
            (RightThumb, "RThumb"),
        ],
    },
    Convention {
        name: "Mixamo-style",
        joints: &[
            (Hips, "Hips"),
            (Spine, "Spine"),
            (Chest, "Spine1"),
            (UpperChest, "Spine2"),
            (Neck, "Neck"),
            (Head, "Head"),
            (LeftUpperLeg, "LeftUpLeg"),
            (LeftLowerLeg, "LeftLeg"),
            (LeftFoot, "LeftFoot"),
            (LeftToes, "LeftToeBase"),
            (RightUpperLeg, "RightUpLeg"),
            (RightLowerLeg, "RightLeg"),
            (RightFoot, "RightFoot"),
            (RightToes, "RightToeBase"),
            (LeftShoulder, "LeftShoulder"),
            (LeftUpperArm, "LeftArm"),
            (LeftLowerArm, "LeftForeArm"),
            (LeftHand, "LeftHand"),
            (RightShoulder, "RightShoulder"),
            (RightUpperArm, "RightArm"),
            (RightLowerArm, "RightForeArm"),
            (RightHand, "RightHand"),
        ],
    },
    Convention {
        name: "DAZ-style",
        joints: &[
            (Hips, "hip"),
            (Spine, "abdomen"),
            (Chest, "chest"),
            (Neck, "neck"),
            (Head, "head"),
            (LeftHipJoint, "lButtock"),
            (LeftUpperLeg, "lThigh"),
            (LeftLowerLeg, "lShin"),
            (LeftFoot, "lFoot"),
            (RightHipJoint, "rButtock"),
            (RightUpperLeg, "rThigh"),
            (RightLowerLeg, "rShin"),
            (RightFoot, "rFoot"),
            (LeftShoulder, "lCollar"),
            (LeftUpperArm, "lShldr"),
            (LeftLowerArm, "lForeArm"),
            (LeftHand, "lHand"),
            (RightShoulder, "rCollar"),
            (RightUpperArm, "rShldr"),
            (RightLowerArm, "rForeArm"),
            (RightHand, "rHand"),
        ],
    },
];

/// Fewest roles a convention must match, the hips among them, to count as detected.
const MIN_ROLES: usize = 8;

/// A joint name without a `namespace:` prefix, lowercased.
fn plain(name: &str) -> String {
    name.rsplit(':').next().unwrap_or(name).to_ascii_lowercase()
}

/// Joint index by plain name; the first joint (parent-first order) wins where names repeat.
fn plain_index(skeleton: &Skeleton) -> HashMap<String, JointIndex> {
    let mut index = HashMap::new();
    for (j, name) in skeleton.names().iter().enumerate() {
        index.entry(plain(name)).or_insert(j as JointIndex);
    }
    index
}

impl Convention {
    /// The joint of each role of this convention that `skeleton` has.
    #[must_use]
    pub fn roles_in(&self, skeleton: &Skeleton) -> BTreeMap<Role, JointIndex> {
        let index = plain_index(skeleton);
        self.joints
            .iter()
            .filter_map(|&(role, name)| index.get(&plain(name)).map(|&j| (role, j)))
            .collect()
    }

    /// The convention that names the most of `skeleton`'s joints (at least 8 roles, the
    /// hips among them), with its roles.
    #[must_use]
    pub fn detect(
        skeleton: &Skeleton,
    ) -> Option<(&'static Convention, BTreeMap<Role, JointIndex>)> {
        let mut best: Option<(&'static Convention, BTreeMap<Role, JointIndex>)> = None;
        for c in CONVENTIONS {
            let roles = c.roles_in(skeleton);
            if roles.len() < MIN_ROLES || !roles.contains_key(&Hips) {
                continue;
            }
            let better = match &best {
                None => true,
                Some((_, b)) => roles.len() > b.len(),
            };
            if better {
                best = Some((c, roles));
            }
        }
        best
    }
}

/// How a [`JointMap`] was made.
#[derive(Clone, Debug, PartialEq)]
pub enum MapSource {
    /// Built-in conventions detected on each side.
    Conventions {
        /// The source's convention.
        source: &'static str,
        /// The target's convention.
        target: &'static str,
    },
    /// Joints with the same names.
    SameNames,
    /// A user map file.
    File,
    /// A user map file whose source names are written for another convention than the
    /// source's, read role by role.
    FileTranslated {
        /// The convention the map's source names follow.
        written_for: &'static str,
        /// The source's convention.
        source: &'static str,
    },
}

impl std::fmt::Display for MapSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MapSource::Conventions { source, target } => {
                write!(f, "built-in conventions: source {source}, target {target}")
            }
            MapSource::SameNames => f.write_str("same joint names"),
            MapSource::File => f.write_str("map file"),
            MapSource::FileTranslated {
                written_for,
                source,
            } => write!(
                f,
                "map file (source names for {written_for}, read as {source})"
            ),
        }
    }
}

/// Target joint → source joint pairs, and the source joints that touch the ground.
#[derive(Clone, Debug, PartialEq)]
pub struct JointMap {
    /// `(target joint, source joint)`, ascending by target joint; each target joint once.
    pub pairs: Vec<(JointIndex, JointIndex)>,
    /// Source joints whose contacts with the ground are detected (feet and toes).
    pub feet: Vec<JointIndex>,
    /// How the map was made.
    pub how: MapSource,
}

fn first_names(skeleton: &Skeleton) -> String {
    let names = skeleton.names();
    let mut s = names
        .iter()
        .take(12)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > 12 {
        s.push_str(&format!(", … {} in all", names.len()));
    }
    s
}

/// The source's feet: from its convention where one is detected.
fn convention_feet(source: &Skeleton) -> Vec<JointIndex> {
    Convention::detect(source)
        .map(|(_, roles)| {
            Role::FEET
                .iter()
                .filter_map(|r| roles.get(r).copied())
                .collect()
        })
        .unwrap_or_default()
}

impl JointMap {
    /// Pairs joints of the same name (the n-th joint of a name with the n-th of the same
    /// name), when they cover at least 80 % of the target's joints and its first root.
    #[must_use]
    pub fn by_name(source: &Skeleton, target: &Skeleton) -> Option<JointMap> {
        let mut by_name: HashMap<&str, Vec<JointIndex>> = HashMap::new();
        for (j, name) in source.names().iter().enumerate() {
            by_name
                .entry(name.as_str())
                .or_default()
                .push(j as JointIndex);
        }
        let mut seen: HashMap<&str, usize> = HashMap::new();
        let mut pairs = Vec::new();
        for (k, name) in target.names().iter().enumerate() {
            let n = seen.entry(name.as_str()).or_insert(0);
            if let Some(&j) = by_name.get(name.as_str()).and_then(|v| v.get(*n)) {
                pairs.push((k as JointIndex, j));
            }
            *n += 1;
        }
        let count = target.joint_count();
        (count > 0 && pairs.len() * 5 >= count * 4 && pairs.first().is_some_and(|p| p.0 == 0)).then(
            || JointMap {
                pairs,
                feet: convention_feet(source),
                how: MapSource::SameNames,
            },
        )
    }

    /// Built-in conventions: the best one on each side, matched role by role.
    pub fn by_conventions(source: &Skeleton, target: &Skeleton) -> Result<JointMap, RetargetError> {
        let (sc, sroles) =
            Convention::detect(source).ok_or_else(|| RetargetError::NoConvention {
                side: "source",
                joints: first_names(source),
            })?;
        let (tc, troles) =
            Convention::detect(target).ok_or_else(|| RetargetError::NoConvention {
                side: "target",
                joints: first_names(target),
            })?;
        let mut pairs: Vec<(JointIndex, JointIndex)> = troles
            .iter()
            .filter_map(|(role, &k)| sroles.get(role).map(|&j| (k, j)))
            .collect();
        pairs.sort_unstable();
        pairs.dedup_by_key(|p| p.0);
        let feet = Role::FEET
            .iter()
            .filter_map(|r| sroles.get(r).copied())
            .collect();
        Ok(JointMap {
            pairs,
            feet,
            how: MapSource::Conventions {
                source: sc.name,
                target: tc.name,
            },
        })
    }

    /// Without a map file: same names first (the same skeleton in other proportions), then
    /// the built-in conventions.
    pub fn automatic(source: &Skeleton, target: &Skeleton) -> Result<JointMap, RetargetError> {
        if let Some(map) = Self::by_name(source, target) {
            return Ok(map);
        }
        Self::by_conventions(source, target)
    }

    /// A map file: TOML with a `[joints]` table of `target_joint = "source_joint"` lines,
    /// and optionally `feet = ["source joint", …]` (the joints whose ground contacts are
    /// detected; by default the feet and toes of the source's convention). Every name must
    /// exist; the errors list all names that do not.
    pub fn from_toml(
        text: &str,
        source: &Skeleton,
        target: &Skeleton,
    ) -> Result<JointMap, RetargetError> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            joints: BTreeMap<String, String>,
            #[serde(default)]
            feet: Option<Vec<String>>,
        }
        let file: File = toml::from_str(text).map_err(|e| {
            RetargetError::MapFile(e.message().lines().next().unwrap_or_default().to_string())
        })?;
        if file.joints.is_empty() {
            return Err(RetargetError::NothingMatched(
                "map file [joints] is empty".into(),
            ));
        }
        let missing = |side: &'static str, names: Vec<&str>| RetargetError::MissingJoints {
            what: "map file".into(),
            side,
            joints: names.join(", "),
        };
        let absent_targets: Vec<&str> = file
            .joints
            .keys()
            .map(String::as_str)
            .filter(|n| target.find_by_name(n).is_none())
            .collect();
        if !absent_targets.is_empty() {
            return Err(missing("target", absent_targets));
        }
        // A map written for another convention than the source's is read role by role:
        // names are translated as a whole, never one by one (`LeftShoulder` is the collar in
        // one CMU release and the upper arm in the other).
        let names: Vec<&str> = file
            .joints
            .values()
            .map(String::as_str)
            .chain(file.feet.iter().flatten().map(String::as_str))
            .collect();
        let literal = names.iter().all(|n| source.find_by_name(n).is_some());
        // The convention naming most of them (more than half; ties to the earlier one).
        let written_for = CONVENTIONS
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let known = names
                    .iter()
                    .filter(|n| c.joints.iter().any(|(_, m)| plain(m) == plain(n)))
                    .count();
                (known, usize::MAX - i, c)
            })
            .filter(|&(known, _, _)| known * 2 > names.len())
            .max_by_key(|&(known, order, _)| (known, order))
            .map(|(_, _, c)| c);
        let translation = match (literal, written_for, Convention::detect(source)) {
            (false, Some(m), Some((sc, roles))) if m.name != sc.name => Some((m, sc, roles)),
            _ => None,
        };
        let find_source = |n: &str| -> Option<JointIndex> {
            if let Some((m, _, roles)) = &translation {
                if let Some(&(role, _)) = m.joints.iter().find(|(_, x)| plain(x) == plain(n)) {
                    return roles.get(&role).copied();
                }
            }
            source.find_by_name(n)
        };
        let mut absent_sources: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| find_source(n).is_none())
            .collect();
        absent_sources.sort_unstable();
        absent_sources.dedup();
        if !absent_sources.is_empty() {
            return Err(missing("source", absent_sources));
        }
        let find_target = |n: &str| target.find_by_name(n).expect("checked above");
        let find = |n: &str| find_source(n).expect("checked above");
        let mut pairs: Vec<(JointIndex, JointIndex)> = file
            .joints
            .iter()
            .map(|(t, s)| (find_target(t), find(s)))
            .collect();
        pairs.sort_unstable();
        let feet = match &file.feet {
            Some(names) => names.iter().map(|n| find(n)).collect(),
            None => convention_feet(source),
        };
        let how = match &translation {
            Some((m, sc, _)) => MapSource::FileTranslated {
                written_for: m.name,
                source: sc.name,
            },
            None => MapSource::File,
        };
        Ok(JointMap { pairs, feet, how })
    }

    /// Target joints the map drives, by name.
    #[must_use]
    pub fn unmapped_targets(&self, target: &Skeleton) -> Vec<String> {
        let mut mapped = vec![false; target.joint_count()];
        for &(k, _) in &self.pairs {
            mapped[k as usize] = true;
        }
        target
            .names()
            .iter()
            .zip(mapped)
            .filter(|(_, m)| !m)
            .map(|(n, _)| n.clone())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use marionette_core::{JointDef, Transform};

    fn skeleton(names: &[&str]) -> Skeleton {
        let defs: Vec<JointDef> = names
            .iter()
            .enumerate()
            .map(|(i, n)| JointDef {
                name: n.to_string(),
                parent: (i > 0).then_some(0),
                rest: Transform::IDENTITY,
            })
            .collect();
        Skeleton::new(&defs).unwrap().0
    }

    #[test]
    fn mixamo_prefix_and_case_are_ignored_and_spine2_decides() {
        let s = skeleton(&[
            "mixamorig:Hips",
            "mixamorig:Spine",
            "mixamorig:Spine1",
            "mixamorig:Spine2",
            "mixamorig:Neck",
            "mixamorig:Head",
            "mixamorig:LeftUpLeg",
            "mixamorig:LeftLeg",
            "mixamorig:LeftFoot",
            "mixamorig:RightUpLeg",
        ]);
        let (c, roles) = Convention::detect(&s).unwrap();
        assert_eq!(c.name, "Mixamo-style");
        assert_eq!(roles[&Role::UpperChest], 3);
    }

    #[test]
    fn map_file_errors_name_every_missing_joint() {
        let s = skeleton(&["Hips", "Spine"]);
        let t = skeleton(&["root", "spine"]);
        let e = JointMap::from_toml(
            "[joints]\nroot = \"Hips\"\nneck = \"Neck\"\nhead = \"Head\"\n",
            &s,
            &t,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "map file: target joints not found: head, neck"
        );
        let e = JointMap::from_toml("[joints]\nroot = \"Hips\"\nspine = \"Chest\"\n", &s, &t)
            .unwrap_err();
        assert_eq!(e.to_string(), "map file: source joints not found: Chest");
        let e = JointMap::from_toml("[joints]\n", &s, &t).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = JointMap::from_toml("joints = 3", &s, &t).unwrap_err();
        assert!(e.to_string().starts_with("map file: "), "{e}");
    }
}
