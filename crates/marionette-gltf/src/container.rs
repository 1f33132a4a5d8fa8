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
                let path = base.join(percent_decode(uri));
                std::fs::read(&path).map_err(|e| bad(format!("{}: {e}", path.display())))?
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

fn percent_decode(uri: &str) -> String {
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
    String::from_utf8_lossy(&out).into_owned()
}
