//! A state that is a nested machine: entering it enters the machine's entry, its own
//! transitions run inside, the outer transitions leave from any of its states, and the
//! output names the inner state as `Outer/Inner` — at any depth (`Outer/Middle/Inner`).

mod common;
use common::{assets, run};

const GRAPH: &str = r#"parameters = [
    { name = "fight", type = "bool", default = false },
    { name = "jab", type = "trigger" },
]

[[layer]]
name = "base"
entry = "Idle"

[[layer.state]]
name = "Idle"
motion = "Idle"

[[layer.state]]
name = "Combat"
machine = "combat"

[[layer.transition]]
from = "Idle"
to = "Combat"
when = ["fight"]
duration = 0.2

[[layer.transition]]
from = "Combat"
to = "Idle"
when = ["!fight"]
duration = 0.3

[[machine]]
name = "combat"
entry = "Guard"

[[machine.state]]
name = "Guard"
motion = "Standing"

[[machine.state]]
name = "Jab"
motion = "Punch"
loop = "once"

[[machine.transition]]
from = "Guard"
to = "Jab"
when = ["jab"]
duration = 0.1

[[machine.transition]]
from = "Jab"
to = "Guard"
exit_time = 0.9
duration = 0.2
"#;

fn states(
    name: &str,
    graph: &str,
    inputs: &str,
    times: &[&str],
) -> Result<Vec<serde_json::Value>, String> {
    let dir = std::env::temp_dir().join(format!("marionette-nested-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (g, i) = (
        dir.join(format!("{name}.toml")),
        dir.join(format!("{name}.inputs.toml")),
    );
    std::fs::write(&g, graph).unwrap();
    std::fs::write(&i, inputs).unwrap();
    let robot = assets().join("gltf/RobotExpressive.glb");
    let mut args = vec![
        "sample",
        robot.to_str().unwrap(),
        "--graph",
        g.to_str().unwrap(),
        "--inputs",
        i.to_str().unwrap(),
        "--json",
    ];
    for t in times {
        args.push("--time");
        args.push(t);
    }
    let (code, out, err) = run(&args);
    if code != 0 {
        return Err(err);
    }
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    Ok(v["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["states"][0].clone())
        .collect())
}

#[test]
fn a_nested_machine_runs_inside_its_state() {
    let inputs = "[[input]]\ntime = 0.5\nfight = true\n\n[[input]]\ntime = 1.0\njab = true\n\n[[input]]\ntime = 2.5\nfight = false\n";
    let s = states(
        "nested",
        GRAPH,
        inputs,
        &["0.6", "0.9", "1.05", "2.0", "2.6", "3.0"],
    )
    .unwrap();
    assert_eq!(s[0]["state"], "Idle");
    assert_eq!(s[0]["transition"]["to"], "Combat/Guard");
    assert_eq!(s[1]["state"], "Combat/Guard");
    assert_eq!(s[2]["transition"]["to"], "Combat/Jab");
    // Jab (0.83 s) returns to Guard at its exit time; the outer transition then leaves.
    assert_eq!(s[3]["state"], "Combat/Guard");
    assert_eq!(s[4]["state"], "Combat/Guard");
    assert_eq!(s[4]["transition"]["to"], "Idle");
    assert_eq!(s[5]["state"], "Idle");
}

#[test]
fn a_missing_nested_machine_is_an_error_with_its_line() {
    let g = GRAPH.replace("machine = \"combat\"", "machine = \"brawl\"");
    let err = states("missing", &g, "", &["1"]).unwrap_err();
    assert!(
        err.contains("missing.toml:16: layer 'base' state 'Combat': no [[machine]] 'brawl'"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1);
}

/// Two levels: `Combat` is machine `combat` (as in [`GRAPH`]), whose state `Attack` is
/// machine `attack`.
fn deep() -> String {
    let layers = &GRAPH[..GRAPH.find("[[machine]]").unwrap()];
    format!("{layers}{DEEP_MACHINES}")
}

const DEEP_MACHINES: &str = r#"[[machine]]
name = "combat"
entry = "Guard"

[[machine.state]]
name = "Guard"
motion = "Standing"

[[machine.state]]
name = "Attack"
machine = "attack"

[[machine.transition]]
from = "Guard"
to = "Attack"
when = ["jab"]
duration = 0.1

[[machine]]
name = "attack"
entry = "Jab"

[[machine.state]]
name = "Jab"
motion = "Punch"
loop = "once"

[[machine.state]]
name = "Taunt"
motion = "ThumbsUp"

[[machine.transition]]
from = "Jab"
to = "Taunt"
exit_time = 0.9
duration = 0.1
"#;

#[test]
fn machines_nest_two_levels_deep() {
    let inputs = "[[input]]\ntime = 0.5\nfight = true\n\n[[input]]\ntime = 1.0\njab = true\n\n[[input]]\ntime = 3.0\nfight = false\n";
    let s = states(
        "deep",
        &deep(),
        inputs,
        &["0.6", "0.9", "1.05", "2.5", "3.05", "3.5"],
    )
    .unwrap();
    assert_eq!(s[0]["transition"]["to"], "Combat/Guard");
    assert_eq!(s[1]["state"], "Combat/Guard");
    // Entering `Attack` enters its entry, two levels down.
    assert_eq!(s[2]["transition"]["to"], "Combat/Attack/Jab");
    // The innermost machine's own transition ran (Jab's exit time, 0.9 of 0.83 s).
    assert_eq!(s[3]["state"], "Combat/Attack/Taunt");
    // The outermost transition leaves from the innermost state.
    assert_eq!(s[4]["state"], "Combat/Attack/Taunt");
    assert_eq!(s[4]["transition"]["to"], "Idle");
    assert_eq!(s[5]["state"], "Idle");
}

#[test]
fn a_machine_that_contains_itself_is_an_error_with_its_line() {
    let g = deep().replace("motion = \"ThumbsUp\"", "machine = \"combat\"");
    let err = states("cycle", &g, "", &["1"]).unwrap_err();
    assert!(
        err.contains(
            "cycle.toml:59: machine 'attack' state 'Taunt': machine 'combat' contains itself (combat → attack → combat)"
        ),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1);
}
