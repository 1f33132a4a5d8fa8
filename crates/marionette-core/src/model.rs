//! A model: one joint hierarchy with its skins, meshes, morph-weight slots and clips.
//!
//! For glTF the hierarchy is the whole node tree (rigid pieces, skeleton joints and mesh
//! nodes alike); skins are views onto it. Every importer produces a [`Model`].

use crate::clip::{Clip, ClipError};
use crate::local_to_model::{JobError, LocalToModelJob};
use crate::mesh::Mesh;
use crate::morph::apply_morph_targets;
use crate::sampling::{SamplingContext, SamplingJob};
use crate::skeleton::{JointIndex, Skeleton};
use crate::skin::Skin;
use crate::skin_simd::SkinningStreams;
use crate::transform::Transform;
use glam::{Mat4, Vec3};

/// A mesh placed at a joint, optionally skinned, optionally morphed.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshInstance {
    /// The joint (node) that instantiates the mesh.
    pub joint: JointIndex,
    /// Index into [`Model::meshes`].
    pub mesh: usize,
    /// Index into [`Model::skins`] (`None`: drawn rigidly at the joint).
    pub skin: Option<usize>,
    /// The morph-weight slot of this instance, where the mesh has targets.
    pub morph_slot: Option<usize>,
}

/// A run of morph weights in the pose's flat weight array, owned by one mesh instance.
#[derive(Clone, Debug, PartialEq)]
pub struct MorphSlot {
    /// The joint of the mesh instance that owns the slot (the instance's `joint`).
    pub joint: JointIndex,
    /// First weight in the flat array.
    pub offset: u32,
    /// Number of weights (targets).
    pub count: u32,
}

/// Errors raised while assembling a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("mesh instance {instance}: {reason}")]
    /// A mesh instance or the morph slots do not fit the model (joint, mesh, skin or slot out of range; slots not contiguous; rest weight count wrong).
    Instance {
        /// Mesh instance index (0 for errors about the slots as a whole).
        instance: usize,
        /// What is wrong.
        reason: String,
    },
    #[error(transparent)]
    /// A clip does not fit the model (a track targets a missing joint or slot).
    Clip(#[from] ClipError),
}

/// Skeleton + skins + meshes + clips. Immutable once built; `Send + Sync`.
#[derive(Clone, Debug, Default)]
pub struct Model {
    /// The joint hierarchy.
    pub skeleton: Skeleton,
    /// Skins: views onto the skeleton's joints with inverse bind matrices.
    pub skins: Vec<Skin>,
    /// Meshes, referenced by [`MeshInstance::mesh`].
    pub meshes: Vec<Mesh>,
    /// Meshes placed at joints.
    pub instances: Vec<MeshInstance>,
    /// Morph-weight slots, contiguous from offset 0.
    pub morph_slots: Vec<MorphSlot>,
    /// The animation clips.
    pub clips: Vec<Clip>,
    rest_weights: Vec<f32>,
    weight_offsets: Vec<u32>,
    /// Per mesh, per primitive: the influences laid out for the fast skinning kernels
    /// (what ships; `skin_vertices` is the reference).
    streams: Vec<Vec<Option<SkinningStreams>>>,
}

/// Caller-owned buffers for evaluating one pose of a model.
#[derive(Clone, Debug, Default)]
pub struct PoseBuffers {
    /// Local (parent-relative) transform per joint.
    pub local: Vec<Transform>,
    /// Model-space matrix per joint.
    pub model: Vec<Mat4>,
    /// Morph weights, laid out by [`MorphSlot`].
    pub weights: Vec<f32>,
    /// Skinning palette per skin.
    pub palettes: Vec<Vec<Mat4>>,
}

/// Scratch space for deforming a primitive (reused across calls).
#[derive(Clone, Debug, Default)]
pub struct DeformScratch {
    morphed_positions: Vec<Vec3>,
    morphed_normals: Vec<Vec3>,
}

impl Model {
    /// Assembles a model, checking instances and clip targets against the skeleton.
    ///
    /// `rest_weights` holds each morph slot's default weights, laid out by the slots.
    pub fn new(
        skeleton: Skeleton,
        skins: Vec<Skin>,
        meshes: Vec<Mesh>,
        instances: Vec<MeshInstance>,
        morph_slots: Vec<MorphSlot>,
        rest_weights: Vec<f32>,
        clips: Vec<Clip>,
    ) -> Result<Model, ModelError> {
        let joints = skeleton.joint_count();
        for (i, inst) in instances.iter().enumerate() {
            let bad = |reason: String| ModelError::Instance {
                instance: i,
                reason,
            };
            if inst.joint as usize >= joints {
                return Err(bad(format!("joint {} out of range", inst.joint)));
            }
            let Some(mesh) = meshes.get(inst.mesh) else {
                return Err(bad(format!("mesh {} out of range", inst.mesh)));
            };
            if let Some(s) = inst.skin {
                if s >= skins.len() {
                    return Err(bad(format!("skin {s} out of range")));
                }
            }
            match inst.morph_slot {
                Some(slot) => match morph_slots.get(slot) {
                    Some(ms) if ms.count as usize == mesh.morph_target_count() => {}
                    _ => return Err(bad(format!("morph slot {slot} does not fit the mesh"))),
                },
                None if mesh.morph_target_count() > 0 => {
                    return Err(bad("mesh has morph targets but no weight slot".into()))
                }
                None => {}
            }
        }
        let mut weight_offsets = Vec::with_capacity(morph_slots.len());
        let mut total = 0u32;
        for slot in &morph_slots {
            if slot.offset != total {
                return Err(ModelError::Instance {
                    instance: 0,
                    reason: format!("morph slots are not contiguous at offset {}", slot.offset),
                });
            }
            weight_offsets.push(slot.offset);
            total += slot.count;
        }
        if rest_weights.len() != total as usize {
            return Err(ModelError::Instance {
                instance: 0,
                reason: format!(
                    "{} rest weights for {total} slot weights",
                    rest_weights.len()
                ),
            });
        }
        let widths: Vec<usize> = morph_slots.iter().map(|s| s.count as usize).collect();
        for clip in &clips {
            clip.check_targets(joints, &widths)?;
        }
        let streams = meshes
            .iter()
            .map(|m| {
                m.primitives
                    .iter()
                    .map(|p| p.influences.as_ref().map(SkinningStreams::new))
                    .collect()
            })
            .collect();
        Ok(Model {
            streams,
            skeleton,
            skins,
            meshes,
            instances,
            morph_slots,
            clips,
            rest_weights,
            weight_offsets,
        })
    }

    /// Default morph weights (node override, else mesh default, else 0), laid out by slot.
    #[must_use]
    pub fn rest_weights(&self) -> &[f32] {
        &self.rest_weights
    }

    /// Offset of each morph slot in the flat weight array.
    #[must_use]
    pub fn weight_offsets(&self) -> &[u32] {
        &self.weight_offsets
    }

    /// Rest local pose.
    #[must_use]
    pub fn rest_local(&self) -> &[Transform] {
        self.skeleton.rest_pose()
    }

    /// Buffers sized for this model, holding the rest pose.
    #[must_use]
    pub fn pose_buffers(&self) -> PoseBuffers {
        let n = self.skeleton.joint_count();
        let mut buffers = PoseBuffers {
            local: self.rest_local().to_vec(),
            model: vec![Mat4::IDENTITY; n],
            weights: self.rest_weights.clone(),
            palettes: self
                .skins
                .iter()
                .map(|s| vec![Mat4::IDENTITY; s.joints.len()])
                .collect(),
        };
        self.finish_pose(&mut buffers)
            .expect("buffers sized for this model");
        buffers
    }

    /// Clip index by name, or by decimal index.
    #[must_use]
    pub fn find_clip(&self, name_or_index: &str) -> Option<usize> {
        self.clips
            .iter()
            .position(|c| c.name == name_or_index)
            .or_else(|| {
                name_or_index
                    .parse::<usize>()
                    .ok()
                    .filter(|&i| i < self.clips.len())
            })
    }

    /// Samples clip `clip` at clip-local `time` (seconds) over the rest pose, then computes
    /// model matrices and palettes. `context` must have been made for that clip.
    pub fn evaluate_clip(
        &self,
        clip: usize,
        context: &mut SamplingContext,
        time: f32,
        buffers: &mut PoseBuffers,
    ) -> Result<(), JobError> {
        let clip = self.clips.get(clip).ok_or_else(|| JobError::Invalid {
            what: "clip",
            reason: format!("index {clip} out of range ({} clips)", self.clips.len()),
        })?;
        self.reset_to_rest(buffers)?;
        SamplingJob {
            clip,
            context,
            time,
            local: &mut buffers.local,
            weights: &mut buffers.weights,
            weight_offsets: &self.weight_offsets,
        }
        .run()?;
        self.finish_pose(buffers)
    }

    /// Copies the rest pose and rest weights into the buffers.
    pub fn reset_to_rest(&self, buffers: &mut PoseBuffers) -> Result<(), JobError> {
        crate::local_to_model::check_len(
            "pose local",
            self.rest_local().len(),
            buffers.local.len(),
        )?;
        crate::local_to_model::check_len(
            "pose weights",
            self.rest_weights.len(),
            buffers.weights.len(),
        )?;
        buffers.local[..self.rest_local().len()].copy_from_slice(self.rest_local());
        buffers.weights[..self.rest_weights.len()].copy_from_slice(&self.rest_weights);
        Ok(())
    }

    /// From `buffers.local`: model matrices, then every skin's palette.
    pub fn finish_pose(&self, buffers: &mut PoseBuffers) -> Result<(), JobError> {
        LocalToModelJob {
            skeleton: &self.skeleton,
            local: &buffers.local,
            root: Mat4::IDENTITY,
            output: &mut buffers.model,
        }
        .run()?;
        self.finish_palettes(buffers)
    }

    /// From `buffers.model` (already up to date, e.g. after IK kept it so): every skin's
    /// palette.
    pub fn finish_palettes(&self, buffers: &mut PoseBuffers) -> Result<(), JobError> {
        crate::local_to_model::check_len(
            "pose palettes",
            self.skins.len(),
            buffers.palettes.len(),
        )?;
        for (skin, palette) in self.skins.iter().zip(buffers.palettes.iter_mut()) {
            skin.skinning_matrices(&buffers.model, palette)?;
        }
        Ok(())
    }

    /// Deforms one primitive of one instance: morph targets, then skinning (or the node's
    /// model matrix for unskinned meshes). Positions and normals come out in model space.
    pub fn deform_primitive(
        &self,
        instance: usize,
        primitive: usize,
        buffers: &PoseBuffers,
        scratch: &mut DeformScratch,
        out_positions: &mut Vec<Vec3>,
        mut out_normals: Option<&mut Vec<Vec3>>,
    ) -> Result<(), JobError> {
        let invalid = |reason: String| JobError::Invalid {
            what: "deform primitive",
            reason,
        };
        let inst = self
            .instances
            .get(instance)
            .ok_or_else(|| invalid(format!("instance {instance} out of range")))?;
        let mesh = &self.meshes[inst.mesh];
        let prim = mesh
            .primitives
            .get(primitive)
            .ok_or_else(|| invalid(format!("primitive {primitive} out of range")))?;
        let n = prim.positions.len();
        let weights: &[f32] = match inst.morph_slot {
            Some(slot) => {
                let s = &self.morph_slots[slot];
                let range = s.offset as usize..(s.offset + s.count) as usize;
                buffers
                    .weights
                    .get(range)
                    .ok_or_else(|| invalid("weights buffer too small".into()))?
            }
            None => &[],
        };
        let (positions, normals): (&[Vec3], Option<&[Vec3]>) = if prim.morph_targets.is_empty() {
            (&prim.positions, prim.normals.as_deref())
        } else {
            scratch.morphed_positions.resize(n, Vec3::ZERO);
            let want_normals = prim.normals.is_some();
            scratch
                .morphed_normals
                .resize(if want_normals { n } else { 0 }, Vec3::ZERO);
            apply_morph_targets(
                &prim.positions,
                prim.normals.as_deref(),
                &prim.morph_targets,
                weights,
                &mut scratch.morphed_positions,
                want_normals.then_some(scratch.morphed_normals.as_mut_slice()),
            )?;
            (
                &scratch.morphed_positions,
                want_normals.then_some(scratch.morphed_normals.as_slice()),
            )
        };
        out_positions.resize(n, Vec3::ZERO);
        if let Some(out) = out_normals.as_deref_mut() {
            out.resize(if normals.is_some() { n } else { 0 }, Vec3::ZERO);
        }
        let streams = self
            .streams
            .get(inst.mesh)
            .and_then(|m| m.get(primitive))
            .and_then(Option::as_ref);
        match (inst.skin, streams) {
            (Some(skin), Some(streams)) => streams.skin(
                &buffers.palettes[skin],
                positions,
                normals,
                out_positions,
                out_normals.map(|v| v.as_mut_slice()),
            ),
            _ => {
                let m = buffers.model[inst.joint as usize];
                for (o, &p) in out_positions.iter_mut().zip(positions) {
                    *o = m.transform_point3(p);
                }
                if let (Some(out), Some(normals)) = (out_normals, normals) {
                    for (o, &nrm) in out.iter_mut().zip(normals) {
                        *o = crate::skin::transform_normal(&m, nrm);
                    }
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_send_sync<T: Send + Sync>() {}

    #[test]
    fn runtime_types_are_send_and_sync() {
        assert_send_sync::<Model>();
        assert_send_sync::<PoseBuffers>();
        assert_send_sync::<SamplingContext>();
    }
}
