//! The Khronos glTF-Validator (npm `gltf-validator`, installed by `npm ci` in
//! `tools/gltf-validator`), run on exported files.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The validator's folder.
pub fn tool_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tools/gltf-validator")
}

/// One file's result: errors and the first error messages.
#[derive(Debug)]
pub struct Report {
    pub file: String,
    pub errors: i64,
    pub warnings: i64,
    pub messages: Vec<String>,
}

/// Validates `files`. `None` (with the reason printed) only when `node` or the validator's
/// packages (`npm ci` in `tools/gltf-validator`) are absent and the run is not CI
/// (`CI=true`); in CI either missing fails the test.
pub fn validate(files: &[&Path]) -> Option<Vec<Report>> {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let dir = tool_dir();
    let missing = if Command::new("node").arg("--version").output().is_err() {
        Some("`node` is not installed".to_string())
    } else if !dir.join("node_modules/gltf-validator").is_dir() {
        Some(format!(
            "the validator's packages are not installed (`npm ci` in {})",
            dir.display()
        ))
    } else {
        None
    };
    if let Some(reason) = missing {
        assert!(!ci, "CI=true but {reason}: the glTF-Validator cannot run");
        eprintln!("skipped: {reason}, so the Khronos glTF-Validator cannot run");
        return None;
    }
    let out = Command::new("node")
        .arg(dir.join("validate.js"))
        .args(files)
        .output()
        .expect("run node");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let reports: Vec<Report> = stdout
        .lines()
        .map(|line| {
            let v: serde_json::Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("validator output {line:?}: {e}"));
            Report {
                file: v["file"].as_str().unwrap_or_default().to_string(),
                errors: v["errors"].as_i64().unwrap_or(-1),
                warnings: v["warnings"].as_i64().unwrap_or(0),
                messages: v["messages"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|m| m.as_str().map(String::from))
                            .collect()
                    })
                    .unwrap_or_default(),
            }
        })
        .collect();
    assert_eq!(
        reports.len(),
        files.len(),
        "validator printed {} reports for {} files; stderr: {}",
        reports.len(),
        files.len(),
        String::from_utf8_lossy(&out.stderr)
    );
    Some(reports)
}

/// Asserts that every file passes with 0 errors.
pub fn assert_valid(files: &[&Path]) {
    let Some(reports) = validate(files) else {
        return;
    };
    for r in &reports {
        println!(
            "glTF-Validator: {} — {} errors, {} warnings",
            r.file, r.errors, r.warnings
        );
    }
    for r in &reports {
        assert_eq!(
            r.errors,
            0,
            "{}: {:?}",
            r.file,
            &r.messages[..r.messages.len().min(5)]
        );
    }
}
