//! The skeleton: joints in parent-before-child order.
//!
//! Parent indices are `u32` with [`NO_PARENT`] for roots. ozz uses `i16` and the seed's
//! format a `U8` (255 joints at most); marionette keeps the whole glTF node tree as one
//! hierarchy (RecursiveSkeletons has 840 nodes), so a 16-bit index would be a real limit
//! for large scenes. Four bytes per joint is noise next to the 40-byte pose it indexes.

use crate::hash::JointId;
use crate::transform::Transform;
use std::collections::BinaryHeap;

/// A joint's position in the skeleton's arrays.
pub type JointIndex = u32;

/// The parent index of a root joint.
pub const NO_PARENT: JointIndex = u32::MAX;

/// Input to [`Skeleton::new`]: one joint, in any order.
#[derive(Clone, Debug)]
pub struct JointDef {
    /// The joint's name (what lookups by name match).
    pub name: String,
    /// Index of the parent *in the input slice*, or `None` for a root.
    pub parent: Option<usize>,
    /// Rest (bind-time) local pose.
    pub rest: Transform,
}

/// Why a skeleton could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkeletonError {
    #[error("joint {joint} ('{name}'): parent index {parent} is out of range (there are {count} joints)")]
    /// A joint's parent index is not a joint.
    ParentOutOfRange {
        /// Joint index in the input slice.
        joint: usize,
        /// Joint name.
        name: String,
        /// The parent index given (input-slice index).
        parent: usize,
        /// Number of joints.
        count: usize,
    },
    #[error("joint {joint} ('{name}') is part of a parent cycle: {path}")]
    /// Following parents from a joint leads back to it.
    Cycle {
        /// Joint index.
        joint: usize,
        /// Joint name.
        name: String,
        /// The cycle, as a chain of joints.
        path: String,
    },
    #[error("joint {joint} ('{name}'): rest pose has a non-finite value")]
    /// A joint's rest transform has a NaN or infinite component.
    NonFinite {
        /// Joint index.
        joint: usize,
        /// Joint name.
        name: String,
    },
    #[error("{count} joints exceed the limit of {max}")]
    /// More joints than the skeleton supports.
    TooManyJoints {
        /// Joints given.
        count: usize,
        /// The limit.
        max: usize,
    },
}

/// An immutable joint hierarchy. Every parent comes before its children.
#[derive(Clone, Debug, Default)]
pub struct Skeleton {
    names: Vec<String>,
    ids: Vec<JointId>,
    parents: Vec<JointIndex>,
    rest_pose: Vec<Transform>,
    /// (id, index) sorted by id, for lookup by id.
    id_lookup: Vec<(JointId, JointIndex)>,
}

impl Skeleton {
    /// Builds a skeleton from joints in any order.
    ///
    /// Joints are sorted so that parents precede children; where the input already is in
    /// that order, it is kept. Returns the skeleton and the remap `input index → joint index`.
    pub fn new(joints: &[JointDef]) -> Result<(Skeleton, Vec<JointIndex>), SkeletonError> {
        let count = joints.len();
        if count >= NO_PARENT as usize {
            return Err(SkeletonError::TooManyJoints {
                count,
                max: NO_PARENT as usize - 1,
            });
        }
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); count];
        let mut ready = BinaryHeap::new();
        for (i, joint) in joints.iter().enumerate() {
            if !joint.rest.is_finite() {
                return Err(SkeletonError::NonFinite {
                    joint: i,
                    name: joint.name.clone(),
                });
            }
            match joint.parent {
                None => ready.push(std::cmp::Reverse(i)),
                Some(p) if p >= count => {
                    return Err(SkeletonError::ParentOutOfRange {
                        joint: i,
                        name: joint.name.clone(),
                        parent: p,
                        count,
                    })
                }
                Some(p) => children[p].push(i),
            }
        }
        // Kahn's algorithm, always taking the smallest ready input index: an input that is
        // already parent-first comes out unchanged.
        let mut remap = vec![NO_PARENT; count];
        let mut order = Vec::with_capacity(count);
        while let Some(std::cmp::Reverse(i)) = ready.pop() {
            remap[i] = order.len() as JointIndex;
            order.push(i);
            for &c in &children[i] {
                ready.push(std::cmp::Reverse(c));
            }
        }
        if order.len() != count {
            let start = (0..count).find(|&i| remap[i] == NO_PARENT).unwrap_or(0);
            return Err(cycle_error(joints, start));
        }
        let mut skeleton = Skeleton {
            names: Vec::with_capacity(count),
            ids: Vec::with_capacity(count),
            parents: Vec::with_capacity(count),
            rest_pose: Vec::with_capacity(count),
            id_lookup: Vec::with_capacity(count),
        };
        for &i in &order {
            let joint = &joints[i];
            skeleton.names.push(joint.name.clone());
            skeleton.ids.push(JointId::from_name(&joint.name));
            skeleton
                .parents
                .push(joint.parent.map_or(NO_PARENT, |p| remap[p]));
            skeleton.rest_pose.push(joint.rest);
        }
        skeleton.id_lookup = skeleton
            .ids
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, i as JointIndex))
            .collect();
        skeleton.id_lookup.sort();
        Ok((skeleton, remap))
    }

    /// Number of joints.
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.parents.len()
    }

    /// Parent of each joint ([`NO_PARENT`] for roots); `parents()[i] < i` for every non-root.
    #[must_use]
    pub fn parents(&self) -> &[JointIndex] {
        &self.parents
    }

    /// Joint names, by joint index.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Hashed joint names, by joint index.
    #[must_use]
    pub fn ids(&self) -> &[JointId] {
        &self.ids
    }

    /// Rest local pose of every joint.
    #[must_use]
    pub fn rest_pose(&self) -> &[Transform] {
        &self.rest_pose
    }

    /// First joint whose name hashes to `id`.
    #[must_use]
    pub fn find_by_id(&self, id: JointId) -> Option<JointIndex> {
        let at = self.id_lookup.partition_point(|&(k, _)| k < id);
        self.id_lookup[at..]
            .iter()
            .take_while(|&&(k, _)| k == id)
            .map(|&(_, i)| i)
            .min()
    }

    /// First joint called `name` (by hash, confirmed by string compare).
    #[must_use]
    pub fn find_by_name(&self, name: &str) -> Option<JointIndex> {
        let id = JointId::from_name(name);
        let at = self.id_lookup.partition_point(|&(k, _)| k < id);
        self.id_lookup[at..]
            .iter()
            .take_while(|&&(k, _)| k == id)
            .map(|&(_, i)| i)
            .filter(|&i| self.names[i as usize] == name)
            .min()
    }

    /// Depth of each joint (roots are 0).
    #[must_use]
    pub fn depths(&self) -> Vec<u32> {
        let mut depth = vec![0u32; self.parents.len()];
        for i in 0..self.parents.len() {
            let p = self.parents[i];
            if p != NO_PARENT {
                depth[i] = depth[p as usize] + 1;
            }
        }
        depth
    }
}

fn cycle_error(joints: &[JointDef], start: usize) -> SkeletonError {
    // Walk up from `start` until a joint repeats: the repeated joint is on the cycle.
    let mut seen = vec![false; joints.len()];
    let mut at = start;
    while !seen[at] {
        seen[at] = true;
        match joints[at].parent {
            Some(p) => at = p,
            None => break,
        }
    }
    let first = at;
    let mut path = vec![first.to_string()];
    let mut at = joints[first].parent.unwrap_or(first);
    while at != first && path.len() <= joints.len() {
        path.push(at.to_string());
        at = joints[at].parent.unwrap_or(first);
    }
    path.push(first.to_string());
    SkeletonError::Cycle {
        joint: first,
        name: joints[first].name.clone(),
        path: path.join(" → child of "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn def(name: &str, parent: Option<usize>) -> JointDef {
        JointDef {
            name: name.into(),
            parent,
            rest: Transform::IDENTITY,
        }
    }

    #[test]
    fn keeps_parent_first_input_order() {
        let (s, remap) =
            Skeleton::new(&[def("a", None), def("b", Some(0)), def("c", Some(1))]).unwrap();
        assert_eq!(remap, vec![0, 1, 2]);
        assert_eq!(s.parents(), &[NO_PARENT, 0, 1]);
    }

    #[test]
    fn resorts_children_before_parents() {
        let (s, remap) =
            Skeleton::new(&[def("c", Some(2)), def("a", None), def("b", Some(1))]).unwrap();
        assert_eq!(remap, vec![2, 0, 1]);
        assert_eq!(s.names(), &["a", "b", "c"]);
        assert_eq!(s.parents(), &[NO_PARENT, 0, 1]);
    }

    #[test]
    fn rejects_cycles_naming_the_joint() {
        let err =
            Skeleton::new(&[def("r", None), def("x", Some(2)), def("y", Some(1))]).unwrap_err();
        match &err {
            SkeletonError::Cycle { joint, .. } => assert!(*joint == 1 || *joint == 2),
            other => panic!("{other:?}"),
        }
        assert!(err.to_string().contains("cycle"), "{err}");
        let self_loop = Skeleton::new(&[def("s", Some(0))]).unwrap_err();
        assert!(matches!(self_loop, SkeletonError::Cycle { joint: 0, .. }));
    }

    #[test]
    fn rejects_out_of_range_and_non_finite() {
        let err = Skeleton::new(&[def("a", Some(7))]).unwrap_err();
        assert!(matches!(
            err,
            SkeletonError::ParentOutOfRange { parent: 7, .. }
        ));
        let mut bad = def("nan", None);
        bad.rest.translation.x = f32::NAN;
        let err = Skeleton::new(&[bad]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "joint 0 ('nan'): rest pose has a non-finite value"
        );
    }

    #[test]
    fn looks_up_by_name_and_id() {
        let (s, _) = Skeleton::new(&[def("hips", None), def("spine", Some(0))]).unwrap();
        assert_eq!(s.find_by_name("spine"), Some(1));
        assert_eq!(s.find_by_id(JointId::from_name("hips")), Some(0));
        assert_eq!(s.find_by_name("tail"), None);
    }
}
