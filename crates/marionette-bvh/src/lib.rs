//! # marionette-bvh
//!
//! Importer for **BVH** (Biovision Hierarchy) motion-capture files: a `HIERARCHY` of joints
//! (`ROOT` / `JOINT` / `End Site`, each with an `OFFSET` and optional `CHANNELS`) followed by
//! `MOTION` (`Frames:`, `Frame Time:`, then one row of channel values per frame).
//!
//! ## What is accepted
//! - `CHANNELS` in any order and count (`Xposition Yposition Zposition Xrotation Yrotation
//!   Zrotation`, repeats allowed), on any joint: 6-channel non-root joints work.
//! - Several `ROOT`s (each becomes a root joint of one skeleton).
//! - LF and CRLF line endings, tabs, trailing whitespace, blank lines, numbers written as
//!   `.0083333` or `1e-3`. `JOINT name {` with the brace on the same line.
//! - Joint names are the rest of the `ROOT`/`JOINT` line (so names with spaces survive).
//!
//! ## Conventions of the output
//! - **Units are the file's own** (nothing is rescaled): CMU takes are in the CMU ASF unit,
//!   `inch / 0.45` ≈ 5.644 cm (a femur is ~7.3 units); `pirouette.bvh` is in centimetres.
//!   Compression settings take a units-per-cm scale for this reason
//!   (`marionette_core::compress::CompressionSettings::units_per_cm`).
//! - Angles in the file are **degrees**; rotation channels are composed **in the order they
//!   are listed**: `R = R(ch1) · R(ch2) · R(ch3)` (intrinsic; for `Zrotation Xrotation
//!   Yrotation`, `R = Rz · Rx · Ry`), with column vectors, as three.js's `BVHLoader` does.
//! - A joint's local translation is `OFFSET + (Xposition, Yposition, Zposition)`; joints
//!   without position channels sit at their `OFFSET`. The rest pose is `OFFSET` with no
//!   rotation.
//! - **End sites are kept** as leaf joints named `<parent>/EndSite` (rest translation = the end
//!   site's `OFFSET`, no tracks). Reasons: the skeleton is drawn as bones, and the last bone of a
//!   chain (head, toes, fingers) needs its tip; the compression error metric then also measures
//!   the tip of every terminal bone; and the joint list matches three.js's bone list index for
//!   index (depth-first file order), which the golden tests rely on. Static joints cost nothing
//!   after compression (their tracks do not exist).
//! - The clip has one key per frame at `f32(frame × frame_time)` seconds, LINEAR
//!   interpolation, `frame_rate_hz = 1 / frame_time`. A joint gets a translation track if it
//!   has position channels and a rotation track if it has rotation channels. Rotation keys are
//!   computed in `f64`, then rounded to `f32`; consecutive keys are kept in the same
//!   hemisphere (`q` and `−q` are the same rotation).
//! - A file with `Frames: 0` yields a model with no clip.
//!
//! ## Robustness
//! Parsing never recurses (an explicit stack), so a hierarchy a million joints deep is parsed
//! like a flat one. Every failure is a [`BvhError`] that names the line; nothing panics on
//! input, and a lying `Frames:` header cannot make the parser reserve unbounded memory.

#![warn(missing_docs)]

use glam::{DQuat, DVec3, Quat, Vec3};
use marionette_core::{
    Clip, ClipError, Interpolation, JointDef, Model, ModelError, RotationTrack, Skeleton,
    SkeletonError, Transform, Vec3Track,
};
use std::path::Path;

/// One animation channel of a joint, as named in `CHANNELS`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along X, in the file's units (added to `OFFSET`).
    Xposition,
    /// Translation along Y, in the file's units (added to `OFFSET`).
    Yposition,
    /// Translation along Z, in the file's units (added to `OFFSET`).
    Zposition,
    /// Rotation about X, degrees.
    Xrotation,
    /// Rotation about Y, degrees.
    Yrotation,
    /// Rotation about Z, degrees.
    Zrotation,
}

impl Channel {
    /// Parses the BVH spelling (case-insensitive: `Xrotation`, `XROTATION`, …).
    #[must_use]
    pub fn parse(token: &str) -> Option<Channel> {
        Some(match token.to_ascii_lowercase().as_str() {
            "xposition" => Channel::Xposition,
            "yposition" => Channel::Yposition,
            "zposition" => Channel::Zposition,
            "xrotation" => Channel::Xrotation,
            "yrotation" => Channel::Yrotation,
            "zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }

    /// The canonical BVH spelling.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// True for the three rotation channels.
    #[must_use]
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The axis this channel moves along or rotates about (0 = X, 1 = Y, 2 = Z).
    #[must_use]
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
}

/// Why a BVH file was rejected. Every variant says where (1-based line number).
#[derive(Debug, thiserror::Error)]
pub enum BvhError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file's path, as given.
        path: String,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file contains bytes that are not UTF-8.
    #[error("line {line}: the file is not valid UTF-8")]
    NotUtf8 {
        /// 1-based line number of the first invalid byte.
        line: usize,
    },
    /// The file ends before something the grammar requires.
    #[error("line {line}: the file ends early: expected {expected}")]
    Truncated {
        /// 1-based line number.
        line: usize,
        /// What was expected next.
        expected: String,
    },
    /// A token other than the one the grammar requires (keyword, brace, name).
    #[error("line {line}: expected {expected}, found '{found}'")]
    Unexpected {
        /// 1-based line number.
        line: usize,
        /// What was expected.
        expected: String,
        /// The token found instead.
        found: String,
    },
    /// A token where a number belongs does not parse as one.
    #[error("line {line}: {what} '{token}' is not a number")]
    NotANumber {
        /// 1-based line number.
        line: usize,
        /// What the number is (e.g. `OFFSET`, `Frame Time`, a channel value).
        what: String,
        /// The token as written.
        token: String,
    },
    /// A number parses but is infinite or NaN.
    #[error("line {line}: {what} '{token}' is not finite")]
    NonFinite {
        /// 1-based line number.
        line: usize,
        /// What the number is (e.g. `OFFSET`, `Frame Time`, a channel value).
        what: String,
        /// The token as written.
        token: String,
    },
    /// A `CHANNELS` entry is not one of the six channel names.
    #[error("line {line}: '{token}' is not a channel name (Xposition … Zrotation)")]
    UnknownChannel {
        /// 1-based line number.
        line: usize,
        /// The token as written.
        token: String,
    },
    /// The `CHANNELS` count is not a whole number from 0 to `max`.
    #[error("line {line}: CHANNELS count '{token}' is not a count from 0 to {max}")]
    BadChannelCount {
        /// 1-based line number.
        line: usize,
        /// The count as written.
        token: String,
        /// Largest count accepted.
        max: usize,
    },
    /// A `ROOT` or `JOINT` line has no name after the keyword.
    #[error("line {line}: {what} without a name")]
    MissingName {
        /// 1-based line number.
        line: usize,
        /// The keyword (`ROOT` or `JOINT`).
        what: &'static str,
    },
    /// A joint's block closes without an `OFFSET`.
    #[error("line {line}: joint '{joint}' has no OFFSET")]
    MissingOffset {
        /// 1-based line number.
        line: usize,
        /// Name of the joint concerned.
        joint: String,
    },
    /// A joint has a second `OFFSET` or `CHANNELS`.
    #[error("line {line}: joint '{joint}' has a second {what}")]
    Duplicate {
        /// 1-based line number.
        line: usize,
        /// Name of the joint concerned.
        joint: String,
        /// What is repeated (`OFFSET` or `CHANNELS`).
        what: &'static str,
    },
    /// An `End Site` contains something other than an `OFFSET` (child joints, another
    /// End Site, `CHANNELS`).
    #[error("line {line}: End Site of '{joint}' cannot have {what}")]
    EndSiteContent {
        /// 1-based line number.
        line: usize,
        /// Name of the joint that owns the End Site.
        joint: String,
        /// What the End Site wrongly contains.
        what: &'static str,
    },
    /// `HIERARCHY` is followed by `MOTION` (or the end) without any `ROOT`.
    #[error("line {line}: HIERARCHY has no joints")]
    NoJoints {
        /// 1-based line number.
        line: usize,
    },
    /// The `Frames:` count is not a whole non-negative number.
    #[error("line {line}: Frames count '{token}' is not a whole number")]
    BadFrameCount {
        /// 1-based line number.
        line: usize,
        /// The count as written.
        token: String,
    },
    /// `Frames:` declares more values than the rest of the file could hold (or more than
    /// 16 777 216 frames): refused before reserving memory.
    #[error("line {line}: Frames declares {declared} frames of {channels} channels, but the file has only {remaining} bytes (each value takes at least 2; at most 16777216 frames)")]
    TooManyFrames {
        /// 1-based line number.
        line: usize,
        /// Frame count the header declares.
        declared: usize,
        /// Channels per frame, summed over all joints.
        channels: usize,
        /// Bytes left in the file after the header.
        remaining: u64,
    },
    /// `Frame Time:` is not finite or not within 1e-6 ..= 3600 seconds.
    #[error("line {line}: Frame Time {value} s must be finite and between 1e-6 and 3600 s")]
    BadFrameTime {
        /// 1-based line number.
        line: usize,
        /// The frame time read, seconds.
        value: f64,
    },
    /// A motion row has a different number of values than the hierarchy's channels.
    #[error(
        "line {line}: frame {frame} has {got} values, but the hierarchy declares {expected} channels"
    )]
    RowWidth {
        /// 1-based line number.
        line: usize,
        /// 0-based frame index of the row.
        frame: usize,
        /// Channels the hierarchy declares.
        expected: usize,
        /// Values found on the row.
        got: usize,
    },
    /// The file ends before `Frames:` rows have been read.
    #[error("line {line}: Frames declares {declared} frames, but only {found} rows follow")]
    MissingFrames {
        /// 1-based line number.
        line: usize,
        /// Frame count the header declares.
        declared: usize,
        /// Rows actually present.
        found: usize,
    },
    /// More motion rows follow than `Frames:` declares.
    #[error("line {line}: more motion rows than the {declared} frames that Frames declares")]
    ExtraFrames {
        /// 1-based line number of the first extra row.
        line: usize,
        /// Frame count the header declares.
        declared: usize,
    },
    /// `marionette-core` rejected the skeleton built from the hierarchy.
    #[error("BVH skeleton: {0}")]
    Skeleton(#[from] SkeletonError),
    /// `marionette-core` rejected the clip built from the motion.
    #[error("BVH clip: {0}")]
    Clip(#[from] ClipError),
    /// `marionette-core` rejected the assembled model.
    #[error("BVH model: {0}")]
    Model(#[from] ModelError),
}

/// A joint (or end site) as written in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhJoint {
    /// The `ROOT`/`JOINT` name; `<parent>/EndSite` for end sites.
    pub name: String,
    /// Index of the parent in [`Bvh::joints`]; `None` for a `ROOT`. Always smaller than the
    /// joint's own index (depth-first file order).
    pub parent: Option<usize>,
    /// `OFFSET`, in the file's units.
    pub offset: [f64; 3],
    /// `CHANNELS`, in the listed order.
    pub channels: Vec<Channel>,
    /// Column of the first channel in a MOTION row.
    pub first_column: usize,
    /// True for an `End Site`.
    pub is_end_site: bool,
    /// Line of the `ROOT`/`JOINT`/`End` keyword.
    pub line: usize,
}

/// A parsed BVH file: the hierarchy and the raw motion numbers (`f64`, as written).
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    /// Joints and end sites in depth-first file order (parents before children).
    pub joints: Vec<BvhJoint>,
    /// Total channel count: values per MOTION row.
    pub channel_count: usize,
    /// Number of frames (rows).
    pub frame_count: usize,
    /// `Frame Time:`, seconds per frame (> 0).
    pub frame_time_secs: f64,
    /// Row-major motion values, `frame_count × channel_count` (degrees and file units).
    pub motion: Vec<f64>,
}

/// Most channels one joint may declare (BVH uses 3 or 6; repeats are tolerated up to this).
pub const MAX_CHANNELS_PER_JOINT: usize = 64;

/// Line-aware tokenizer: whitespace-separated tokens with their 1-based line numbers.
struct Lexer<'a> {
    lines: std::str::Lines<'a>,
    line: usize,
    tokens: std::str::SplitWhitespace<'a>,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Self {
        Lexer {
            lines: text.lines(),
            line: 0,
            tokens: "".split_whitespace(),
        }
    }

    /// Next token on any line.
    fn next(&mut self) -> Option<&'a str> {
        loop {
            if let Some(t) = self.tokens.next() {
                return Some(t);
            }
            let l = self.lines.next()?;
            self.line += 1;
            self.tokens = l.split_whitespace();
        }
    }

    /// Next token or a [`BvhError::Truncated`] naming what was expected.
    fn expect_any(&mut self, expected: &str) -> Result<&'a str, BvhError> {
        self.next().ok_or_else(|| BvhError::Truncated {
            line: self.line,
            expected: expected.to_string(),
        })
    }

    /// Next token, which must equal `keyword` (ASCII case-insensitive).
    fn expect(&mut self, keyword: &str) -> Result<(), BvhError> {
        let t = self.expect_any(&format!("'{keyword}'"))?;
        if t.eq_ignore_ascii_case(keyword) {
            Ok(())
        } else {
            Err(BvhError::Unexpected {
                line: self.line,
                expected: format!("'{keyword}'"),
                found: t.to_string(),
            })
        }
    }

    /// The remaining tokens of the current line.
    fn rest_of_line(&mut self) -> Vec<&'a str> {
        self.tokens.by_ref().collect()
    }

    /// The next whole line (after the current one), with its number.
    fn next_line(&mut self) -> Option<(usize, &'a str)> {
        self.tokens = "".split_whitespace();
        let l = self.lines.next()?;
        self.line += 1;
        Some((self.line, l))
    }

    fn number(&mut self, what: &str) -> Result<f64, BvhError> {
        let t = self.expect_any(what)?;
        parse_number(t, self.line, what)
    }
}

fn parse_number(token: &str, line: usize, what: &str) -> Result<f64, BvhError> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(number_error(token, line, what)),
    }
}

/// The error for a token that is not a finite number.
fn number_error(token: &str, line: usize, what: &str) -> BvhError {
    if token.parse::<f64>().is_ok() {
        BvhError::NonFinite {
            line,
            what: what.to_string(),
            token: token.to_string(),
        }
    } else {
        BvhError::NotANumber {
            line,
            what: what.to_string(),
            token: token.to_string(),
        }
    }
}

/// A joint whose `{ … }` block is open.
struct Open {
    joint: usize,
    has_offset: bool,
    has_channels: bool,
}

/// Adds `joint` and opens its `{ … }` block: the brace either ended the name line
/// (`brace_on_line`) or must come next.
fn open_joint(
    lx: &mut Lexer,
    joints: &mut Vec<BvhJoint>,
    stack: &mut Vec<Open>,
    brace_on_line: bool,
    joint: BvhJoint,
) -> Result<(), BvhError> {
    joints.push(joint);
    if !brace_on_line {
        lx.expect("{")?;
    }
    stack.push(Open {
        joint: joints.len() - 1,
        has_offset: false,
        has_channels: false,
    });
    Ok(())
}

/// Most frames a file may declare: 2^24 (77 hours at 60 Hz; frame indices stay exact as
/// `f32`).
pub const MAX_FRAMES: usize = 1 << 24;
/// Shortest frame time accepted: 1 µs (1 MHz).
pub const MIN_FRAME_TIME_SECS: f64 = 1e-6;
/// Longest frame time accepted: one hour.
pub const MAX_FRAME_TIME_SECS: f64 = 3600.0;

/// Parses BVH bytes (must be UTF-8; the error names the first bad line).
pub fn parse_bytes(bytes: &[u8]) -> Result<Bvh, BvhError> {
    match std::str::from_utf8(bytes) {
        Ok(text) => parse(text),
        Err(e) => {
            let line = 1 + bytes[..e.valid_up_to()]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            Err(BvhError::NotUtf8 { line })
        }
    }
}

/// Reads and parses a `.bvh` file.
pub fn load(path: &Path) -> Result<Bvh, BvhError> {
    let bytes = std::fs::read(path).map_err(|source| BvhError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_bytes(&bytes)
}

/// Reads a `.bvh` file and builds a [`Model`] whose clip is named after the file stem.
pub fn load_model(path: &Path) -> Result<Model, BvhError> {
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bvh".to_string());
    load(path)?.to_model(&name)
}

/// Parses BVH text.
pub fn parse(text: &str) -> Result<Bvh, BvhError> {
    let mut lx = Lexer::new(text);
    lx.expect("HIERARCHY")?;
    let mut joints: Vec<BvhJoint> = Vec::new();
    let mut stack: Vec<Open> = Vec::new();
    let mut channel_count = 0usize;
    loop {
        let Some(tok) = lx.next() else {
            let expected = match stack.last() {
                Some(open) => format!(
                    "'}}' closing '{}' (opened at line {})",
                    joints[open.joint].name, joints[open.joint].line
                ),
                None => "'MOTION'".to_string(),
            };
            return Err(BvhError::Truncated {
                line: lx.line,
                expected,
            });
        };
        let line = lx.line;
        let upper = tok.to_ascii_uppercase();
        match (upper.as_str(), stack.last_mut()) {
            ("MOTION", None) => {
                if joints.is_empty() {
                    return Err(BvhError::NoJoints { line });
                }
                break;
            }
            ("ROOT", None) | ("JOINT", Some(_)) => {
                let what = if upper == "ROOT" { "ROOT" } else { "JOINT" };
                let parent = stack.last().map(|o| o.joint);
                if let Some(p) = parent {
                    if joints[p].is_end_site {
                        return Err(BvhError::EndSiteContent {
                            line,
                            joint: joints[p].name.clone(),
                            what: "child joints",
                        });
                    }
                }
                let mut words = lx.rest_of_line();
                let brace_on_line = words.last() == Some(&"{");
                if brace_on_line {
                    words.pop();
                }
                if words.is_empty() {
                    return Err(BvhError::MissingName { line, what });
                }
                let joint = BvhJoint {
                    name: words.join(" "),
                    parent,
                    offset: [0.0; 3],
                    channels: Vec::new(),
                    first_column: channel_count,
                    is_end_site: false,
                    line,
                };
                open_joint(&mut lx, &mut joints, &mut stack, brace_on_line, joint)?;
            }
            ("END", Some(open)) | ("ENDSITE", Some(open)) => {
                let p = open.joint;
                if joints[p].is_end_site {
                    return Err(BvhError::EndSiteContent {
                        line,
                        joint: joints[p].name.clone(),
                        what: "an End Site",
                    });
                }
                if upper == "END" {
                    lx.expect("Site")?;
                }
                let mut words = lx.rest_of_line();
                let brace_on_line = words.last() == Some(&"{");
                if brace_on_line {
                    words.pop();
                }
                let joint = BvhJoint {
                    name: format!("{}/EndSite", joints[p].name),
                    parent: Some(p),
                    offset: [0.0; 3],
                    channels: Vec::new(),
                    first_column: channel_count,
                    is_end_site: true,
                    line,
                };
                open_joint(&mut lx, &mut joints, &mut stack, brace_on_line, joint)?;
            }
            ("OFFSET", Some(open)) => {
                let j = open.joint;
                if open.has_offset {
                    return Err(BvhError::Duplicate {
                        line,
                        joint: joints[j].name.clone(),
                        what: "OFFSET",
                    });
                }
                open.has_offset = true;
                let mut offset = [0.0; 3];
                for (axis, v) in offset.iter_mut().enumerate() {
                    *v = lx.number(&format!("OFFSET {}", ["x", "y", "z"][axis]))?;
                }
                joints[j].offset = offset;
            }
            ("CHANNELS", Some(open)) => {
                let j = open.joint;
                if joints[j].is_end_site {
                    return Err(BvhError::EndSiteContent {
                        line,
                        joint: joints[j].name.clone(),
                        what: "CHANNELS",
                    });
                }
                if open.has_channels {
                    return Err(BvhError::Duplicate {
                        line,
                        joint: joints[j].name.clone(),
                        what: "CHANNELS",
                    });
                }
                open.has_channels = true;
                let t = lx.expect_any("a channel count")?;
                let n: usize = t
                    .parse()
                    .ok()
                    .filter(|&n| n <= MAX_CHANNELS_PER_JOINT)
                    .ok_or_else(|| BvhError::BadChannelCount {
                        line: lx.line,
                        token: t.to_string(),
                        max: MAX_CHANNELS_PER_JOINT,
                    })?;
                let mut channels = Vec::with_capacity(n);
                for _ in 0..n {
                    let t = lx.expect_any("a channel name")?;
                    channels.push(Channel::parse(t).ok_or_else(|| BvhError::UnknownChannel {
                        line: lx.line,
                        token: t.to_string(),
                    })?);
                }
                joints[j].first_column = channel_count;
                channel_count += n;
                joints[j].channels = channels;
            }
            ("}", Some(open)) => {
                if !open.has_offset {
                    return Err(BvhError::MissingOffset {
                        line,
                        joint: joints[open.joint].name.clone(),
                    });
                }
                stack.pop();
            }
            (_, top) => {
                let expected = match top {
                    None => "'ROOT' or 'MOTION'",
                    Some(_) => "'OFFSET', 'CHANNELS', 'JOINT', 'End Site' or '}'",
                };
                return Err(BvhError::Unexpected {
                    line,
                    expected: expected.to_string(),
                    found: tok.to_string(),
                });
            }
        }
    }

    // MOTION
    lx.expect("Frames:")?;
    let t = lx.expect_any("the frame count")?;
    let frame_count: usize = t.parse().map_err(|_| BvhError::BadFrameCount {
        line: lx.line,
        token: t.to_string(),
    })?;
    lx.expect("Frame")?;
    lx.expect("Time:")?;
    let frame_time_secs = lx.number("Frame Time")?;
    if !(frame_time_secs.is_finite()
        && (MIN_FRAME_TIME_SECS..=MAX_FRAME_TIME_SECS).contains(&frame_time_secs))
    {
        return Err(BvhError::BadFrameTime {
            line: lx.line,
            value: frame_time_secs,
        });
    }
    if let Some(extra) = lx.rest_of_line().first() {
        return Err(BvhError::Unexpected {
            line: lx.line,
            expected: "the end of the Frame Time line".into(),
            found: extra.to_string(),
        });
    }
    // Every value takes at least two bytes of text (a digit and a separator): a header
    // that claims more values than the rest of the file can hold is refused before anything
    // is allocated, and so is one past MAX_FRAMES (which zero-channel files could claim).
    let remaining = text.len() as u128;
    let values = frame_count as u128 * channel_count as u128;
    if frame_count > MAX_FRAMES || values * 2 > remaining + 1 {
        return Err(BvhError::TooManyFrames {
            line: lx.line,
            declared: frame_count,
            channels: channel_count,
            remaining: remaining as u64,
        });
    }
    // Reserve for at most ~64 Mi values up front: a lying header must not allocate.
    let reserve = frame_count.saturating_mul(channel_count).min(1 << 26);
    let mut motion = Vec::with_capacity(reserve);
    let mut found = 0usize;
    let mut last_line = lx.line;
    while let Some((line, text)) = lx.next_line() {
        let mut tokens = text.split_whitespace().peekable();
        if tokens.peek().is_none() {
            continue;
        }
        last_line = line;
        if found == frame_count {
            return Err(BvhError::ExtraFrames {
                line,
                declared: frame_count,
            });
        }
        let start = motion.len();
        for t in tokens {
            let column = motion.len() - start;
            if column >= channel_count {
                motion.push(0.0);
                continue; // counted below
            }
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => motion.push(v),
                _ => return Err(number_error(t, line, &channel_label(&joints, column))),
            }
        }
        let got = motion.len() - start;
        if got != channel_count {
            return Err(BvhError::RowWidth {
                line,
                frame: found,
                expected: channel_count,
                got,
            });
        }
        found += 1;
    }
    if found < frame_count {
        // A zero-channel hierarchy has empty rows: nothing is missing.
        if channel_count > 0 {
            return Err(BvhError::MissingFrames {
                line: last_line,
                declared: frame_count,
                found,
            });
        }
    }
    Ok(Bvh {
        joints,
        channel_count,
        frame_count,
        frame_time_secs,
        motion,
    })
}

/// "joint 'LeftKnee' Zrotation" for MOTION column `column`.
fn channel_label(joints: &[BvhJoint], column: usize) -> String {
    joints
        .iter()
        .find(|j| column >= j.first_column && column < j.first_column + j.channels.len())
        .map(|j| {
            format!(
                "joint '{}' {}",
                j.name,
                j.channels[column - j.first_column].as_str()
            )
        })
        .unwrap_or_else(|| format!("value {column}"))
}

impl Bvh {
    /// The MOTION row of `frame` (`channel_count` values). Panics if `frame >= frame_count`.
    #[must_use]
    pub fn frame(&self, frame: usize) -> &[f64] {
        &self.motion[frame * self.channel_count..(frame + 1) * self.channel_count]
    }

    /// Frames per second, `1 / frame_time_secs` (Hz).
    #[must_use]
    pub fn frame_rate_hz(&self) -> f64 {
        1.0 / self.frame_time_secs
    }

    /// True if any joint has a position channel.
    #[must_use]
    pub fn has_position_channels(&self, joint: usize) -> bool {
        self.joints[joint].channels.iter().any(|c| !c.is_rotation())
    }

    /// Local translation (file units) and rotation of `joint` at `frame`, in `f64`:
    /// `OFFSET + position channels`, `R(ch1)·R(ch2)·…` in listed order.
    /// Panics if `joint` or `frame` is out of range.
    #[must_use]
    pub fn local_f64(&self, joint: usize, frame: usize) -> (DVec3, DQuat) {
        let j = &self.joints[joint];
        let row = self.frame(frame);
        let mut t = DVec3::from_array(j.offset);
        let mut q = DQuat::IDENTITY;
        for (k, &c) in j.channels.iter().enumerate() {
            let v = row[j.first_column + k];
            if c.is_rotation() {
                let axis = [DVec3::X, DVec3::Y, DVec3::Z][c.axis()];
                q *= DQuat::from_axis_angle(axis, v.to_radians());
            } else {
                t[c.axis()] += v;
            }
        }
        (t, q.normalize())
    }

    /// Builds a model: the skeleton (rest pose = offsets) and, when there are frames, one
    /// clip named `clip_name` (see the crate docs for the conventions).
    pub fn to_model(&self, clip_name: &str) -> Result<Model, BvhError> {
        let defs: Vec<JointDef> = self
            .joints
            .iter()
            .map(|j| JointDef {
                name: j.name.clone(),
                parent: j.parent,
                rest: Transform {
                    translation: DVec3::from_array(j.offset).as_vec3(),
                    ..Transform::IDENTITY
                },
            })
            .collect();
        let (skeleton, _remap) = Skeleton::new(&defs)?;
        // Input is parent-first, so Skeleton::new keeps the order (remap is the identity).
        let mut clips = Vec::new();
        if self.frame_count > 0 {
            clips.push(self.clip(clip_name)?);
        }
        Ok(Model::new(
            skeleton,
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            clips,
        )?)
    }

    /// The clip alone (joint indices as in [`Bvh::joints`]). Needs `frame_count > 0`.
    pub fn clip(&self, name: &str) -> Result<Clip, BvhError> {
        let times: Vec<f32> = (0..self.frame_count)
            .map(|f| (f as f64 * self.frame_time_secs) as f32)
            .collect();
        let mut translations = Vec::new();
        let mut rotations = Vec::new();
        for (ji, j) in self.joints.iter().enumerate() {
            if j.channels.is_empty() {
                continue;
            }
            let has_pos = j.channels.iter().any(|c| !c.is_rotation());
            let has_rot = j.channels.iter().any(|c| c.is_rotation());
            let mut pos = Vec::with_capacity(if has_pos { self.frame_count } else { 0 });
            let mut rot: Vec<Quat> = Vec::with_capacity(if has_rot { self.frame_count } else { 0 });
            for f in 0..self.frame_count {
                let (t, q) = self.local_f64(ji, f);
                if has_pos {
                    pos.push(t.as_vec3());
                }
                if has_rot {
                    let mut q = q.as_quat();
                    if let Some(prev) = rot.last() {
                        if prev.dot(q) < 0.0 {
                            q = -q;
                        }
                    }
                    rot.push(q);
                }
            }
            if has_pos {
                translations.push(Vec3Track::new(
                    &format!("BVH joint '{}' translation", j.name),
                    ji as u32,
                    Interpolation::Linear,
                    times.clone(),
                    pos,
                    1,
                )?);
            }
            if has_rot {
                rotations.push(RotationTrack::new_rotation(
                    &format!("BVH joint '{}' rotation", j.name),
                    ji as u32,
                    Interpolation::Linear,
                    times.clone(),
                    rot,
                )?);
            }
        }
        let mut clip = Clip::new(name, translations, rotations, Vec::new(), Vec::new());
        clip.frame_rate_hz = Some(self.frame_rate_hz() as f32);
        Ok(clip)
    }

    /// Rest-pose translation of every joint as `Vec3` (file units).
    #[must_use]
    pub fn offsets(&self) -> Vec<Vec3> {
        self.joints
            .iter()
            .map(|j| DVec3::from_array(j.offset).as_vec3())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 1 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 0 1 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3 0 0 0 0 0 90\n1 2 3 90 0 0 0 0 0\n";

    #[test]
    fn parses_a_small_file() {
        let b = parse(SMALL).unwrap();
        assert_eq!(b.joints.len(), 3);
        assert_eq!(b.joints[2].name, "Spine/EndSite");
        assert_eq!(b.channel_count, 9);
        assert_eq!(b.frame_count, 2);
        assert_eq!(b.joints[1].first_column, 6);
        let (t, q) = b.local_f64(1, 0);
        assert_eq!(t, DVec3::new(0.0, 1.0, 0.0));
        assert!(q.angle_between(DQuat::from_rotation_y(90f64.to_radians())) < 1e-7);
        let (t, q) = b.local_f64(0, 1);
        assert_eq!(t, DVec3::new(1.0, 2.0, 3.0));
        assert!(q.angle_between(DQuat::from_rotation_z(90f64.to_radians())) < 1e-7);
        let m = b.to_model("small").unwrap();
        assert_eq!(m.clips[0].translations.len(), 1);
        assert_eq!(m.clips[0].rotations.len(), 2);
        assert_eq!(m.clips[0].duration, 0.5);
    }

    #[test]
    fn crlf_tabs_and_brace_on_name_line() {
        let text = SMALL
            .replace('\n', " \t\r\n")
            .replace("JOINT Spine \t\r\n  {", "JOINT Spine {");
        let b = parse(&text).unwrap();
        assert_eq!(b.joints.len(), 3);
        assert_eq!(b.frame_count, 2);
    }
}
