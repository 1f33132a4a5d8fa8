//! One-line errors that name the file and line.

use std::ops::Range;

/// Why a file was refused: `FILE:LINE: message` (line 0 when no place is known).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct ScriptError {
    /// The file's label (as the caller named it).
    pub file: String,
    /// 1-based line (0: the file as a whole).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// A file's text and label, to turn byte spans into lines.
#[derive(Clone, Copy)]
pub(crate) struct Source<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

impl Source<'_> {
    /// The 1-based line of byte `offset`.
    pub fn line(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    /// An error at `span` (its first line).
    pub fn error(&self, span: &Range<usize>, message: impl Into<String>) -> ScriptError {
        ScriptError {
            file: self.file.to_string(),
            line: self.line(span.start),
            message: one_line(&message.into()),
        }
    }

    /// A TOML syntax or schema error.
    pub fn toml(&self, e: &toml::de::Error) -> ScriptError {
        ScriptError {
            file: self.file.to_string(),
            line: e.span().map_or(0, |s| self.line(s.start)),
            message: one_line(e.message()),
        }
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
