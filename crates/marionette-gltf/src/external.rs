//! The external files a glTF names (`buffers[].uri`, `images[].uri`) and the policy that
//! reads them: relative paths inside the asset's folder, symlinks resolved, regular files
//! only. Shared with anything that serves an asset's files (a viewer).

pub use crate::container::{read_external, ExternalError};
use crate::error::GltfError;

/// The URIs of the external buffers and images of a `.glb` or `.gltf` file (as written,
/// percent-encoded; `data:` URIs left out), buffers first, each once.
pub fn external_uris(bytes: &[u8]) -> Result<Vec<String>, GltfError> {
    let container = crate::container::split(bytes)?;
    let json = crate::container::parse_value(container.json)?;
    let mut uris: Vec<String> = Vec::new();
    for list in ["buffers", "images"] {
        let Some(items) = json.get(list).and_then(|v| v.as_array()) else {
            continue;
        };
        for item in items {
            if let Some(uri) = item.get("uri").and_then(|u| u.as_str()) {
                if !uri.starts_with("data:") && !uris.iter().any(|u| u == uri) {
                    uris.push(uri.to_string());
                }
            }
        }
    }
    Ok(uris)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_external_buffers_and_images_once_without_data_uris() {
        let json = br#"{"asset":{"version":"2.0"},
            "buffers":[{"uri":"a.bin","byteLength":4},{"uri":"data:application/octet-stream;base64,AAAA","byteLength":3}],
            "images":[{"uri":"tex%20one.png"},{"uri":"a.bin"},{"bufferView":0}]}"#;
        assert_eq!(external_uris(json).unwrap(), vec!["a.bin", "tex%20one.png"]);
    }

    #[test]
    fn malformed_json_is_an_error() {
        assert!(external_uris(b"{not json").is_err());
    }
}
