//! `bench --json` has the `"state_machine_crowd"` block, one row per `--characters` ×
//! `--threads` (shape only: timings are not tested).

mod common;
use common::{assets, run};

#[test]
fn bench_reports_the_state_machine_crowd() {
    let fox = assets().join("gltf/Fox.glb");
    let (code, out, err) = run(&[
        "bench",
        fox.to_str().unwrap(),
        "--characters",
        "3",
        "--characters",
        "5",
        "--threads",
        "1",
        "--distinct-clips",
        "2",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["state_machine_crowd"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, n) in rows.iter().zip([3, 5]) {
        assert_eq!(row["characters"], n);
        assert_eq!(row["threads"], 1);
        assert!(row["ms_per_frame"].as_f64().unwrap() > 0.0);
    }
}
