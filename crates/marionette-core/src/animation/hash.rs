//! Stable 32-bit joint ids from names.
//!
//! The hash is **FNV-1a, 32-bit**, over the UTF-8 bytes of the name (offset basis
//! `0x811C9DC5`, prime `0x01000193`). It is stable across platforms, versions and runs, so
//! ids may be stored in files and compared between tools.

/// A joint's hashed name (FNV-1a 32 of its UTF-8 bytes). Not an index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JointId(pub u32);

impl JointId {
    /// Hashes `name` with 32-bit FNV-1a.
    #[must_use]
    pub const fn from_name(name: &str) -> Self {
        let bytes = name.as_bytes();
        let mut hash: u32 = 0x811C_9DC5;
        let mut i = 0;
        while i < bytes.len() {
            hash ^= bytes[i] as u32;
            hash = hash.wrapping_mul(0x0100_0193);
            i += 1;
        }
        JointId(hash)
    }
}

impl std::fmt::Display for JointId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#010x}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_published_fnv1a_vectors() {
        // Reference values of the FNV-1a 32-bit test suite.
        assert_eq!(JointId::from_name("").0, 0x811c_9dc5);
        assert_eq!(JointId::from_name("a").0, 0xe40c_292c);
        assert_eq!(JointId::from_name("foobar").0, 0xbf9c_f968);
    }
}
