//! Mesh primitives: vertices, skin influences and morph targets, as runtime data.

use glam::Vec3;

/// Joint influences of a skinned primitive: `per_vertex` (joint, weight) pairs per vertex.
///
/// Joint numbers index the skin's joint list. Built by [`Influences::new`], which
/// renormalizes weights to sum to 1, gives an all-zero vertex to its first joint, and sorts
/// each vertex's influences by decreasing weight, so zero weights come last and the skinning
/// kernel stops at the first one.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Influences {
    /// Influences per vertex (e.g. 4 for one glTF `JOINTS_0`/`WEIGHTS_0` set).
    pub per_vertex: usize,
    /// `per_vertex` skin joint numbers per vertex, sorted by decreasing weight.
    pub joints: Vec<u16>,
    /// `per_vertex` weights per vertex, summing to 1, in decreasing order.
    pub weights: Vec<f32>,
    /// How many vertices had weights that did not sum to 1 (±1e-3) and were renormalized.
    pub renormalized_vertices: usize,
    /// How many vertices had all-zero weights and now follow their first joint.
    pub zero_weight_vertices: usize,
    /// Largest joint number with a non-zero weight (`None` without vertices): a palette
    /// must be longer than this.
    pub max_weighted_joint: Option<u16>,
}

/// Why influences were rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InfluenceError {
    #[error("vertex {vertex}: joint index {joint} is past the skin's {joint_count} joints")]
    /// A joint number is not below the skin's joint count.
    JointOutOfRange {
        /// Vertex index.
        vertex: usize,
        /// The joint number given.
        joint: u16,
        /// Joints in the skin.
        joint_count: usize,
    },
    #[error("vertex {vertex}: weight {weight} is not a finite non-negative number")]
    /// A weight is negative, NaN or infinite.
    BadWeight {
        /// Vertex index.
        vertex: usize,
        /// The weight given.
        weight: f32,
    },
    #[error(
        "{joints} joint indices and {weights} weights do not make whole vertices of {per_vertex}"
    )]
    /// `per_vertex` is 0, the joint and weight arrays differ in length, or they do not make whole vertices.
    Shape {
        /// Joint numbers given.
        joints: usize,
        /// Weights given.
        weights: usize,
        /// Influences per vertex.
        per_vertex: usize,
    },
}

impl Influences {
    /// Validates against the skin's joint count and renormalizes the weights.
    pub fn new(
        per_vertex: usize,
        mut joints: Vec<u16>,
        mut weights: Vec<f32>,
        joint_count: usize,
    ) -> Result<Self, InfluenceError> {
        if per_vertex == 0
            || joints.len() != weights.len()
            || !joints.len().is_multiple_of(per_vertex)
        {
            return Err(InfluenceError::Shape {
                joints: joints.len(),
                weights: weights.len(),
                per_vertex,
            });
        }
        let mut renormalized = 0;
        let mut zero = 0;
        for (v, (js, ws)) in joints
            .chunks_exact_mut(per_vertex)
            .zip(weights.chunks_exact_mut(per_vertex))
            .enumerate()
        {
            let mut sum = 0.0f32;
            for (&j, &w) in js.iter().zip(ws.iter()) {
                if !(w.is_finite() && w >= 0.0) {
                    return Err(InfluenceError::BadWeight {
                        vertex: v,
                        weight: w,
                    });
                }
                // Only influences that count must name a real joint (exporters pad with 0).
                if w > 0.0 && j as usize >= joint_count {
                    return Err(InfluenceError::JointOutOfRange {
                        vertex: v,
                        joint: j,
                        joint_count,
                    });
                }
                sum += w;
            }
            if sum == 0.0 {
                zero += 1;
                if js[0] as usize >= joint_count {
                    return Err(InfluenceError::JointOutOfRange {
                        vertex: v,
                        joint: js[0],
                        joint_count,
                    });
                }
                ws.fill(0.0);
                ws[0] = 1.0;
            } else if (sum - 1.0).abs() > 1e-7 {
                if (sum - 1.0).abs() > 1e-3 {
                    renormalized += 1;
                }
                let inv = 1.0 / sum;
                ws.iter_mut().for_each(|w| *w *= inv);
            }
            // Insertion sort by decreasing weight (stable: equal weights keep file order).
            for i in 1..per_vertex {
                let mut k = i;
                while k > 0 && ws[k] > ws[k - 1] {
                    ws.swap(k, k - 1);
                    js.swap(k, k - 1);
                    k -= 1;
                }
            }
        }
        let max_weighted_joint = joints
            .iter()
            .zip(&weights)
            .filter(|(_, &w)| w > 0.0)
            .map(|(&j, _)| j)
            .max();
        Ok(Influences {
            max_weighted_joint,
            per_vertex,
            joints,
            weights,
            renormalized_vertices: renormalized,
            zero_weight_vertices: zero,
        })
    }

    /// Number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.joints.len() / self.per_vertex
    }
}

/// One morph target: per-vertex deltas (either may be absent, meaning zero).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MorphTarget {
    /// Per-vertex position offsets, bind space (`None`: all zero).
    pub position_deltas: Option<Vec<Vec3>>,
    /// Per-vertex normal offsets (`None`: all zero).
    pub normal_deltas: Option<Vec<Vec3>>,
}

/// A drawable piece of a mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Primitive {
    /// Bind-space (mesh-space) positions.
    pub positions: Vec<Vec3>,
    /// Bind-space normals, one per vertex (`None` when the source had none).
    pub normals: Option<Vec<Vec3>>,
    /// Triangle (or line/point) indices; `None` means sequential.
    pub indices: Option<Vec<u32>>,
    /// glTF primitive mode (4 = triangles).
    pub mode: u32,
    /// Skin joint influences (`None` for a rigid primitive).
    pub influences: Option<Influences>,
    /// Morph targets, one per entry of the mesh's weight vector.
    pub morph_targets: Vec<MorphTarget>,
}

/// A mesh: primitives that share a morph-weight vector.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// The mesh's name (may be empty).
    pub name: String,
    /// The drawable primitives, drawn with the same morph weights.
    pub primitives: Vec<Primitive>,
    /// Default morph weights (one per target; empty without targets).
    pub default_weights: Vec<f32>,
}

impl Mesh {
    /// Morph target count (the same for every primitive).
    #[must_use]
    pub fn morph_target_count(&self) -> usize {
        self.primitives.first().map_or(0, |p| p.morph_targets.len())
    }
}
