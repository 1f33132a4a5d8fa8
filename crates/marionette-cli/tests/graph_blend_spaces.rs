//! Blend spaces from graph files: freeform, gradient-band and polar gradient-band 2D spaces and a grid, at a point's parameter,
//! show that clip alone (phase-synced: the space's cycle is that clip's), as
//! `sample --clip` does.

mod common;
use common::{assets, run};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

fn worlds(v: &Value) -> Vec<f64> {
    v["samples"][0]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|n| {
            n["world"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
        })
        .collect()
}

fn graph_with(name: &str, motion: &str, x: f32, y: f32) -> std::path::PathBuf {
    let text = format!(
        r#"parameters = [
    {{ name = "x", type = "float", default = {x} }},
    {{ name = "y", type = "float", default = {y} }},
]

{motion}

[[layer]]
name = "base"
entry = "Move"

[[layer.state]]
name = "Move"
motion = "Plane"
"#
    );
    let dir = std::env::temp_dir().join(format!("marionette-spaces-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

const FREEFORM: &str = r#"[[motion]]
name = "Plane"
kind = "freeform"
parameters = ["x", "y"]
points = [
    { clip = "Idle", at = [0.0, 0.0] },
    { clip = "Walking", at = [0.0, 1.0] },
    { clip = "Running", at = [0.0, 3.0] },
    { clip = "Wave", at = [-1.0, 0.0] },
    { clip = "Punch", at = [1.0, 0.0] },
]"#;

const GRID: &str = r#"[[motion]]
name = "Plane"
kind = "grid"
parameters = ["x", "y"]
xs = [-1.0, 0.0, 1.0]
ys = [0.0, 1.0]
cells = ["Wave", "Idle", "Punch", "Yes", "Walking", "No"]"#;

#[test]
fn a_space_at_a_points_parameter_is_that_clip() {
    let robot = assets().join("gltf/RobotExpressive.glb");
    let robot = robot.to_str().unwrap();
    let band = FREEFORM.replace("\"freeform\"", "\"band\"");
    let polar = FREEFORM.replace("\"freeform\"", "\"polar_band\"");
    for (name, motion, x, y, clip) in [
        ("freeform_walk", FREEFORM, 0.0, 1.0, "Walking"),
        ("freeform_punch", FREEFORM, 1.0, 0.0, "Punch"),
        ("band_walk", &band, 0.0, 1.0, "Walking"),
        ("band_wave", &band, -1.0, 0.0, "Wave"),
        ("polar_run", &polar, 0.0, 3.0, "Running"),
        ("polar_idle", &polar, 0.0, 0.0, "Idle"),
        ("grid_walk", GRID, 0.0, 1.0, "Walking"),
        ("grid_no", GRID, 1.0, 1.0, "No"),
    ] {
        let g = graph_with(name, motion, x, y);
        for t in ["0.3", "1.7"] {
            let a = json(&[
                "sample",
                robot,
                "--graph",
                g.to_str().unwrap(),
                "--time",
                t,
                "--json",
            ]);
            let b = json(&[
                "sample", robot, "--clip", clip, "--loop", "repeat", "--time", t, "--json",
            ]);
            let (wa, wb) = (worlds(&a), worlds(&b));
            let worst = wa
                .iter()
                .zip(&wb)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-4, "{name} at {t}: {worst}");
        }
    }
}

#[test]
fn between_points_the_pose_is_neither_clip() {
    let robot = assets().join("gltf/RobotExpressive.glb");
    let robot = robot.to_str().unwrap();
    let g = graph_with("freeform_mid", FREEFORM, 0.5, 0.5);
    let a = json(&[
        "sample",
        robot,
        "--graph",
        g.to_str().unwrap(),
        "--time",
        "0.3",
        "--json",
    ]);
    for clip in ["Idle", "Walking", "Punch"] {
        let b = json(&[
            "sample", robot, "--clip", clip, "--loop", "repeat", "--time", "0.3", "--json",
        ]);
        let worst = worlds(&a)
            .iter()
            .zip(&worlds(&b))
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(worst > 1e-3, "{clip}: {worst}");
    }
}
