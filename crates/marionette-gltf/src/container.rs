//! The file container: GLB chunks or plain JSON, and the buffers it refers to.

use crate::error::GltfError;
use base64::Engine;
use std::path::Path;

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// The JSON text and, for GLB, the binary chunk.
pub struct Container<'a> {
    pub json: &'a [u8],
    pub bin: Option<&'a [u8]>,
}

fn read_u32(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a `.glb` into its chunks, or takes the whole input as JSON.
pub fn split(bytes: &[u8]) -> Result<Container<'_>, GltfError> {
    if !bytes.starts_with(GLB_MAGIC) {
        return Ok(Container {
            json: bytes,
            bin: None,
        });
    }
    let bad = |m: String| GltfError::Container(m);
    if bytes.len() < 20 {
        return Err(bad(format!(
            "file is {} bytes, shorter than the 20-byte GLB header (truncated?)",
            bytes.len()
        )));
    }
    let version = read_u32(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(bad(format!("GLB version {version}, expected 2")));
    }
    let declared = read_u32(bytes, 8).unwrap_or(0) as usize;
    if declared > bytes.len() {
        return Err(bad(format!(
            "header declares {declared} bytes but the file has {} (truncated?)",
            bytes.len()
        )));
    }
    let data = &bytes[..declared];
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    let mut index = 0;
    while at < data.len() {
        let (Some(len), Some(kind)) = (read_u32(data, at), read_u32(data, at + 4)) else {
            return Err(bad(format!("chunk {index} header at byte {at} is cut off")));
        };
        let start = at + 8;
        let end = start
            .checked_add(len as usize)
            .filter(|&e| e <= data.len())
            .ok_or_else(|| {
                bad(format!(
                    "chunk {index} at byte {at} declares {len} bytes, past the end of the file (truncated?)"
                ))
            })?;
        match (index, kind) {
            (0, CHUNK_JSON) => json = Some(&data[start..end]),
            (0, _) => {
                return Err(bad(format!(
                    "first chunk has type {kind:#x}, expected JSON"
                )))
            }
            (1, CHUNK_BIN) => bin = Some(&data[start..end]),
            _ => {} // Unknown chunks are skipped, as the spec allows.
        }
        at = end;
        index += 1;
    }
    let json = json.ok_or_else(|| bad("no JSON chunk".into()))?;
    Ok(Container { json, bin })
}

/// Loads the bytes of every buffer: the GLB binary chunk, `data:` URIs or external files.
pub fn load_buffers(
    root: &gltf::json::Root,
    bin: Option<&[u8]>,
    base_dir: Option<&Path>,
    asset_root: Option<&Path>,
) -> Result<Vec<Vec<u8>>, GltfError> {
    let mut out = Vec::with_capacity(root.buffers.len());
    for (index, buffer) in root.buffers.iter().enumerate() {
        let declared = buffer.byte_length.0 as usize;
        let bad = |reason: String| GltfError::Buffer { index, reason };
        let data = match buffer.uri.as_deref() {
            None => {
                if index != 0 {
                    return Err(bad("has no uri and is not the GLB binary buffer".into()));
                }
                bin.ok_or_else(|| bad("has no uri and the file has no GLB binary chunk".into()))?
                    .to_vec()
            }
            Some(uri) if uri.starts_with("data:") => {
                let comma = uri
                    .find(',')
                    .ok_or_else(|| bad("data URI without a comma".into()))?;
                if !uri[..comma].ends_with(";base64") {
                    return Err(bad("data URI is not base64".into()));
                }
                base64::engine::general_purpose::STANDARD
                    .decode(&uri[comma + 1..])
                    .map_err(|e| bad(format!("data URI: {e}")))?
            }
            Some(uri) => {
                let base = base_dir.ok_or_else(|| {
                    bad(format!(
                        "refers to external file '{uri}' but no base folder is known"
                    ))
                })?;
                read_external(base, asset_root.unwrap_or(base), uri, declared as u64, true)
                    .map_err(|e| bad(e.to_string()))?
            }
        };
        if data.len() < declared {
            return Err(bad(format!(
                "declares {declared} bytes but holds {} (truncated?)",
                data.len()
            )));
        }
        out.push(data);
    }
    Ok(out)
}

/// Largest file read for an external image (no `byteLength` bounds it): 256 MiB.
pub const MAX_EXTERNAL_IMAGE_BYTES: u64 = 256 << 20;

/// Deepest JSON nesting accepted at all (deeper input is refused before parsing).
pub const MAX_JSON_DEPTH: usize = 10_000;
/// Containers nested deeper than this are replaced by `null` before parsing: no part of the
/// glTF schema the importer reads is nested more than a dozen levels, so only `extras` and
/// unknown extensions can be that deep, and neither is read. This keeps serde_json's
/// recursion limit (128) and the stack out of reach of valid but deep files.
const KEEP_JSON_DEPTH: usize = 64;

/// Why an external file was refused or could not be read (the message names the URI).
#[derive(Debug)]
pub struct ExternalError(pub String);

impl std::fmt::Display for ExternalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Reads an external file named by `uri` (relative, percent-encoded) under `base`, only if
/// it is a regular file inside `root` once symlinks are resolved. At most `limit` bytes are
/// read: exactly `limit` when `exact` (a buffer's `byteLength`; the file must hold at least
/// that many), otherwise the whole file, which must not be larger than `limit`.
pub fn read_external(
    base: &Path,
    root: &Path,
    uri: &str,
    limit: u64,
    exact: bool,
) -> Result<Vec<u8>, ExternalError> {
    use std::io::Read;
    let refuse = |why: &str| ExternalError(format!("external file '{uri}' refused: {why}"));
    let scheme_end = uri.find(|c: char| !(c.is_ascii_alphanumeric() || "+-.".contains(c)));
    if let Some(i) = scheme_end {
        if i > 0 && uri.as_bytes()[i] == b':' {
            return Err(refuse("URI schemes other than data: are not allowed (only relative paths inside the asset's folder)"));
        }
    }
    let decoded =
        percent_decode(uri).ok_or_else(|| refuse("the percent-decoded path is not UTF-8"))?;
    if decoded.contains('\\') || decoded.contains('\0') {
        return Err(refuse("backslashes and NUL are not allowed in paths"));
    }
    let rel = Path::new(&decoded);
    if rel.is_absolute() || decoded.starts_with('/') {
        return Err(refuse("absolute paths are not allowed"));
    }
    // `..` may step out of the asset's folder only when the caller named a wider root
    // (`--asset-root`); the resolved path must still lie inside that root (checked below).
    let wider_root = root != base;
    if rel.components().any(|c| match c {
        std::path::Component::Normal(_) | std::path::Component::CurDir => false,
        std::path::Component::ParentDir => !wider_root,
        _ => true,
    }) {
        return Err(refuse(
            "'..' is not allowed (the file must be inside the asset's folder)",
        ));
    }
    let path = base.join(rel);
    let io = |e: std::io::Error| ExternalError(format!("{}: {e}", path.display()));
    let canonical = path.canonicalize().map_err(io)?;
    let canonical_root = root
        .canonicalize()
        .map_err(|e| ExternalError(format!("asset folder {}: {e}", root.display())))?;
    if !canonical.starts_with(&canonical_root) {
        return Err(refuse(&format!(
            "it resolves to {}, outside the asset folder {} (symlink?)",
            canonical.display(),
            canonical_root.display()
        )));
    }
    // Check before opening: opening a FIFO for reading would block.
    let meta = std::fs::metadata(&canonical).map_err(io)?;
    if !meta.is_file() {
        return Err(refuse(
            "not a regular file (device, FIFO, socket or folder)",
        ));
    }
    let file = std::fs::File::open(&canonical).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(refuse("not a regular file"));
    }
    let len = meta.len();
    let want = if exact {
        if len < limit {
            return Err(ExternalError(format!(
                "{}: declares {limit} bytes but the file has {len} (truncated?)",
                path.display()
            )));
        }
        limit
    } else {
        if len > limit {
            return Err(refuse(&format!(
                "{len} bytes, more than the limit of {limit}"
            )));
        }
        len
    };
    let want_usize = usize::try_from(want).map_err(|_| refuse("too large for this machine"))?;
    let mut out = Vec::new();
    out.try_reserve_exact(want_usize)
        .map_err(|_| refuse(&format!("cannot allocate {want} bytes")))?;
    file.take(want).read_to_end(&mut out).map_err(io)?;
    if out.len() as u64 != want {
        return Err(ExternalError(format!(
            "{}: the file shrank while being read ({} of {want} bytes)",
            path.display(),
            out.len()
        )));
    }
    Ok(out)
}

/// Parses glTF JSON into a value: nesting deeper than [`MAX_JSON_DEPTH`] is refused, and
/// containers deeper than `KEEP_JSON_DEPTH` (only `extras` or unknown extensions can be)
/// are replaced by `null`, so valid files with deep `extras` load.
pub fn parse_value(json: &[u8]) -> Result<serde_json::Value, GltfError> {
    let stripped = strip_deep(json)?;
    serde_json::from_slice(&stripped).map_err(|e| GltfError::Json(e.to_string()))
}

fn strip_deep(json: &[u8]) -> Result<std::borrow::Cow<'_, [u8]>, GltfError> {
    // One pass without allocating: the maximum depth.
    let mut depth = 0usize;
    let mut max = 0usize;
    let (mut in_str, mut esc) = (false, false);
    for &b in json {
        if in_str {
            if esc {
                esc = false;
            } else if b == b'\\' {
                esc = true;
            } else if b == b'"' {
                in_str = false;
            }
            continue;
        }
        match b {
            b'"' => in_str = true,
            b'{' | b'[' => {
                depth += 1;
                max = max.max(depth);
                if depth > MAX_JSON_DEPTH {
                    return Err(GltfError::Json(format!(
                        "nested more than {MAX_JSON_DEPTH} levels deep"
                    )));
                }
            }
            b'}' | b']' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    if max <= KEEP_JSON_DEPTH {
        return Ok(std::borrow::Cow::Borrowed(json));
    }
    let mut out = Vec::with_capacity(json.len());
    depth = 0;
    (in_str, esc) = (false, false);
    for &b in json {
        let skipping = depth > KEEP_JSON_DEPTH;
        if in_str {
            if esc {
                esc = false;
            } else if b == b'\\' {
                esc = true;
            } else if b == b'"' {
                in_str = false;
            }
            if !skipping {
                out.push(b);
            }
            continue;
        }
        match b {
            b'"' => in_str = true,
            b'{' | b'[' => {
                depth += 1;
                if depth == KEEP_JSON_DEPTH + 1 {
                    out.extend_from_slice(b"null");
                }
                if depth > KEEP_JSON_DEPTH {
                    continue;
                }
            }
            b'}' | b']' => {
                let was = depth;
                depth = depth.saturating_sub(1);
                if was > KEEP_JSON_DEPTH {
                    continue;
                }
            }
            _ => {}
        }
        if !skipping {
            out.push(b);
        }
    }
    Ok(std::borrow::Cow::Owned(out))
}

/// Decodes every `%XX`; `None` when the result is not UTF-8.
fn percent_decode(uri: &str) -> Option<String> {
    let hex = |b: u8| (b as char).to_digit(16).map(|d| d as u8);
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push(h * 16 + l);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8(out).ok()
}
