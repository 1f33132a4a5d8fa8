//! Sprite (cel) animation: sprite sheets, frame tags, camera-facing quads and view-angle
//! frames.
//!
//! A [`SpriteSheet`] is an atlas image (size in **pixels**) cut into [`SpriteFrame`]s, each
//! shown for its own duration (**seconds**), plus named [`FrameTag`]s (ranges of frames
//! with a play direction, as Aseprite exports them). A [`SpriteClip`] is one tag (or the
//! whole sheet) unrolled into the sequence of frames it shows; it plays on the same global
//! timeline as skeletal clips through [`crate::Playback`] (rate, negative rates, loop modes)
//! and reports frame changes through [`crate::EventTrack`].
//!
//! ## Mapping time to a frame
//! The clip's sequence `s₀, s₁, …` has start times `c₀ = 0, cᵢ₊₁ = cᵢ + durᵢ` and duration
//! `D = Σ durᵢ`. Local time `t ∈ [0, D]` shows step `i` with `cᵢ <= t < cᵢ₊₁`; `t = D` (the
//! end of a `Once` playback, or the start of a reversed pass) shows the last step. So each
//! frame is on screen for exactly its duration, and a repeating clip shows its first frame
//! exactly at every multiple of `D` (the [`crate::playback`] boundary rule).
//!
//! ## Directions
//! `Forward` plays `from..=to`, `Reverse` plays `to..=from`, `PingPong` plays `from → to →
//! from` **without repeating the end frames** (4 frames `a b c d` play `a b c d c b`, then
//! loop), as Aseprite does; `PingPongReverse` is the same starting at `to`. A one-frame tag
//! is that frame in every direction; a two-frame ping-pong is `a b`.
//!
//! ## Camera-facing quads and view angles
//! [`spherical_billboard`] turns a quad fully toward the camera; [`cylindrical_billboard`]
//! turns it only about an axis (trees, characters standing on the ground). [`view_sector`]
//! picks which of N pre-rendered directions to show (Doom's monsters used 8): see its docs
//! for the angle convention and which sector a boundary belongs to.

use crate::events::{ClipEvent, EventError, EventTrack};
use crate::playback::{Playback, PlaybackError};
use glam::{Vec2, Vec3};

/// A pixel rectangle: top-left corner `(x, y)`, size `w × h`, pixels (y down, image space).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Rect {
    /// Left edge, pixels.
    pub x: u32,
    /// Top edge, pixels (y down).
    pub y: u32,
    /// Width, pixels.
    pub w: u32,
    /// Height, pixels.
    pub h: u32,
}

impl Rect {
    /// A rectangle at `(x, y)` of size `w × h` pixels.
    #[must_use]
    pub const fn new(x: u32, y: u32, w: u32, h: u32) -> Self {
        Rect { x, y, w, h }
    }

    /// `[x, y, w, h]`.
    #[must_use]
    pub fn to_array(self) -> [u32; 4] {
        [self.x, self.y, self.w, self.h]
    }

    /// True when the rectangle lies inside an image of `size` (w, h) pixels.
    #[must_use]
    pub fn fits_in(self, size: (u32, u32)) -> bool {
        u64::from(self.x) + u64::from(self.w) <= u64::from(size.0)
            && u64::from(self.y) + u64::from(self.h) <= u64::from(size.1)
    }
}

/// Play order of a frame tag.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Direction {
    /// `from, from+1, …, to`.
    #[default]
    Forward,
    /// `to, to−1, …, from`.
    Reverse,
    /// `from … to … from+1`, end frames not repeated.
    PingPong,
    /// `to … from … to−1`, end frames not repeated (Aseprite 1.3 `pingpong_reverse`).
    PingPongReverse,
}

impl Direction {
    /// Aseprite's spelling: `forward`, `reverse`, `pingpong`, `pingpong_reverse`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Forward => "forward",
            Direction::Reverse => "reverse",
            Direction::PingPong => "pingpong",
            Direction::PingPongReverse => "pingpong_reverse",
        }
    }

    /// Parses Aseprite's spelling; `None` for anything else.
    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "forward" => Some(Direction::Forward),
            "reverse" => Some(Direction::Reverse),
            "pingpong" => Some(Direction::PingPong),
            "pingpong_reverse" => Some(Direction::PingPongReverse),
            _ => None,
        }
    }
}

/// One cel of a sheet.
#[derive(Clone, Debug, PartialEq)]
pub struct SpriteFrame {
    /// The frame's name (Aseprite: its key or `filename`).
    pub name: String,
    /// Where the (possibly trimmed) pixels lie in the atlas, pixels.
    pub rect: Rect,
    /// Where those pixels belong inside the untrimmed frame (`spriteSourceSize`), pixels.
    /// Equal to `(0, 0, source_size)` for an untrimmed frame.
    pub source_rect: Rect,
    /// Size of the untrimmed frame (`sourceSize`), pixels.
    pub source_size: (u32, u32),
    /// How long the frame is shown, seconds (> 0).
    pub duration_secs: f64,
}

impl SpriteFrame {
    /// An untrimmed frame.
    #[must_use]
    pub fn untrimmed(name: impl Into<String>, rect: Rect, duration_secs: f64) -> Self {
        SpriteFrame {
            name: name.into(),
            rect,
            source_rect: Rect::new(0, 0, rect.w, rect.h),
            source_size: (rect.w, rect.h),
            duration_secs,
        }
    }

    /// True when transparent borders were cut away (the stored pixels are smaller than the
    /// frame or offset in it).
    #[must_use]
    pub fn is_trimmed(&self) -> bool {
        self.source_rect != Rect::new(0, 0, self.source_size.0, self.source_size.1)
    }

    /// The quad that shows this frame, in pixels relative to `pivot` (a point of the
    /// untrimmed frame, pixels from its top-left, y down), returned as `(min, max)` with
    /// **y up**: a trimmed frame's quad covers only its stored pixels, so it does not swim
    /// when the trim changes from frame to frame.
    #[must_use]
    pub fn quad_px(&self, pivot: Vec2) -> (Vec2, Vec2) {
        let r = self.source_rect;
        let x0 = r.x as f32 - pivot.x;
        let x1 = (r.x + r.w) as f32 - pivot.x;
        // Image y grows down; the quad's y grows up.
        let y0 = pivot.y - (r.y + r.h) as f32;
        let y1 = pivot.y - r.y as f32;
        (Vec2::new(x0, y0), Vec2::new(x1, y1))
    }
}

/// A named range of frames with a play direction (Aseprite `meta.frameTags`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameTag {
    /// The tag's name (what [`SpriteSheet::find_tag`] matches).
    pub name: String,
    /// First frame index (inclusive).
    pub from: usize,
    /// Last frame index (inclusive), `>= from`.
    pub to: usize,
    /// Play order over `from..=to`.
    pub direction: Direction,
}

/// Widest or tallest atlas or frame a sheet may declare (pixels).
pub const MAX_SPRITE_SIDE: u32 = 16_384;
/// Most pixels an atlas or frame may have: 64 Mi (256 MiB as RGBA8).
pub const MAX_SPRITE_PIXELS: u64 = 1 << 26;

/// `w x h` within [`MAX_SPRITE_SIDE`] and [`MAX_SPRITE_PIXELS`] (so `w * h` never wraps).
fn size_ok((w, h): (u32, u32)) -> bool {
    w <= MAX_SPRITE_SIDE
        && h <= MAX_SPRITE_SIDE
        && w.checked_mul(h)
            .is_some_and(|p| u64::from(p) <= MAX_SPRITE_PIXELS)
}

/// Why a sheet, clip or query was rejected. Frames and tags are named by index and name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpriteError {
    #[error("the sheet has no frames")]
    /// The sheet has no frames.
    NoFrames,
    #[error("{what} {w}x{h} px is too large (limit {MAX_SPRITE_SIDE} px a side, {MAX_SPRITE_PIXELS} pixels)")]
    /// An atlas or frame size exceeds [`MAX_SPRITE_SIDE`] or [`MAX_SPRITE_PIXELS`].
    TooLarge {
        /// What is too large (the image, or a frame's source size).
        what: String,
        /// Width, pixels.
        w: u32,
        /// Height, pixels.
        h: u32,
    },
    #[error("image size {w}x{h} px is empty")]
    /// The atlas has a zero width or height.
    EmptyImage {
        /// Width, pixels.
        w: u32,
        /// Height, pixels.
        h: u32,
    },
    #[error("frame {index} ('{name}'): rect x={x} y={y} w={w} h={h} lies outside the {image_w}x{image_h} px image")]
    /// A frame's rect does not lie inside the atlas.
    FrameOutsideImage {
        /// Frame index.
        index: usize,
        /// Frame name.
        name: String,
        /// Rect left edge, pixels.
        x: u32,
        /// Rect top edge, pixels.
        y: u32,
        /// Rect width, pixels.
        w: u32,
        /// Rect height, pixels.
        h: u32,
        /// Atlas width, pixels.
        image_w: u32,
        /// Atlas height, pixels.
        image_h: u32,
    },
    #[error("frame {index} ('{name}'): empty rect {w}x{h} px")]
    /// A frame's rect has zero width or height.
    EmptyFrame {
        /// Frame index.
        index: usize,
        /// Frame name.
        name: String,
        /// Rect width, pixels.
        w: u32,
        /// Rect height, pixels.
        h: u32,
    },
    #[error("frame {index} ('{name}'): trimmed rect x={x} y={y} w={w} h={h} lies outside its {source_w}x{source_h} px source frame")]
    /// A trimmed frame's source rect does not lie inside its untrimmed source size.
    TrimOutsideSource {
        /// Frame index.
        index: usize,
        /// Frame name.
        name: String,
        /// Source rect left edge, pixels.
        x: u32,
        /// Source rect top edge, pixels.
        y: u32,
        /// Source rect width, pixels.
        w: u32,
        /// Source rect height, pixels.
        h: u32,
        /// Untrimmed frame width, pixels.
        source_w: u32,
        /// Untrimmed frame height, pixels.
        source_h: u32,
    },
    #[error("frame {index} ('{name}'): duration {duration_secs} s must be finite and > 0")]
    /// A frame duration is not finite or not > 0.
    BadDuration {
        /// Frame index.
        index: usize,
        /// Frame name.
        name: String,
        /// The duration given, seconds.
        duration_secs: f64,
    },
    #[error(
        "tag {index} ('{name}'): frames {from}..={to} are not within the sheet's {frames} frames"
    )]
    /// A tag's frame range is empty or reaches past the last frame.
    TagOutOfRange {
        /// Tag index.
        index: usize,
        /// Tag name.
        name: String,
        /// First frame of the tag.
        from: usize,
        /// Last frame of the tag (inclusive).
        to: usize,
        /// Frames in the sheet.
        frames: usize,
    },
    #[error("no tag '{name}' (tags: {known})")]
    /// No tag has this name.
    UnknownTag {
        /// The name asked for.
        name: String,
        /// The sheet's tag names, comma-separated (`none` without tags).
        known: String,
    },
    #[error("grid: {what} must be > 0")]
    /// A grid-sheet parameter (fps, width or height) is 0.
    BadGrid {
        /// The parameter (`"fps"`, `"width"`, `"height"`).
        what: &'static str,
    },
    #[error("view angle {0} is not finite")]
    /// A view angle (or turn count) is NaN or infinite; holds it.
    AngleNotFinite(f32),
    #[error("direction count must be at least 1")]
    /// A view-sector query asked for 0 directions.
    NoDirections,
    #[error(transparent)]
    /// The playback of a sprite clip was rejected.
    Playback(#[from] PlaybackError),
    #[error(transparent)]
    /// The sprite clip's event track was rejected.
    Events(#[from] EventError),
}

/// A validated sprite sheet: frames in file order, tags, atlas size. Immutable once built.
#[derive(Clone, Debug, PartialEq)]
pub struct SpriteSheet {
    image_size: (u32, u32),
    frames: Vec<SpriteFrame>,
    tags: Vec<FrameTag>,
}

impl SpriteSheet {
    /// Validates frames (inside the image, non-empty, trim inside the source frame,
    /// duration finite and > 0) and tags (inside the frame list, `from <= to`).
    pub fn new(
        image_size: (u32, u32),
        frames: Vec<SpriteFrame>,
        tags: Vec<FrameTag>,
    ) -> Result<Self, SpriteError> {
        if image_size.0 == 0 || image_size.1 == 0 {
            return Err(SpriteError::EmptyImage {
                w: image_size.0,
                h: image_size.1,
            });
        }
        if frames.is_empty() {
            return Err(SpriteError::NoFrames);
        }
        if !size_ok(image_size) {
            return Err(SpriteError::TooLarge {
                what: "image".into(),
                w: image_size.0,
                h: image_size.1,
            });
        }
        for (index, f) in frames.iter().enumerate() {
            if !size_ok(f.source_size) {
                return Err(SpriteError::TooLarge {
                    what: format!("frame {index} ('{}') source size", f.name),
                    w: f.source_size.0,
                    h: f.source_size.1,
                });
            }
            let r = f.rect;
            if r.w == 0 || r.h == 0 {
                return Err(SpriteError::EmptyFrame {
                    index,
                    name: f.name.clone(),
                    w: r.w,
                    h: r.h,
                });
            }
            if !r.fits_in(image_size) {
                return Err(SpriteError::FrameOutsideImage {
                    index,
                    name: f.name.clone(),
                    x: r.x,
                    y: r.y,
                    w: r.w,
                    h: r.h,
                    image_w: image_size.0,
                    image_h: image_size.1,
                });
            }
            let s = f.source_rect;
            if !s.fits_in(f.source_size) {
                return Err(SpriteError::TrimOutsideSource {
                    index,
                    name: f.name.clone(),
                    x: s.x,
                    y: s.y,
                    w: s.w,
                    h: s.h,
                    source_w: f.source_size.0,
                    source_h: f.source_size.1,
                });
            }
            if !(f.duration_secs.is_finite() && f.duration_secs > 0.0) {
                return Err(SpriteError::BadDuration {
                    index,
                    name: f.name.clone(),
                    duration_secs: f.duration_secs,
                });
            }
        }
        for (index, t) in tags.iter().enumerate() {
            if t.from > t.to || t.to >= frames.len() {
                return Err(SpriteError::TagOutOfRange {
                    index,
                    name: t.name.clone(),
                    from: t.from,
                    to: t.to,
                    frames: frames.len(),
                });
            }
        }
        Ok(SpriteSheet {
            image_size,
            frames,
            tags,
        })
    }

    /// A plain grid sheet: `columns × rows` cells of `frame_w × frame_h` pixels starting at
    /// the image's top-left, read row by row, each shown for `1 / fps_hz` seconds, no tags.
    /// Frames are named by their index.
    pub fn grid(
        columns: u32,
        rows: u32,
        frame_w: u32,
        frame_h: u32,
        fps_hz: f64,
    ) -> Result<Self, SpriteError> {
        for (what, v) in [
            ("columns", columns),
            ("rows", rows),
            ("frame width", frame_w),
            ("frame height", frame_h),
        ] {
            if v == 0 {
                return Err(SpriteError::BadGrid { what });
            }
        }
        if !(fps_hz.is_finite() && fps_hz > 0.0) {
            return Err(SpriteError::BadGrid { what: "fps" });
        }
        let image = (
            columns
                .checked_mul(frame_w)
                .ok_or(SpriteError::BadGrid { what: "width" })?,
            rows.checked_mul(frame_h)
                .ok_or(SpriteError::BadGrid { what: "height" })?,
        );
        let mut frames = Vec::with_capacity((columns * rows) as usize);
        for r in 0..rows {
            for c in 0..columns {
                let i = r * columns + c;
                frames.push(SpriteFrame::untrimmed(
                    i.to_string(),
                    Rect::new(c * frame_w, r * frame_h, frame_w, frame_h),
                    1.0 / fps_hz,
                ));
            }
        }
        Self::new(image, frames, Vec::new())
    }

    /// Atlas size `(w, h)`, pixels.
    #[must_use]
    pub fn image_size(&self) -> (u32, u32) {
        self.image_size
    }

    /// Frames in file order.
    #[must_use]
    pub fn frames(&self) -> &[SpriteFrame] {
        &self.frames
    }

    /// Tags in file order.
    #[must_use]
    pub fn tags(&self) -> &[FrameTag] {
        &self.tags
    }

    /// The first tag called `name`.
    #[must_use]
    pub fn find_tag(&self, name: &str) -> Option<&FrameTag> {
        self.tags.iter().find(|t| t.name == name)
    }

    /// UV rectangle `[u0, v0, u1, v1]` of frame `index` (v down, as the image; 0..1).
    #[must_use]
    pub fn uv_rect(&self, index: usize) -> Option<[f32; 4]> {
        let r = self.frames.get(index)?.rect;
        let (w, h) = (self.image_size.0 as f32, self.image_size.1 as f32);
        Some([
            r.x as f32 / w,
            r.y as f32 / h,
            (r.x + r.w) as f32 / w,
            (r.y + r.h) as f32 / h,
        ])
    }

    /// The clip of tag `name`, or of every frame in file order (forward) for `None`.
    /// An unknown name is [`SpriteError::UnknownTag`], listing the tags.
    pub fn clip(&self, tag: Option<&str>) -> Result<SpriteClip, SpriteError> {
        match tag {
            None => Ok(self.clip_of(0, self.frames.len() - 1, Direction::Forward)),
            Some(name) => {
                let t = self.find_tag(name).ok_or_else(|| SpriteError::UnknownTag {
                    name: name.to_string(),
                    known: if self.tags.is_empty() {
                        "none".into()
                    } else {
                        self.tags
                            .iter()
                            .map(|t| t.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    },
                })?;
                Ok(self.clip_of(t.from, t.to, t.direction))
            }
        }
    }

    /// The clip of frames `from..=to` (validated indices) played in `direction`.
    fn clip_of(&self, from: usize, to: usize, direction: Direction) -> SpriteClip {
        let seq = play_sequence(from, to, direction);
        let mut starts = Vec::with_capacity(seq.len());
        let mut rects = Vec::with_capacity(seq.len());
        let mut uvs = Vec::with_capacity(seq.len());
        let mut t = 0.0f64;
        for &f in &seq {
            starts.push(t);
            t += self.frames[f as usize].duration_secs;
            rects.push(self.frames[f as usize].rect);
            uvs.push(self.uv_rect(f as usize).unwrap_or_default());
        }
        SpriteClip {
            frames: seq,
            starts_secs: starts,
            rects,
            uvs,
            duration_secs: t,
        }
    }
}

/// The frame indices a tag `from..=to` shows in `direction`, in play order (one loop).
#[must_use]
pub fn play_sequence(from: usize, to: usize, direction: Direction) -> Vec<u32> {
    let fwd: Vec<u32> = (from as u32..=to as u32).collect();
    let rev: Vec<u32> = fwd.iter().rev().copied().collect();
    let inner = |v: &[u32]| -> Vec<u32> {
        // Turn back without repeating either end: a b c d → c b.
        if v.len() > 2 {
            v[1..v.len() - 1].iter().rev().copied().collect()
        } else {
            Vec::new()
        }
    };
    match direction {
        Direction::Forward => fwd,
        Direction::Reverse => rev,
        Direction::PingPong => {
            let back = inner(&fwd);
            [fwd, back].concat()
        }
        Direction::PingPongReverse => {
            let back = inner(&rev);
            [rev, back].concat()
        }
    }
}

/// One tag unrolled into the frames it shows, with their start times. Cheap to sample
/// (a binary search over the steps); `Send + Sync`, shared by any number of sprites.
#[derive(Clone, Debug, PartialEq)]
pub struct SpriteClip {
    /// Sheet frame index of each step, in play order.
    frames: Vec<u32>,
    /// Local start time of each step, seconds (`starts[0] = 0`).
    starts_secs: Vec<f64>,
    rects: Vec<Rect>,
    uvs: Vec<[f32; 4]>,
    duration_secs: f64,
}

/// Tolerance of frame starts, seconds (1 ns): far below any frame duration, far above the
/// rounding of summed durations.
pub const STEP_SNAP_SECS: f64 = 1e-9;

/// What a sprite shows at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpriteSample {
    /// Index into the sheet's frames (file order).
    pub frame: usize,
    /// Index into the clip's play sequence.
    pub step: usize,
    /// Atlas rectangle of the frame, pixels.
    pub rect: Rect,
    /// UV rectangle `[u0, v0, u1, v1]` of the frame.
    pub uv: [f32; 4],
    /// Clip-local time, seconds.
    pub local_secs: f64,
}

impl SpriteClip {
    /// Length of one loop, seconds (sum of the step durations).
    #[must_use]
    pub fn duration_secs(&self) -> f64 {
        self.duration_secs
    }

    /// Sheet frame index of each step, in play order.
    #[must_use]
    pub fn sequence(&self) -> &[u32] {
        &self.frames
    }

    /// Local start time of each step, seconds.
    #[must_use]
    pub fn step_starts_secs(&self) -> &[f64] {
        &self.starts_secs
    }

    /// The step shown at clip-local `local_secs` (clamped to `[0, duration]`; the end shows
    /// the last step; NaN shows the first).
    #[must_use]
    pub fn step_at(&self, local_secs: f64) -> usize {
        // Steps starting at or before t; the shown one is the last of them. A time within
        // STEP_SNAP_SECS before a step's start counts as that step, so that 0.1 + 0.1 + 0.1
        // (= 0.30000000000000004) still starts the fourth 100 ms frame at t = 0.3.
        let n = self
            .starts_secs
            .partition_point(|&s| s <= local_secs + STEP_SNAP_SECS);
        n.saturating_sub(1)
    }

    /// What the clip shows at clip-local `local_secs`.
    #[must_use]
    pub fn sample_local(&self, local_secs: f64) -> SpriteSample {
        let step = self.step_at(local_secs);
        SpriteSample {
            frame: self.frames[step] as usize,
            step,
            rect: self.rects[step],
            uv: self.uvs[step],
            local_secs,
        }
    }

    /// A playback of this clip: see [`Playback::new`].
    pub fn playback(
        &self,
        start_secs: f64,
        rate: f64,
        loop_mode: crate::LoopMode,
        loop_count: Option<u32>,
    ) -> Result<Playback, SpriteError> {
        Ok(Playback::new(
            self.duration_secs,
            start_secs,
            rate,
            loop_mode,
            loop_count,
        )?)
    }

    /// What the clip shows at global `global_secs` under `playback` (which should be made
    /// for this clip's duration, e.g. by [`Self::playback`]).
    pub fn sample(
        &self,
        playback: &Playback,
        global_secs: f64,
    ) -> Result<SpriteSample, SpriteError> {
        Ok(self.sample_local(playback.local_secs(global_secs)?))
    }

    /// An event track with one event per step at its start time, named after the sheet
    /// frame it shows (`sheet` must be the sheet this clip came from): frame changes as
    /// events, reported by [`EventTrack::crossed`] like any clip's events.
    pub fn frame_change_events(&self, sheet: &SpriteSheet) -> Result<EventTrack, SpriteError> {
        let events = self
            .frames
            .iter()
            .zip(&self.starts_secs)
            .map(|(&f, &t)| ClipEvent {
                name: sheet
                    .frames
                    .get(f as usize)
                    .map_or_else(|| f.to_string(), |fr| fr.name.clone()),
                time_secs: t,
            })
            .collect();
        Ok(EventTrack::new(self.duration_secs, events)?)
    }
}

/// Corners of a camera-facing quad: bottom-left, bottom-right, top-right, top-left
/// (counter-clockwise as the camera sees them).
pub type Quad = [Vec3; 4];

fn quad(center: Vec3, right: Vec3, up: Vec3, size: Vec2, pivot: Vec2) -> Quad {
    // `pivot` in [0,1]²: (0.5, 0) = bottom centre (feet), (0.5, 0.5) = centre.
    let x0 = -pivot.x * size.x;
    let x1 = (1.0 - pivot.x) * size.x;
    let y0 = -pivot.y * size.y;
    let y1 = (1.0 - pivot.y) * size.y;
    [
        center + right * x0 + up * y0,
        center + right * x1 + up * y0,
        center + right * x1 + up * y1,
        center + right * x0 + up * y1,
    ]
}

/// A quad at `center` (world units) of `size` (world units) facing the camera fully: its
/// normal points at `camera_pos`, its up is `camera_up` made perpendicular. `pivot` in
/// `[0, 1]²` is the quad point placed at `center` ((0.5, 0) = bottom centre). When the
/// camera sits at the centre or looks along `camera_up`, any perpendicular axis is used.
#[must_use]
pub fn spherical_billboard(
    center: Vec3,
    camera_pos: Vec3,
    camera_up: Vec3,
    size: Vec2,
    pivot: Vec2,
) -> Quad {
    let forward = (camera_pos - center).try_normalize().unwrap_or(Vec3::Z);
    let right = camera_up
        .cross(forward)
        .try_normalize()
        .unwrap_or_else(|| forward.any_orthonormal_vector());
    let up = forward.cross(right);
    quad(center, right, up, size, pivot)
}

/// A quad at `center` that turns toward the camera only about `axis` (unit, e.g. world
/// up): its up stays `axis`, its normal is the direction to the camera projected onto the
/// plane perpendicular to `axis`. A camera straight above or below uses any perpendicular
/// facing.
#[must_use]
pub fn cylindrical_billboard(
    center: Vec3,
    camera_pos: Vec3,
    axis: Vec3,
    size: Vec2,
    pivot: Vec2,
) -> Quad {
    let axis = axis.try_normalize().unwrap_or(Vec3::Y);
    let to_cam = camera_pos - center;
    let forward = (to_cam - axis * to_cam.dot(axis))
        .try_normalize()
        .unwrap_or_else(|| axis.any_orthonormal_vector());
    let right = axis.cross(forward);
    quad(center, right, axis, size, pivot)
}

/// The sector, of `directions` equal sectors, holding the view angle `turns` (a fraction of
/// a full turn; any finite value, wrapped into `[0, 1)`).
///
/// Sector `i` is centred on `i / directions` turns and covers
/// `[(i − ½) / N, (i + ½) / N)`: **a boundary belongs to the sector counter-clockwise of
/// it** (the next index, wrapping to 0), as in Doom's `R_ProjectSprite`. Sector 0 is the
/// front view.
pub fn view_sector_turns(turns: f64, directions: u32) -> Result<u32, SpriteError> {
    if directions == 0 {
        return Err(SpriteError::NoDirections);
    }
    if !turns.is_finite() {
        return Err(SpriteError::AngleNotFinite(turns as f32));
    }
    let n = f64::from(directions);
    let s = (turns.rem_euclid(1.0) * n + 0.5).floor() as u64;
    Ok((s % u64::from(directions)) as u32)
}

/// [`view_sector_turns`] for an angle in radians.
pub fn view_sector(angle_rad: f32, directions: u32) -> Result<u32, SpriteError> {
    if !angle_rad.is_finite() {
        return Err(SpriteError::AngleNotFinite(angle_rad));
    }
    view_sector_turns(f64::from(angle_rad) / std::f64::consts::TAU, directions)
}

/// The view angle of a camera around a sprite, radians in `(−π, π]`: the angle from the
/// sprite's `facing` to the direction toward `camera_pos`, both projected onto the plane
/// perpendicular to `up`, positive counter-clockwise seen from above (right-handed about
/// `up`). 0 = the camera sees the sprite's front; ±π = its back. A camera straight above
/// (or a facing along `up`) gives 0.
#[must_use]
pub fn view_angle(sprite_pos: Vec3, facing: Vec3, camera_pos: Vec3, up: Vec3) -> f32 {
    let up = up.try_normalize().unwrap_or(Vec3::Y);
    let flat = |v: Vec3| v - up * v.dot(up);
    let (Some(f), Some(c)) = (
        flat(facing).try_normalize(),
        flat(camera_pos - sprite_pos).try_normalize(),
    ) else {
        return 0.0;
    };
    let sin = f.cross(c).dot(up);
    let cos = f.dot(c);
    sin.atan2(cos)
}

/// Which of `directions` pre-rendered views to show: [`view_sector`] of [`view_angle`].
/// Direction `i` is the sprite seen from `i / directions` of a turn counter-clockwise
/// (from above) of its front.
pub fn view_direction(
    sprite_pos: Vec3,
    facing: Vec3,
    camera_pos: Vec3,
    up: Vec3,
    directions: u32,
) -> Result<u32, SpriteError> {
    view_sector(view_angle(sprite_pos, facing, camera_pos, up), directions)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LoopMode;

    fn sheet(durations_ms: &[u32], tags: Vec<FrameTag>) -> SpriteSheet {
        let frames = durations_ms
            .iter()
            .enumerate()
            .map(|(i, &d)| {
                SpriteFrame::untrimmed(
                    format!("f{i}"),
                    Rect::new(i as u32 * 8, 0, 8, 8),
                    f64::from(d) / 1000.0,
                )
            })
            .collect();
        SpriteSheet::new((8 * durations_ms.len() as u32, 8), frames, tags).unwrap()
    }

    fn tag(name: &str, from: usize, to: usize, direction: Direction) -> FrameTag {
        FrameTag {
            name: name.into(),
            from,
            to,
            direction,
        }
    }

    #[test]
    fn sequences_follow_aseprite() {
        use Direction::*;
        assert_eq!(play_sequence(15, 18, Forward), [15, 16, 17, 18]);
        assert_eq!(play_sequence(15, 18, Reverse), [18, 17, 16, 15]);
        assert_eq!(play_sequence(15, 18, PingPong), [15, 16, 17, 18, 17, 16]);
        assert_eq!(
            play_sequence(15, 18, PingPongReverse),
            [18, 17, 16, 15, 16, 17]
        );
        assert_eq!(play_sequence(0, 2, PingPong), [0, 1, 2, 1]);
        assert_eq!(play_sequence(1, 2, PingPong), [1, 2]);
        assert_eq!(play_sequence(3, 3, PingPong), [3]);
        assert_eq!(play_sequence(3, 3, Reverse), [3]);
    }

    #[test]
    fn each_frame_shows_for_its_duration_and_loops() {
        let s = sheet(&[100, 500, 100], vec![]);
        let clip = s.clip(None).unwrap();
        assert!((clip.duration_secs() - 0.7).abs() < 1e-7);
        let pb = clip.playback(0.0, 1.0, LoopMode::Repeat, None).unwrap();
        let f = |t: f64| clip.sample(&pb, t).unwrap().frame;
        assert_eq!(f(0.0), 0);
        assert_eq!(f(0.099), 0);
        assert_eq!(f(0.1), 1);
        assert_eq!(f(0.599), 1);
        assert_eq!(f(0.6), 2);
        assert_eq!(f(0.7), 0, "a repeating clip starts over exactly at D");
        assert_eq!(f(0.75), 0);
        assert_eq!(f(1.35), 2);
        let once = clip.playback(0.0, 1.0, LoopMode::Once, None).unwrap();
        assert_eq!(clip.sample(&once, 5.0).unwrap().frame, 2, "holds the last");
        assert_eq!(clip.sample(&once, -5.0).unwrap().frame, 0);
    }

    #[test]
    fn negative_rate_and_pingpong_loop_mode_reuse_playback() {
        let s = sheet(&[100, 100, 100], vec![]);
        let clip = s.clip(None).unwrap();
        let rev = clip.playback(0.0, -1.0, LoopMode::Repeat, None).unwrap();
        let f = |pb: &Playback, t: f64| clip.sample(pb, t).unwrap().frame;
        assert_eq!(f(&rev, 0.0), 2);
        assert_eq!(f(&rev, 0.15), 1);
        assert_eq!(f(&rev, 0.25), 0);
        assert_eq!(f(&rev, 0.35), 2);
        let double = clip.playback(0.0, 2.0, LoopMode::Repeat, None).unwrap();
        assert_eq!(f(&double, 0.075), 1);
        let pp = clip.playback(0.0, 1.0, LoopMode::PingPong, None).unwrap();
        assert_eq!(f(&pp, 0.25), 2);
        assert_eq!(f(&pp, 0.35), 2, "the playback's ping-pong is continuous");
        assert_eq!(f(&pp, 0.45), 1);
        assert_eq!(f(&pp, 0.55), 0);
    }

    #[test]
    fn frame_changes_are_events() {
        let s = sheet(&[100, 200], vec![]);
        let clip = s.clip(None).unwrap();
        let track = clip.frame_change_events(&s).unwrap();
        let pb = clip.playback(0.0, 1.0, LoopMode::Repeat, None).unwrap();
        let mut out = Vec::new();
        track.crossed_into(&pb, 0.05, 0.65, &mut out).unwrap();
        let names: Vec<&str> = out
            .iter()
            .map(|e| track.events()[e.event].name.as_str())
            .collect();
        assert_eq!(names, ["f1", "f0", "f1", "f0"]);
    }

    #[test]
    fn tags_uv_and_errors() {
        let s = sheet(
            &[100, 100, 100, 100],
            vec![tag("pp", 0, 3, Direction::PingPong)],
        );
        let clip = s.clip(Some("pp")).unwrap();
        assert_eq!(clip.sequence(), [0, 1, 2, 3, 2, 1]);
        assert!((clip.duration_secs() - 0.6).abs() < 1e-6);
        assert_eq!(clip.sample_local(0.45).frame, 2);
        assert_eq!(clip.sample_local(0.45).step, 4);
        assert_eq!(s.uv_rect(1).unwrap(), [0.25, 0.0, 0.5, 1.0]);
        let err = s.clip(Some("walk")).unwrap_err();
        assert_eq!(err.to_string(), "no tag 'walk' (tags: pp)");
        let frames = vec![SpriteFrame::untrimmed("a", Rect::new(4, 0, 8, 8), 0.1)];
        let e = SpriteSheet::new((8, 8), frames, vec![]).unwrap_err();
        assert!(matches!(e, SpriteError::FrameOutsideImage { index: 0, .. }));
        assert!(e.to_string().contains("outside the 8x8 px image"), "{e}");
        let frames = vec![SpriteFrame::untrimmed("a", Rect::new(0, 0, 8, 8), 0.0)];
        let e = SpriteSheet::new((8, 8), frames.clone(), vec![]).unwrap_err();
        assert!(
            matches!(e, SpriteError::BadDuration { index: 0, .. }),
            "{e}"
        );
        let mut neg = frames;
        neg[0].duration_secs = -0.1;
        assert!(SpriteSheet::new((8, 8), neg, vec![]).is_err());
        let frames = vec![SpriteFrame::untrimmed("a", Rect::new(0, 0, 8, 8), 0.1)];
        let e =
            SpriteSheet::new((8, 8), frames, vec![tag("t", 0, 1, Direction::Forward)]).unwrap_err();
        assert!(matches!(e, SpriteError::TagOutOfRange { index: 0, .. }));
    }

    #[test]
    fn grid_sheets_read_row_by_row() {
        let g = SpriteSheet::grid(4, 2, 16, 24, 10.0).unwrap();
        assert_eq!(g.image_size(), (64, 48));
        assert_eq!(g.frames().len(), 8);
        assert_eq!(g.frames()[5].rect, Rect::new(16, 24, 16, 24));
        let clip = g.clip(None).unwrap();
        assert!((clip.duration_secs() - 0.8).abs() < 1e-6);
        assert_eq!(clip.sample_local(0.55).frame, 5);
        assert!(SpriteSheet::grid(0, 2, 16, 24, 10.0).is_err());
        assert!(SpriteSheet::grid(1, 2, 16, 24, 0.0).is_err());
    }

    #[test]
    fn trimmed_quads_keep_their_place() {
        let f = SpriteFrame {
            name: "t".into(),
            rect: Rect::new(0, 0, 4, 6),
            source_rect: Rect::new(2, 10, 4, 6),
            source_size: (8, 16),
            duration_secs: 0.1,
        };
        assert!(f.is_trimmed());
        // Pivot at the bottom centre of the 8x16 source frame.
        let (lo, hi) = f.quad_px(Vec2::new(4.0, 16.0));
        assert_eq!(lo, Vec2::new(-2.0, 0.0));
        assert_eq!(hi, Vec2::new(2.0, 6.0));
        assert!(!SpriteFrame::untrimmed("u", Rect::new(0, 0, 4, 4), 0.1).is_trimmed());
    }

    #[test]
    fn billboards_face_the_camera() {
        let c = Vec3::new(1.0, 0.0, 0.0);
        let cam = Vec3::new(1.0, 3.0, 5.0);
        let q = spherical_billboard(c, cam, Vec3::Y, Vec2::new(2.0, 1.0), Vec2::splat(0.5));
        let n = (q[1] - q[0]).cross(q[3] - q[0]).normalize();
        assert!((n - (cam - c).normalize()).length() < 1e-5, "{n}");
        assert!(((q[1] - q[0]).length() - 2.0).abs() < 1e-5);
        assert!(((q[3] - q[0]).length() - 1.0).abs() < 1e-5);
        let centre = (q[0] + q[2]) * 0.5;
        assert!((centre - c).length() < 1e-5);
        let cy = cylindrical_billboard(c, cam, Vec3::Y, Vec2::new(2.0, 1.0), Vec2::new(0.5, 0.0));
        assert!(
            (cy[3] - cy[0] - Vec3::Y).length() < 1e-6,
            "up stays the axis"
        );
        assert!((cy[0] + cy[1]) * 0.5 == c, "feet at the centre");
        let n = (cy[1] - cy[0]).cross(cy[3] - cy[0]).normalize();
        assert!((n - Vec3::Z).length() < 1e-6, "{n}");
        // Degenerate: camera straight above.
        let top = cylindrical_billboard(c, c + Vec3::Y, Vec3::Y, Vec2::ONE, Vec2::ZERO);
        assert!(top.iter().all(|p| p.is_finite()));
        let same = spherical_billboard(c, c, Vec3::Y, Vec2::ONE, Vec2::ZERO);
        assert!(same.iter().all(|p| p.is_finite()));
    }

    #[test]
    fn eight_sectors_and_their_boundaries() {
        // Camera on a circle around a sprite at the origin facing +Z; angle a CCW from
        // above (about +Y) takes +Z toward +X.
        let at = |a: f32| Vec3::new(a.sin(), 0.0, a.cos()) * 10.0;
        for i in 0..8u32 {
            let centre = i as f32 * std::f32::consts::TAU / 8.0;
            for off in [-0.3f32, 0.0, 0.3] {
                let d = view_direction(Vec3::ZERO, Vec3::Z, at(centre + off), Vec3::Y, 8);
                assert_eq!(d.unwrap(), i, "sector {i} offset {off}");
            }
            // Boundary between sector i and i+1, exactly (dyadic turns are exact).
            let b = (2 * i + 1) as f64 / 16.0;
            assert_eq!(
                view_sector_turns(b, 8).unwrap(),
                (i + 1) % 8,
                "boundary {b}"
            );
            assert_eq!(view_sector_turns(b - 1e-9, 8).unwrap(), i);
            assert_eq!(view_sector_turns(b + 1e-9, 8).unwrap(), (i + 1) % 8);
            let br = (b * std::f64::consts::TAU) as f32;
            assert_eq!(view_sector(br - 1e-4, 8).unwrap(), i);
            assert_eq!(view_sector(br + 1e-4, 8).unwrap(), (i + 1) % 8);
        }
        // Negative angles and whole turns wrap.
        assert_eq!(view_sector_turns(-0.125, 8).unwrap(), 7);
        assert_eq!(view_sector_turns(3.0, 8).unwrap(), 0);
        assert_eq!(view_sector_turns(-1.0 / 16.0, 8).unwrap(), 0, "boundary");
        // The front is 0, the back 4; camera above falls back to 0.
        assert_eq!(
            view_direction(Vec3::ZERO, Vec3::Z, Vec3::new(0.0, 0.0, -1.0), Vec3::Y, 8).unwrap(),
            4
        );
        assert_eq!(
            view_direction(Vec3::ZERO, Vec3::Z, Vec3::Y, Vec3::Y, 8).unwrap(),
            0
        );
        // Exactly on a diagonal for 4 directions: 45° is a boundary → sector 1.
        let diag = view_direction(Vec3::ZERO, Vec3::Z, Vec3::new(1.0, 0.0, 1.0), Vec3::Y, 4);
        assert_eq!(diag.unwrap(), 1);
        assert!(view_sector(f32::NAN, 8).is_err());
        assert!(view_sector(0.0, 0).is_err());
        assert_eq!(view_sector(1.0, 1).unwrap(), 0);
    }
}
