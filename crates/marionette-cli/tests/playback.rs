//! `marionette sample` playback options and `marionette events`, end to end.

use serde_json::Value;
use std::path::PathBuf;

mod common;
use common::run;

fn fox() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/gltf/Fox.glb")
        .display()
        .to_string()
}

fn sample(extra: &[&str]) -> Value {
    let f = fox();
    let mut args = vec!["sample", f.as_str(), "--json"];
    args.extend_from_slice(extra);
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

fn nodes(v: &Value, sample: usize) -> Vec<Value> {
    v["samples"][sample]["nodes"].as_array().unwrap().clone()
}

fn close(a: &Value, b: &Value, key: &str, eps: f64) -> bool {
    let (a, b) = (a[key].as_array().unwrap(), b[key].as_array().unwrap());
    a.iter()
        .zip(b)
        .all(|(x, y)| (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < eps)
}

#[test]
fn repeat_shows_the_first_pose_at_the_loop_boundary() {
    let d = 0.708_333_3;
    let looped = sample(&[
        "--clip",
        "Walk",
        "--loop",
        "repeat",
        "--time",
        &format!("{}", 3.0 * d),
    ]);
    let first = sample(&["--clip", "Walk", "--time", "0"]);
    for (a, b) in nodes(&looped, 0).iter().zip(nodes(&first, 0).iter()) {
        assert!(close(a, b, "translation", 1e-3), "{a} vs {b}");
    }
    // Without --loop the default is once: the time clamps to the clip.
    let once = sample(&["--clip", "Walk", "--time", "5"]);
    let end = sample(&["--clip", "Walk", "--time", "0.7083333"]);
    assert_eq!(nodes(&once, 0), nodes(&end, 0));
}

#[test]
fn rate_and_start_map_global_time() {
    let fast = sample(&[
        "--clip", "Run", "--rate", "2", "--start", "1", "--time", "1.25",
    ]);
    let local = sample(&["--clip", "Run", "--time", "0.5"]);
    for (a, b) in nodes(&fast, 0).iter().zip(nodes(&local, 0).iter()) {
        assert!(close(a, b, "rotation", 1e-5));
    }
    let reverse = sample(&["--clip", "Run", "--rate", "-1", "--time", "0.15833333"]);
    let at = sample(&["--clip", "Run", "--time", "1.0"]);
    for (a, b) in nodes(&reverse, 0).iter().zip(nodes(&at, 0).iter()) {
        assert!(close(a, b, "rotation", 1e-3));
    }
}

#[test]
fn blend_weights_and_shape() {
    let v = sample(&[
        "--clip", "Walk", "--blend", "Run:0.5", "--sync", "phase", "--loop", "repeat", "--time",
        "0.3", "--time", "2.0",
    ]);
    assert_eq!(v["samples"].as_array().unwrap().len(), 2);
    assert!(
        v["samples"][0]["nodes"][0]["world"]
            .as_array()
            .unwrap()
            .len()
            == 16
    );
    // Weight 0 on the blended clip is the base clip exactly.
    let zero = sample(&["--clip", "Walk:1", "--blend", "Run:0", "--time", "0.3"]);
    let walk = sample(&["--clip", "Walk", "--time", "0.3"]);
    assert_eq!(nodes(&zero, 0), nodes(&walk, 0));
    // A masked blend leaves joints outside the subtree alone (the root is outside).
    let masked = sample(&[
        "--clip",
        "Walk:1",
        "--blend",
        "Survey:1",
        "--mask",
        "b_Neck_04",
        "--time",
        "0.3",
    ]);
    let m = nodes(&masked, 0);
    let w = nodes(&walk, 0);
    let root = m.iter().position(|n| n["name"] == "b_Root_00").unwrap();
    assert_eq!(m[root], w[root]);
}

#[test]
fn events_lists_crossings_with_global_times() {
    let f = fox();
    let (code, out, err) = run(&[
        "events",
        &f,
        "--clip",
        "Walk",
        "--event",
        "left@0.1",
        "--event",
        "right@0.45",
        "--from",
        "0",
        "--to",
        "1.6",
        "--loop",
        "repeat",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let names: Vec<&str> = v["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["left", "right", "left", "right", "left"]);
    let g = v["events"][2]["global_time"].as_f64().unwrap();
    assert!((g - (0.708_333_3 + 0.1)).abs() < 1e-5, "{g}");
}

#[test]
fn bad_input_is_one_line_and_exit_1() {
    let f = fox();
    for (args, needle) in [
        (
            vec![
                "sample",
                f.as_str(),
                "--clip",
                "Walk",
                "--rate",
                "NaN",
                "--time",
                "0",
            ],
            "--rate",
        ),
        (
            vec![
                "sample",
                f.as_str(),
                "--clip",
                "Walk",
                "--blend",
                "Fly:0.5",
                "--time",
                "0",
            ],
            "Fly",
        ),
        (
            vec![
                "sample",
                f.as_str(),
                "--clip",
                "Walk",
                "--blend",
                "Run:abc",
                "--time",
                "0",
            ],
            "abc",
        ),
        (
            vec![
                "sample",
                f.as_str(),
                "--clip",
                "Walk",
                "--blend",
                "Run:0.5",
                "--mask",
                "tail",
                "--time",
                "0",
            ],
            "tail",
        ),
        (
            vec![
                "sample",
                f.as_str(),
                "--clip",
                "Walk",
                "--loop",
                "sideways",
                "--time",
                "0",
            ],
            "sideways",
        ),
        (
            vec!["sample", f.as_str(), "--clip", "Walk", "--time", "inf"],
            "inf",
        ),
        (
            vec![
                "events",
                f.as_str(),
                "--clip",
                "Walk",
                "--event",
                "x@9",
                "--from",
                "0",
                "--to",
                "1",
            ],
            "x",
        ),
        (
            vec![
                "events",
                f.as_str(),
                "--clip",
                "Walk",
                "--event",
                "x",
                "--from",
                "0",
                "--to",
                "1",
            ],
            "NAME@SECONDS",
        ),
        (
            vec![
                "events",
                f.as_str(),
                "--clip",
                "Nope",
                "--event",
                "x@0",
                "--from",
                "0",
                "--to",
                "1",
            ],
            "Nope",
        ),
    ] {
        let (code, out, err) = run(&args);
        assert_eq!(code, 1, "{args:?}: {out} {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// `sample --root-motion`: for every sample, the accumulated motion applied to the root
/// joint with the motion removed gives back the joint as plain `sample` shows it (CMU
/// 131_03, a walk that travels); bad joints and decreasing times are one-line errors.
#[test]
fn root_motion_plus_remaining_pose_is_the_plain_pose() {
    let bvh = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/bvh/131_03.bvh")
        .display()
        .to_string();
    let times = ["0", "1.5", "4.25", "9.175"];
    let json = |extra: &[&str]| -> Value {
        let mut args = vec!["sample", bvh.as_str(), "--clip", "0", "--json"];
        for t in &times {
            args.extend_from_slice(&["--time", t]);
        }
        args.extend_from_slice(extra);
        let (code, out, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let plain = json(&[]);
    let moved = json(&["--root-motion", "Hips"]);
    let hips = |v: &Value, s: usize| -> [f64; 3] {
        let n = &v["samples"][s]["nodes"][0];
        assert_eq!(n["name"], "Hips");
        let w = &n["world"];
        [12, 13, 14].map(|i| w[i].as_f64().unwrap())
    };
    let vec3 = |v: &Value| -> [f64; 3] { [0, 1, 2].map(|i| v[i].as_f64().unwrap()) };
    let mut travelled = 0.0f64;
    for s in 0..times.len() {
        let rm = &moved["samples"][s]["root_motion"];
        let t = vec3(&rm["accumulated_translation"]);
        let q: Vec<f64> = (0..4)
            .map(|i| rm["accumulated_rotation"][i].as_f64().unwrap())
            .collect();
        let q = glam::DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
        let back = q * glam::DVec3::from(hips(&moved, s)) + glam::DVec3::from(t);
        let want = glam::DVec3::from(hips(&plain, s));
        assert!(
            (back - want).length() < 1e-3,
            "sample {s}: {back} vs {want}"
        );
        travelled = travelled.max(glam::DVec3::from(t).length());
    }
    // The first sample is the reference; the walk travels tens of units.
    assert_eq!(
        vec3(&moved["samples"][0]["root_motion"]["delta_translation"]),
        [0.0; 3]
    );
    assert!(travelled > 20.0, "{travelled}");
    for (extra, needle) in [
        (
            vec!["--root-motion", "NoSuchJoint"],
            "no joint 'NoSuchJoint'",
        ),
        (
            vec!["--root-motion", "Hips", "--time", "0.5"],
            "must not decrease",
        ),
    ] {
        let mut args = vec!["sample", bvh.as_str(), "--clip", "0", "--time", "1"];
        args.extend_from_slice(&extra);
        let (code, _, err) = run(&args);
        assert_eq!(code, 1);
        assert!(err.lines().count() == 1 && err.contains(needle), "{err}");
    }
}
