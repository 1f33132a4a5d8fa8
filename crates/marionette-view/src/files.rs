//! Which files `/files/NAME` serves: the opened file and the external buffers and images
//! it names, and nothing else. A name is looked up as written in the list (once
//! percent-decoded); anything not listed — `..`, absolute paths, other files of the
//! folder, encoded or doubly encoded variants — is not found. Listed files are read
//! through the glTF importer's external-file policy (relative, inside the asset's folder
//! once symlinks are resolved, regular files, size-limited), again at every request.

use std::path::{Path, PathBuf};

/// Largest file served, bytes (the importer's limit for an external image).
pub const MAX_SERVED_BYTES: u64 = marionette_gltf::MAX_EXTERNAL_IMAGE_BYTES;

/// The files one opened asset may serve.
#[derive(Clone, Debug, Default)]
pub struct FileSet {
    /// The asset's folder (external URIs resolve against it).
    base: PathBuf,
    /// The folder the files must lie in (`--asset-root`, or `base`).
    root: PathBuf,
    /// (URL name, URI relative to `base` as the glTF writes it).
    entries: Vec<(String, String)>,
}

/// Decodes `%XX` escapes once; `None` for bad escapes or text that is not UTF-8.
#[must_use]
pub fn percent_decode(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

impl FileSet {
    /// The opened file and, for glTF, the external files it names that the importer's
    /// policy accepts (relative to its folder, inside `asset_root` or that folder).
    #[must_use]
    pub fn for_asset(path: &Path, asset_root: Option<&Path>) -> FileSet {
        let base = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let root = asset_root.map_or_else(|| base.clone(), Path::to_path_buf);
        let mut set = FileSet {
            base,
            root,
            entries: Vec::new(),
        };
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
            return set;
        };
        set.entries.push((name.to_string(), name.to_string()));
        let is_gltf = matches!(
            path.extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase)
                .as_deref(),
            Some("gltf" | "glb")
        );
        if is_gltf {
            if let Ok(bytes) = std::fs::read(path) {
                for uri in marionette_gltf::external::external_uris(&bytes).unwrap_or_default() {
                    let Some(decoded) = percent_decode(&uri) else {
                        continue;
                    };
                    if set.read(&uri).is_ok() && !set.entries.iter().any(|e| e.0 == decoded) {
                        set.entries.push((decoded, uri));
                    }
                }
            }
        }
        set
    }

    /// Also serves `uri` (relative to the asset's folder), when the policy accepts it.
    pub fn add(&mut self, uri: &str) {
        if let Some(decoded) = percent_decode(uri) {
            if self.read(uri).is_ok() && !self.entries.iter().any(|e| e.0 == decoded) {
                self.entries.push((decoded, uri.to_string()));
            }
        }
    }

    /// The URL names served, the opened file first.
    #[must_use]
    pub fn names(&self) -> Vec<String> {
        self.entries.iter().map(|e| e.0.clone()).collect()
    }

    /// Reads the file served as `name` (already percent-decoded once); `None` when it is not
    /// one of the listed files or the policy now refuses it.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<Vec<u8>> {
        let (_, uri) = self.entries.iter().find(|e| e.0 == name)?;
        self.read(uri).ok()
    }

    fn read(&self, uri: &str) -> Result<Vec<u8>, marionette_gltf::external::ExternalError> {
        marionette_gltf::external::read_external(
            &self.base,
            &self.root,
            uri,
            MAX_SERVED_BYTES,
            false,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding_is_single_and_strict() {
        assert_eq!(percent_decode("a%20b").as_deref(), Some("a b"));
        assert_eq!(percent_decode("%252e").as_deref(), Some("%2e"));
        assert_eq!(percent_decode("%2"), None);
        assert_eq!(percent_decode("%zz"), None);
        assert_eq!(percent_decode("%ff"), None);
    }
}
