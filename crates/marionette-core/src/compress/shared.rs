//! Bytes a compressed clip reads in place: a range of a buffer shared with whoever else
//! reads it (the container file's other clips, a memory map), never copied.

use std::ops::Range;
use std::sync::Arc;

/// Any immutable byte buffer that outlives the clips read from it: a `Vec<u8>`, a
/// `Box<[u8]>`, a memory-mapped file (`memmap2::Mmap` is `AsRef<[u8]>`), shared by `Arc`.
pub type SharedBytes = Arc<dyn AsRef<[u8]> + Send + Sync>;

/// A range of shared bytes (checked against the buffer when made).
#[derive(Clone)]
pub(crate) struct ByteRange {
    owner: SharedBytes,
    start: usize,
    len: usize,
}

impl ByteRange {
    /// `range` of `owner`, or `None` where it does not lie inside.
    pub(crate) fn new(owner: SharedBytes, range: Range<usize>) -> Option<ByteRange> {
        let total = (*owner).as_ref().len();
        (range.start <= range.end && range.end <= total).then(|| ByteRange {
            owner,
            start: range.start,
            len: range.end - range.start,
        })
    }

    /// Owned bytes, shared by nobody else.
    pub(crate) fn owned(bytes: Vec<u8>) -> ByteRange {
        let len = bytes.len();
        ByteRange {
            owner: Arc::new(bytes),
            start: 0,
            len,
        }
    }

    /// The bytes.
    #[inline]
    pub(crate) fn as_slice(&self) -> &[u8] {
        &(*self.owner).as_ref()[self.start..self.start + self.len]
    }
}

impl std::fmt::Debug for ByteRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ByteRange({}..{})", self.start, self.start + self.len)
    }
}
