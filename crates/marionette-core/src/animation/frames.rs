//! Frames, samples and normalized time.
//!
//! A clip of `N` frames at `f` Hz lasts `N / f` seconds. Sampled at every frame boundary it
//! has `N + 1` samples; a *looping* clip's last sample repeats its first, so it stores `N`
//! (the redundant last sample is dropped). Normalized time (`ratio`, phase) `u ∈ [0, 1]`
//! maps to `u × duration` seconds.

/// The frame grid of a clip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameTiming {
    /// Frames per second, Hz (> 0).
    pub frame_rate_hz: f32,
    /// Clip length in seconds (>= 0).
    pub duration_secs: f32,
    /// Whether the clip loops (its end pose equals its start pose).
    pub looping: bool,
}

impl FrameTiming {
    /// Number of whole frame intervals, `round(duration × rate)`.
    #[must_use]
    pub fn frame_count(&self) -> u32 {
        (self.duration_secs * self.frame_rate_hz).round().max(0.0) as u32
    }

    /// Number of stored samples: `frames + 1`, or `frames` for a looping clip.
    #[must_use]
    pub fn sample_count(&self) -> u32 {
        let frames = self.frame_count();
        if self.looping {
            frames.max(1)
        } else {
            frames + 1
        }
    }

    /// Seconds → fractional frame number.
    #[must_use]
    pub fn seconds_to_frame(&self, secs: f32) -> f32 {
        secs * self.frame_rate_hz
    }

    /// Frame number (fractional allowed) → seconds.
    #[must_use]
    pub fn frame_to_seconds(&self, frame: f32) -> f32 {
        frame / self.frame_rate_hz
    }

    /// Seconds → normalized time `u = t / duration` (0 for an empty clip).
    #[must_use]
    pub fn seconds_to_ratio(&self, secs: f32) -> f32 {
        if self.duration_secs > 0.0 {
            secs / self.duration_secs
        } else {
            0.0
        }
    }

    /// Normalized time → seconds.
    #[must_use]
    pub fn ratio_to_seconds(&self, ratio: f32) -> f32 {
        ratio * self.duration_secs
    }
}

/// Infers a frame rate from key times: the rate whose frame grid holds every key (to 1% of a
/// frame), the grid step being the smallest key interval. `None` for irregular keys.
pub fn detect_frame_rate<'a>(tracks: impl Iterator<Item = &'a [f32]> + Clone) -> Option<f32> {
    let mut step = f32::INFINITY;
    for times in tracks.clone() {
        for pair in times.windows(2) {
            let d = pair[1] - pair[0];
            if d > 1e-6 {
                step = step.min(d);
            }
        }
    }
    if !step.is_finite() {
        return None;
    }
    // Snap to a nearby common rate (24, 30, 60 … keys stored as f32 drift slightly).
    let mut rate = 1.0 / step;
    if (rate - rate.round()).abs() < 0.01 * rate.max(1.0) {
        rate = rate.round();
    }
    let on_grid = tracks.flat_map(|t| t.iter()).all(|&t| {
        let f = t * rate;
        (f - f.round()).abs() < 0.01
    });
    on_grid.then_some(rate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_vs_frames() {
        let clip = FrameTiming {
            frame_rate_hz: 30.0,
            duration_secs: 1.0,
            looping: false,
        };
        assert_eq!(clip.frame_count(), 30);
        assert_eq!(clip.sample_count(), 31);
        let looping = FrameTiming {
            looping: true,
            ..clip
        };
        assert_eq!(looping.sample_count(), 30);
        assert_eq!(clip.seconds_to_frame(0.5), 15.0);
        assert_eq!(clip.frame_to_seconds(15.0), 0.5);
        assert_eq!(clip.seconds_to_ratio(0.25), 0.25);
        assert_eq!(clip.ratio_to_seconds(0.5), 0.5);
    }

    #[test]
    fn detects_regular_grids_only() {
        let regular: Vec<f32> = (0..25).map(|i| i as f32 / 24.0).collect();
        assert_eq!(
            detect_frame_rate([regular.as_slice()].into_iter()),
            Some(24.0)
        );
        let irregular = [0.0, 0.1, 0.25, 0.27];
        assert_eq!(detect_frame_rate([irregular.as_slice()].into_iter()), None);
    }
}
