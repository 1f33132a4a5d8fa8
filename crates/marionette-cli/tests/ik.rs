//! `marionette sample --ik`: IK checked from outside on arnaud walking. The JSON reports
//! each spec in the order given with `reached` and `error`; the nodes show the corrected
//! pose (the ankle at the two-bone target within 1e-5 m, the head's +Z axis on the aim
//! target within 1e-4 rad, recomputed here from the printed world matrices); specs apply
//! in order (the aim sees the leg's correction: the head is not below the leg, so it
//! equals the aim alone); bad specs are one-line errors naming the spec.

mod common;
use common::{assets, run};
use serde_json::Value;

fn sample(extra: &[&str]) -> Value {
    sample_at(&["0", "0.15", "0.3"], extra)
}

fn sample_at(times: &[&str], extra: &[&str]) -> Value {
    let arnaud = assets().join("peer/arnaud.glb");
    let mut args = vec![
        "sample",
        arnaud.to_str().unwrap(),
        "--clip",
        "walk",
        "--json",
    ];
    for t in times {
        args.extend_from_slice(&["--time", t]);
    }
    args.extend_from_slice(extra);
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

fn world(sample: &Value, name: &str) -> [f64; 16] {
    let node = sample["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["name"] == name)
        .unwrap();
    let w: Vec<f64> = node["world"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    w.try_into().unwrap()
}

#[test]
fn sample_ik_reports_and_applies_each_spec_in_order() {
    let leg = "two-bone:LeftUpLeg,LeftLeg,LeftFoot@0.1,0.3,0.2,pole=0,0,1";
    let head = "aim:Head@0,1.6,2,forward=0,0,1,up=0,1,0";
    let out = sample(&["--ik", leg, "--ik", head]);
    let plain = sample(&[]);
    for (s, p) in out["samples"]
        .as_array()
        .unwrap()
        .iter()
        .zip(plain["samples"].as_array().unwrap())
    {
        let ik = s["ik"].as_array().unwrap();
        assert_eq!(ik.len(), 2);
        assert_eq!(ik[0]["spec"], leg);
        assert_eq!(ik[1]["spec"], head);
        assert_eq!(ik[0]["reached"], true);
        assert_eq!(ik[1]["reached"], true);
        assert!(ik[0]["error"].as_f64().unwrap() < 1e-5);
        // The ankle is where the leg was sent.
        let foot = world(s, "LeftFoot");
        let d =
            ((foot[12] - 0.1).powi(2) + (foot[13] - 0.3).powi(2) + (foot[14] - 0.2).powi(2)).sqrt();
        assert!(d < 1e-5, "ankle {d} m off");
        // The head's +Z points at the target.
        let h = world(s, "Head");
        let z = [h[8], h[9], h[10]];
        let to = [0.0 - h[12], 1.6 - h[13], 2.0 - h[14]];
        let dot = z[0] * to[0] + z[1] * to[1] + z[2] * to[2];
        let cross = [
            z[1] * to[2] - z[2] * to[1],
            z[2] * to[0] - z[0] * to[2],
            z[0] * to[1] - z[1] * to[0],
        ];
        let angle = (cross.iter().map(|c| c * c).sum::<f64>()).sqrt().atan2(dot);
        assert!(angle < 1e-4, "head off by {angle} rad");
        // Joints the specs do not move stay as sampled.
        assert_eq!(world(s, "RightFoot"), world(p, "RightFoot"));
        assert!(p.get("ik").is_none());
    }
    // FABRIK and CCD from outside (the walk moves on: targets within reach at 0.3 s).
    let arm = sample_at(
        &["0.3"],
        &[
            "--ik",
            "fabrik:LeftArm,LeftForeArm,Lefthand@0.5,1.2,0.3",
            "--ik",
            "ccd:RightArm,RightForeArm,RightHand@-0.5,1.2,0.3,iterations=64",
        ],
    );
    for s in arm["samples"].as_array().unwrap() {
        for ik in s["ik"].as_array().unwrap() {
            assert_eq!(ik["reached"], true, "{ik}");
            assert!(ik["error"].as_f64().unwrap() <= 1e-4);
        }
    }
    // Out of reach: not reached, the error is the distance left.
    let far = sample(&["--ik", "two-bone:LeftUpLeg,LeftLeg,LeftFoot@0,-5,0"]);
    let ik = &far["samples"][0]["ik"][0];
    assert_eq!(ik["reached"], false);
    assert!(ik["error"].as_f64().unwrap() > 4.0);
}

#[test]
fn bad_ik_specs_are_one_line_errors() {
    let arnaud = assets().join("peer/arnaud.glb");
    for (spec, expect) in [
        ("two-bone:LeftUpLeg,LeftLeg@0,0,0", "needs 3 joints"),
        ("two-bone:LeftUpLeg,Nope,LeftFoot@0,0,0", "no joint 'Nope'"),
        (
            "two-bone:LeftLeg,LeftUpLeg,LeftFoot@0,0,0",
            "is not a descendant",
        ),
        ("aim:Head@0,1", "needs 3 numbers"),
        ("aim:Head@0,1,x", "not a finite number"),
        ("aim:Head@0,1,2,forward=0,0", "forward needs 3 numbers"),
        ("aim:Head@0,1,2,colour=1", "unknown option 'colour'"),
        ("spin:Head@0,1,2", "unknown kind 'spin'"),
        ("Head@0,1,2", "expected KIND:JOINTS@X,Y,Z"),
        ("fabrik:LeftArm,Lefthand@0,1,0", "is not a child"),
    ] {
        let (code, out, err) = run(&[
            "sample",
            arnaud.to_str().unwrap(),
            "--time",
            "0",
            "--ik",
            spec,
        ]);
        assert_ne!(code, 0, "{spec}: {out}");
        assert!(err.contains(expect), "{spec}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{spec}: {err}");
    }
}
