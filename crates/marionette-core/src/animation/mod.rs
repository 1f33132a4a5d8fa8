//! Animation data and the jobs over it: skeletons, transforms, clips and their sampling,
//! frames, blending, local-to-model (the scalar reference path; the SIMD path is
//! [`crate::soa`]).

pub mod blend;
pub mod clip;
pub mod frames;
pub mod hash;
pub mod job;
pub mod local_to_model;
pub mod sampling;
pub mod skeleton;
pub mod transform;
