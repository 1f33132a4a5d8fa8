//! Vertex animation (point caches): every vertex position stored at every frame.
//!
//! A [`VertexCache`] holds `frames × vertices` positions in one flat `Vec<Vec3>` (frame
//! major: frame `f`'s vertices are `positions[f·V .. (f+1)·V]`) and the time of each frame,
//! seconds, strictly increasing. Clip-local time runs from 0 at the first frame to
//! `duration = t_last − t_first`; the importers (MDD, PC2) keep a first time other than 0
//! in [`VertexCache::first_time_secs`].
//!
//! Sampling is linear between the two frames around the time (clamped at the ends), so at
//! a frame time it returns that frame's positions **exactly** (`a + 0·(b − a)` is `a`
//! bit for bit; the last frame is returned as stored). Looping, rates, reverse play and
//! events come from [`crate::Playback`] and [`crate::EventTrack`], exactly as for skeletal
//! clips: [`VertexCache::sample`] maps the global time through a playback first.

use crate::mesh::Primitive;
use crate::playback::{Playback, PlaybackError};
use glam::Vec3;

/// Why a point cache or a query was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VertexCacheError {
    #[error("a point cache needs at least one frame and one vertex (got {frames} frames, {vertices} vertices)")]
    /// No frames or no vertices.
    Empty {
        /// Frames given.
        frames: usize,
        /// Vertices per frame given.
        vertices: usize,
    },
    #[error("{positions} positions are not {frames} frames x {vertices} vertices")]
    /// The position count is not `frames × vertices`.
    Shape {
        /// Positions given.
        positions: usize,
        /// Frames given.
        frames: usize,
        /// Vertices per frame given.
        vertices: usize,
    },
    #[error("frame {frame}: time {time_secs} s is not finite")]
    /// A frame time is NaN or infinite.
    TimeNotFinite {
        /// Frame index.
        frame: usize,
        /// The time given, seconds.
        time_secs: f32,
    },
    #[error(
        "frame {frame}: time {time_secs} s is not after the previous frame's {previous_secs} s"
    )]
    /// A frame time is not strictly after the previous one.
    TimesNotIncreasing {
        /// Frame index.
        frame: usize,
        /// The frame's time, seconds.
        time_secs: f32,
        /// The previous frame's time, seconds.
        previous_secs: f32,
    },
    #[error("frame {frame} vertex {vertex}: position is not finite")]
    /// A position is NaN or infinite.
    PositionNotFinite {
        /// Frame index.
        frame: usize,
        /// Vertex index.
        vertex: usize,
    },
    #[error("frame rate {0} Hz must be finite and > 0")]
    /// [`VertexCache::uniform`]: the frame rate is not finite or not > 0; holds it, Hz.
    BadFrameRate(f32),
    #[error("the point cache has {cache} vertices but the mesh has {mesh}")]
    /// [`VertexCache::check_primitive`]: the cache and the primitive have different vertex counts.
    VertexCountMismatch {
        /// Vertices in the cache.
        cache: usize,
        /// Vertices in the primitive.
        mesh: usize,
    },
    #[error("output holds {got} positions, the point cache needs {needed}")]
    /// The output slice is not exactly [`VertexCache::vertex_count`] long.
    OutputSize {
        /// Positions required.
        needed: usize,
        /// Positions the slice holds.
        got: usize,
    },
    #[error("local time {0} s is not finite")]
    /// The clip-local sample time is NaN or infinite; holds it, seconds.
    LocalTimeNotFinite(f64),
    #[error(transparent)]
    /// The playback mapping the global time was rejected.
    Playback(#[from] PlaybackError),
}

/// A validated point cache. Immutable, `Send + Sync`.
#[derive(Clone, Debug, PartialEq)]
pub struct VertexCache {
    vertex_count: usize,
    /// Frame times relative to the first frame, seconds (`times[0] = 0`).
    times_secs: Vec<f32>,
    first_time_secs: f32,
    /// `Some(dt)` when the frames are evenly spaced (to 1e-5 relative): O(1) lookup.
    uniform_step_secs: Option<f32>,
    positions: Vec<Vec3>,
}

impl VertexCache {
    /// A cache of `vertex_count` vertices whose frame `f` is at `times_secs[f]` (seconds,
    /// finite, strictly increasing) with positions `positions[f·V..(f+1)·V]` (finite).
    pub fn new(
        vertex_count: usize,
        times_secs: Vec<f32>,
        positions: Vec<Vec3>,
    ) -> Result<Self, VertexCacheError> {
        let frames = times_secs.len();
        if frames == 0 || vertex_count == 0 {
            return Err(VertexCacheError::Empty {
                frames,
                vertices: vertex_count,
            });
        }
        if frames.checked_mul(vertex_count) != Some(positions.len()) {
            return Err(VertexCacheError::Shape {
                positions: positions.len(),
                frames,
                vertices: vertex_count,
            });
        }
        for (frame, &t) in times_secs.iter().enumerate() {
            if !t.is_finite() {
                return Err(VertexCacheError::TimeNotFinite {
                    frame,
                    time_secs: t,
                });
            }
            if frame > 0 && t <= times_secs[frame - 1] {
                return Err(VertexCacheError::TimesNotIncreasing {
                    frame,
                    time_secs: t,
                    previous_secs: times_secs[frame - 1],
                });
            }
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(VertexCacheError::PositionNotFinite {
                frame: i / vertex_count,
                vertex: i % vertex_count,
            });
        }
        let first = times_secs[0];
        let rel: Vec<f32> = times_secs.iter().map(|&t| t - first).collect();
        let uniform_step_secs = if frames >= 2 {
            let dt = rel[frames - 1] / (frames - 1) as f32;
            let even = rel
                .iter()
                .enumerate()
                .all(|(i, &t)| (t - dt * i as f32).abs() <= 1e-5 * dt.max(1e-6) * frames as f32);
            even.then_some(dt)
        } else {
            None
        };
        Ok(VertexCache {
            vertex_count,
            times_secs: rel,
            first_time_secs: first,
            uniform_step_secs,
            positions,
        })
    }

    /// Evenly spaced frames: frame `f` at `start_secs + f / frame_rate_hz`.
    pub fn uniform(
        vertex_count: usize,
        start_secs: f32,
        frame_rate_hz: f32,
        positions: Vec<Vec3>,
    ) -> Result<Self, VertexCacheError> {
        if !(frame_rate_hz.is_finite() && frame_rate_hz > 0.0) {
            return Err(VertexCacheError::BadFrameRate(frame_rate_hz));
        }
        let frames = positions.len().checked_div(vertex_count).unwrap_or(0);
        let times = (0..frames)
            .map(|f| start_secs + f as f32 / frame_rate_hz)
            .collect();
        Self::new(vertex_count, times, positions)
    }

    /// Vertices per frame.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// Number of frames.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.times_secs.len()
    }

    /// Frame times relative to the first frame, seconds.
    #[must_use]
    pub fn frame_times_secs(&self) -> &[f32] {
        &self.times_secs
    }

    /// Absolute time of the first frame as the file gave it, seconds.
    #[must_use]
    pub fn first_time_secs(&self) -> f32 {
        self.first_time_secs
    }

    /// Clip length, seconds (last frame time − first).
    #[must_use]
    pub fn duration_secs(&self) -> f32 {
        *self.times_secs.last().unwrap_or(&0.0)
    }

    /// The frame spacing when the frames are evenly spaced, seconds.
    #[must_use]
    pub fn uniform_step_secs(&self) -> Option<f32> {
        self.uniform_step_secs
    }

    /// All positions, frame major.
    #[must_use]
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// The positions of frame `f`.
    #[must_use]
    pub fn frame(&self, f: usize) -> Option<&[Vec3]> {
        let v = self.vertex_count;
        self.positions.get(f * v..(f + 1) * v)
    }

    /// Storage of the positions, bytes (`frames × vertices × 12`).
    #[must_use]
    pub fn position_bytes(&self) -> usize {
        self.positions.len() * std::mem::size_of::<Vec3>()
    }

    /// The frame interval holding clip-local `t` (seconds, clamped to the clip) as
    /// `(frame, next frame, weight of next)`.
    #[must_use]
    pub fn interval(&self, t: f32) -> (usize, usize, f32) {
        let n = self.times_secs.len();
        if n == 1 || t <= 0.0 || t.is_nan() {
            return (0, 0, 0.0);
        }
        if t >= self.times_secs[n - 1] {
            return (n - 1, n - 1, 0.0);
        }
        let mut i = match self.uniform_step_secs {
            Some(dt) => ((t / dt) as usize).min(n - 2),
            None => self
                .times_secs
                .partition_point(|&x| x <= t)
                .saturating_sub(1),
        };
        // The O(1) guess may be one off by rounding: settle it against the stored times.
        while i > 0 && self.times_secs[i] > t {
            i -= 1;
        }
        while i + 2 < n && self.times_secs[i + 1] <= t {
            i += 1;
        }
        let (t0, t1) = (self.times_secs[i], self.times_secs[i + 1]);
        let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        (i, i + 1, w)
    }

    /// Positions at clip-local `local_secs` (clamped to `[0, duration]`) into `out`
    /// (exactly [`Self::vertex_count`] long). Allocates nothing.
    pub fn sample_local(&self, local_secs: f64, out: &mut [Vec3]) -> Result<(), VertexCacheError> {
        if out.len() != self.vertex_count {
            return Err(VertexCacheError::OutputSize {
                needed: self.vertex_count,
                got: out.len(),
            });
        }
        if !local_secs.is_finite() {
            return Err(VertexCacheError::LocalTimeNotFinite(local_secs));
        }
        let (a, b, w) = self.interval(local_secs as f32);
        let v = self.vertex_count;
        let pa = &self.positions[a * v..(a + 1) * v];
        if w == 0.0 {
            out.copy_from_slice(pa);
            return Ok(());
        }
        let pb = &self.positions[b * v..(b + 1) * v];
        for ((o, &p), &q) in out.iter_mut().zip(pa).zip(pb) {
            *o = p + (q - p) * w;
        }
        Ok(())
    }

    /// A playback of this cache (see [`Playback::new`]).
    pub fn playback(
        &self,
        start_secs: f64,
        rate: f64,
        loop_mode: crate::LoopMode,
        loop_count: Option<u32>,
    ) -> Result<Playback, VertexCacheError> {
        Ok(Playback::new(
            f64::from(self.duration_secs()),
            start_secs,
            rate,
            loop_mode,
            loop_count,
        )?)
    }

    /// Positions at global `global_secs` under `playback` into `out`.
    pub fn sample(
        &self,
        playback: &Playback,
        global_secs: f64,
        out: &mut [Vec3],
    ) -> Result<(), VertexCacheError> {
        self.sample_local(playback.local_secs(global_secs)?, out)
    }

    /// Checks that the cache can drive `primitive` (same vertex count).
    pub fn check_primitive(&self, primitive: &Primitive) -> Result<(), VertexCacheError> {
        if primitive.positions.len() != self.vertex_count {
            return Err(VertexCacheError::VertexCountMismatch {
                cache: self.vertex_count,
                mesh: primitive.positions.len(),
            });
        }
        Ok(())
    }

    /// Writes the cache's positions at clip-local `local_secs` into `primitive`'s
    /// positions (the mesh keeps its topology, normals and attributes).
    pub fn apply_to_primitive(
        &self,
        primitive: &mut Primitive,
        local_secs: f64,
    ) -> Result<(), VertexCacheError> {
        self.check_primitive(primitive)?;
        self.sample_local(local_secs, &mut primitive.positions)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LoopMode;

    fn cache() -> VertexCache {
        // 2 vertices, 3 frames at 0, 0.5, 1.5 s.
        let p = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(1.0, 4.0, 0.0),
        ];
        VertexCache::new(2, vec![0.0, 0.5, 1.5], p).unwrap()
    }

    #[test]
    fn frames_exact_and_linear_between() {
        let c = cache();
        assert_eq!(c.frame_count(), 3);
        assert_eq!(c.duration_secs(), 1.5);
        assert_eq!(c.uniform_step_secs(), None);
        let mut out = [Vec3::ZERO; 2];
        for f in 0..3 {
            c.sample_local(f64::from(c.frame_times_secs()[f]), &mut out)
                .unwrap();
            assert_eq!(&out, c.frame(f).unwrap());
        }
        c.sample_local(0.25, &mut out).unwrap();
        assert_eq!(out, [Vec3::new(0.5, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0)]);
        c.sample_local(1.0, &mut out).unwrap();
        assert_eq!(out[0], Vec3::new(2.0, 0.0, 0.0));
        c.sample_local(9.0, &mut out).unwrap();
        assert_eq!(&out, c.frame(2).unwrap());
        c.sample_local(-9.0, &mut out).unwrap();
        assert_eq!(&out, c.frame(0).unwrap());
    }

    #[test]
    fn loops_through_playback() {
        let c = cache();
        let pb = c.playback(0.0, 1.0, LoopMode::Repeat, None).unwrap();
        let mut out = [Vec3::ZERO; 2];
        c.sample(&pb, 1.5 + 0.25, &mut out).unwrap();
        assert_eq!(out[0], Vec3::new(0.5, 0.0, 0.0));
        let rev = c.playback(0.0, -1.0, LoopMode::Repeat, None).unwrap();
        c.sample(&rev, 0.5, &mut out).unwrap();
        assert_eq!(out[0], Vec3::new(2.0, 0.0, 0.0));
    }

    #[test]
    fn uniform_caches_use_the_fast_lookup() {
        let n = 100;
        let p: Vec<Vec3> = (0..n).map(|i| Vec3::splat(i as f32)).collect();
        let c = VertexCache::uniform(1, 0.0, 24.0, p).unwrap();
        assert!(c.uniform_step_secs().is_some());
        let mut out = [Vec3::ZERO];
        for i in 0..n {
            let t = c.frame_times_secs()[i];
            c.sample_local(f64::from(t), &mut out).unwrap();
            assert_eq!(out[0].x, i as f32, "frame {i} exactly");
            if i + 1 < n {
                let mid = (t + c.frame_times_secs()[i + 1]) * 0.5;
                c.sample_local(f64::from(mid), &mut out).unwrap();
                assert!((out[0].x - (i as f32 + 0.5)).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        use VertexCacheError as E;
        assert!(matches!(
            VertexCache::new(0, vec![0.0], vec![]),
            Err(E::Empty { .. })
        ));
        assert!(matches!(
            VertexCache::new(2, vec![0.0], vec![Vec3::ZERO]),
            Err(E::Shape { .. })
        ));
        assert!(matches!(
            VertexCache::new(1, vec![0.0, 0.0], vec![Vec3::ZERO; 2]),
            Err(E::TimesNotIncreasing { frame: 1, .. })
        ));
        assert!(matches!(
            VertexCache::new(1, vec![0.0, f32::NAN], vec![Vec3::ZERO; 2]),
            Err(E::TimeNotFinite { frame: 1, .. })
        ));
        assert!(matches!(
            VertexCache::new(
                2,
                vec![0.0, 1.0],
                vec![Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::NAN]
            ),
            Err(E::PositionNotFinite {
                frame: 1,
                vertex: 1
            })
        ));
        let c = cache();
        let mut out = [Vec3::ZERO; 3];
        assert!(matches!(
            c.sample_local(0.0, &mut out),
            Err(E::OutputSize { needed: 2, got: 3 })
        ));
        let mut prim = Primitive {
            positions: vec![Vec3::ZERO; 3],
            ..Default::default()
        };
        let e = c.apply_to_primitive(&mut prim, 0.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the point cache has 2 vertices but the mesh has 3"
        );
        prim.positions.truncate(2);
        c.apply_to_primitive(&mut prim, 0.25).unwrap();
        assert_eq!(prim.positions[1], Vec3::new(1.0, 1.0, 0.0));
    }
}
