//! Bad graph and inputs files: one test per rule, each a one-line error naming the file,
//! the line and the layer / state / transition, exit status 1.

mod common;
use common::{assets, run};

/// A valid graph; each test breaks one thing in it.
const BASE: &str = r#"parameters = [
    { name = "speed", type = "float" },
    { name = "jump", type = "trigger" },
]

[[layer]]
name = "base"
entry = "Idle"

[[layer.state]]
name = "Idle"
motion = "Idle"

[[layer.state]]
name = "Walk"
motion = "Walking"

[[layer.transition]]
from = "Idle"
to = "Walk"
when = ["speed > 0.5"]
duration = 0.2

[[layer.transition]]
from = "Walk"
to = "Idle"
when = ["speed < 0.5"]
duration = 0.2
"#;

const INPUTS: &str = "[[input]]\ntime = 0.5\nspeed = 1.0\n";

/// Runs `sample` on RobotExpressive with `graph` and `inputs` written to a scratch folder;
/// returns stderr after checking the exit status and that it is one line.
fn fails(name: &str, graph: &str, inputs: &str) -> String {
    let dir = std::env::temp_dir().join(format!("marionette-graph-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let g = dir.join(format!("{name}.toml"));
    let i = dir.join(format!("{name}.inputs.toml"));
    std::fs::write(&g, graph).unwrap();
    std::fs::write(&i, inputs).unwrap();
    let robot = assets().join("gltf/RobotExpressive.glb");
    let (code, out, err) = run(&[
        "sample",
        robot.to_str().unwrap(),
        "--graph",
        g.to_str().unwrap(),
        "--inputs",
        i.to_str().unwrap(),
        "--time",
        "1",
        "--json",
    ]);
    assert_eq!(code, 1, "{name}: exit {code}, stdout {out}");
    assert!(out.is_empty(), "{name}: printed {out}");
    assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
    err.trim_end().to_string()
}

/// `graph` with `from` replaced by `to` (once, checked).
fn with(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "{from}");
    BASE.replacen(from, to, 1)
}

fn graph_fails(name: &str, graph: &str, line: usize, fragment: &str) {
    let err = fails(name, graph, INPUTS);
    let at = format!("{name}.toml:{line}: ");
    assert!(
        err.starts_with("error: ") && err.contains(&at),
        "{name}: expected {at} in {err}"
    );
    assert!(
        err.contains(fragment),
        "{name}: expected '{fragment}' in {err}"
    );
}

#[test]
fn the_valid_base_runs() {
    let dir = std::env::temp_dir().join(format!("marionette-graph-ok-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (g, i) = (dir.join("ok.toml"), dir.join("ok.inputs.toml"));
    std::fs::write(&g, BASE).unwrap();
    std::fs::write(&i, INPUTS).unwrap();
    let robot = assets().join("gltf/RobotExpressive.glb");
    let (code, out, err) = run(&[
        "sample",
        robot.to_str().unwrap(),
        "--graph",
        g.to_str().unwrap(),
        "--inputs",
        i.to_str().unwrap(),
        "--time",
        "0.6",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let s = &v["samples"][0]["states"][0];
    assert_eq!(s["state"], "Idle");
    assert_eq!(s["transition"]["to"], "Walk");
    assert!(
        (s["transition"]["progress"].as_f64().unwrap() - 0.5).abs() < 1e-4,
        "{s}"
    );
}

#[test]
fn unknown_parameter_in_a_condition() {
    graph_fails(
        "unknown_param",
        &with(r#"when = ["speed > 0.5"]"#, r#"when = ["sped > 0.5"]"#),
        21,
        "layer 'base' transition Idle -> Walk: unknown parameter 'sped'",
    );
}

#[test]
fn parameter_of_the_wrong_type() {
    graph_fails(
        "wrong_type",
        &with(r#"when = ["speed > 0.5"]"#, r#"when = ["jump > 0.5"]"#),
        21,
        "parameter 'jump' is a trigger, not a float",
    );
}

#[test]
fn unreachable_state() {
    graph_fails(
        "unreachable",
        &format!("{BASE}\n[[layer.state]]\nname = \"Lonely\"\nmotion = \"Wave\"\n"),
        31,
        "layer 'base' state 'Lonely': unreachable from the entry state 'Idle'",
    );
}

#[test]
fn zero_duration_cycle() {
    let g = BASE.replace("duration = 0.2", "duration = 0.0");
    graph_fails("instant_cycle", &g, 25, "zero-duration transitions");
}

#[test]
fn unknown_state_in_a_transition() {
    graph_fails(
        "unknown_state",
        &with("to = \"Walk\"", "to = \"Run\""),
        20,
        "layer 'base': to 'Run' is not a state (states: Idle, Walk)",
    );
}

#[test]
fn unknown_entry_state() {
    graph_fails(
        "unknown_entry",
        &with("entry = \"Idle\"", "entry = \"Sleep\""),
        8,
        "layer 'base': entry 'Sleep' is not a state",
    );
}

#[test]
fn unknown_clip_or_motion() {
    graph_fails(
        "unknown_clip",
        &with("motion = \"Walking\"", "motion = \"Moonwalk\""),
        16,
        "layer 'base' state 'Walk': no clip 'Moonwalk'",
    );
}

#[test]
fn state_defined_twice() {
    graph_fails(
        "twice",
        &with("name = \"Walk\"", "name = \"Idle\""),
        15,
        "layer 'base' state 'Idle': defined twice",
    );
}

#[test]
fn parameter_defined_twice() {
    graph_fails(
        "param_twice",
        &with(
            r#"{ name = "jump", type = "trigger" }"#,
            r#"{ name = "speed", type = "trigger" }"#,
        ),
        3,
        "parameter 'speed' is defined twice",
    );
}

#[test]
fn negative_duration() {
    let g = BASE.replacen("duration = 0.2", "duration = -1.0", 1);
    graph_fails(
        "negative",
        &g,
        19,
        "layer 'base' transition Idle -> Walk: transition duration",
    );
}

#[test]
fn exit_time_not_positive() {
    graph_fails(
        "exit_zero",
        &with("duration = 0.2\n", "duration = 0.2\nexit_time = 0.0\n"),
        19,
        "exit time 0 must be finite and > 0",
    );
}

#[test]
fn bad_mask_joint() {
    graph_fails(
        "mask",
        &with("entry = \"Idle\"", "entry = \"Idle\"\nmask = \"Tail\""),
        9,
        "layer 'base': mask: no joint 'Tail'",
    );
}

#[test]
fn unknown_key() {
    graph_fails(
        "unknown_key",
        &with("duration = 0.2\n", "duration = 0.2\nblend_time = 1.0\n"),
        23,
        "unknown field `blend_time`",
    );
}

#[test]
fn toml_syntax_error() {
    graph_fails("syntax", &with("entry = \"Idle\"", "entry = Idle"), 8, "");
}

#[test]
fn inputs_with_an_unknown_parameter() {
    let err = fails(
        "inputs_param",
        BASE,
        "[[input]]\ntime = 0.5\n\n[[input]]\ntime = 1.0\nsprint = 2.0\n",
    );
    assert!(
        err.contains("inputs_param.inputs.toml:6: input 1 (time 1): unknown parameter 'sprint'"),
        "{err}"
    );
}

#[test]
fn inputs_out_of_order_or_of_the_wrong_type() {
    let err = fails(
        "inputs_order",
        BASE,
        "[[input]]\ntime = 1.0\n\n[[input]]\ntime = 0.5\n",
    );
    assert!(
        err.contains("inputs_order.inputs.toml:5: input 1: time 0.5 is before"),
        "{err}"
    );
    let err = fails("inputs_type", BASE, "[[input]]\ntime = 1.0\njump = 3\n");
    assert!(
        err.contains("inputs_type.inputs.toml:3: input 0 (time 1): 'jump' takes true"),
        "{err}"
    );
}

#[test]
fn a_time_past_what_a_run_plays_is_an_error_not_a_hang() {
    let dir = std::env::temp_dir().join(format!("marionette-graph-far-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let g = dir.join("far.toml");
    std::fs::write(&g, BASE).unwrap();
    let robot = assets().join("gltf/RobotExpressive.glb");
    let (code, _, err) = run(&[
        "sample",
        robot.to_str().unwrap(),
        "--graph",
        g.to_str().unwrap(),
        "--time",
        "1e12",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("a graph run plays up to 2500000 s"), "{err}");
}
