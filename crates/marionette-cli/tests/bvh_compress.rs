//! `.bvh` in `info`, and `marionette compress` on BVH takes and glTF files.

use std::process::Command;

mod common;
use common::assets;

fn marionette(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_marionette"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn info_reads_bvh() {
    let file = assets().join("bvh/131_01.bvh");
    let (ok, out, err) = marionette(&["info", file.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("BVH"), "{out}");
    assert!(out.contains("38"), "{out}");
}

#[test]
fn compress_json_reports_every_field_within_the_threshold() {
    let file = assets().join("bvh/131_01.bvh");
    let (ok, out, err) = marionette(&[
        "compress",
        file.to_str().unwrap(),
        "--units-per-cm",
        "0.177165",
        "--json",
    ]);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    for key in [
        "raw_bytes",
        "compressed_bytes",
        "ratio",
        "max_error_cm",
        "p99_error_cm",
        "seconds",
    ] {
        assert!(v[key].is_number(), "{key} missing: {v}");
    }
    assert!(v["max_error_cm"].as_f64().unwrap() <= 0.01, "{v}");
    assert!(v["ratio"].as_f64().unwrap() > 5.0, "{v}");
    assert!(v["compressed_bytes"].as_u64().unwrap() < v["raw_bytes"].as_u64().unwrap());
}

#[test]
fn compress_a_folder_in_parallel_with_one_table_and_out_files() {
    let dir = std::env::temp_dir().join(format!("marionette-compress-{}", std::process::id()));
    let (ok, out, err) = marionette(&[
        "compress",
        assets().join("bvh").to_str().unwrap(),
        "--error",
        "0.05",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.starts_with("file"), "{out}");
    assert!(out.contains("total: 5 clips"), "{out}");
    for stem in ["01_01", "131_01", "131_03", "pirouette", "scaled_131_01"] {
        let bytes = std::fs::read(dir.join(format!("{stem}.mcc"))).unwrap();
        let mcc = marionette_core::compress::CompressedAsset::from_bytes(&bytes).unwrap();
        assert_eq!(mcc.clips.len(), 1);
        assert_eq!(mcc.clips[0].clip.name(), stem);
        assert_eq!(mcc.clips[0].name, stem);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compress_gltf_clip_by_name_and_bad_input() {
    let file = assets().join("gltf/Fox.glb");
    let (ok, out, err) = marionette(&[
        "compress",
        file.to_str().unwrap(),
        "--clip",
        "Walk",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.lines().next().unwrap()).unwrap();
    assert_eq!(v["clip"], "Walk");
    assert!(v["max_error_cm"].as_f64().unwrap() <= 0.01, "{v}");
    let (ok, _, err) = marionette(&["compress", file.to_str().unwrap(), "--clip", "Nope"]);
    assert!(!ok);
    assert!(err.contains("no clip 'Nope'"), "{err}");
    let (ok, _, err) = marionette(&["compress", file.to_str().unwrap(), "--error", "0"]);
    assert!(!ok);
    assert!(err.contains("error_threshold_cm"), "{err}");
}

/// BVH does not say its unit: the default is guessed from the skeleton and printed — the
/// CMU takes in their inch / 0.45 unit, pirouette in centimetres, the metre-scale 131_01 in
/// metres — so the error bound means centimetres without a flag.
#[test]
fn bvh_units_are_guessed_and_reported() {
    let cases = [
        (assets().join("bvh/131_03.bvh"), "CMU units", 0.45 / 2.54),
        (assets().join("bvh/pirouette.bvh"), "centimetres", 1.0),
        (assets().join("bvh/scaled_131_01.bvh"), "metres", 0.01),
    ];
    for (file, unit, upc) in cases {
        let (ok, out, err) = marionette(&["compress", file.to_str().unwrap(), "--json"]);
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_str(out.lines().next().unwrap()).unwrap();
        assert!(v["units"].as_str().unwrap().starts_with(unit), "{v}");
        assert!(
            (v["units_per_cm"].as_f64().unwrap() - upc).abs() < 1e-6,
            "{v}"
        );
        assert!(v["max_error_cm"].as_f64().unwrap() <= 0.01, "{v}");
        // The table says it too.
        let (_, table, _) = marionette(&["compress", file.to_str().unwrap()]);
        assert!(
            table.contains(&format!("units of {}: {unit}", file.display())),
            "{table}"
        );
    }
}
