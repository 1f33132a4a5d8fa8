//! `--graph` and `--marker` without a browser: a page's parameter changes drive the
//! graph's run exactly as an inputs file does under `marionette-script` (the same joint
//! matrices, bit for bit), the recorded inputs read back as that file, the states and
//! transition progress are the graph's, bad changes and bad files are one-line errors,
//! sync markers are listed as the core's `SyncMarkers` order and check them, and a graph's
//! marker-synced transition enters its target at the marker phase they give (without
//! them, the animator falls back to the plain phase).

use marionette_script::{CharacterGraph, GraphRun, Inputs};
use marionette_view::session::{Session, POSE_HEADER_BYTES};
use marionette_view::{LoadError, MarkerSpec, ViewAsset};
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

fn fox_graph() -> PathBuf {
    assets().join("graphs/fox_locomotion.toml")
}

fn fox_with_graph(inputs: Option<&Path>) -> Arc<ViewAsset> {
    let mut a = ViewAsset::open(&assets().join("gltf/Fox.glb"), None, &[]).expect("open");
    a.with_graph(&fox_graph(), inputs).expect("graph");
    Arc::new(a)
}

fn replies(session: &mut Session, message: &str) -> (Vec<serde_json::Value>, Option<Vec<u8>>) {
    let (r, frame) = session.handle(message);
    (
        r.iter().map(|r| serde_json::to_value(r).unwrap()).collect(),
        frame.map(<[u8]>::to_vec),
    )
}

fn ok(session: &mut Session, message: &str) -> serde_json::Value {
    let (r, _) = replies(session, message);
    assert_ne!(r[0]["type"], "error", "{message}: {}", r[0]);
    r[0].clone()
}

fn error(session: &mut Session, message: &str) -> String {
    let (r, _) = replies(session, message);
    assert_eq!(r[0]["type"], "error", "{message}: {}", r[0]);
    r[0]["message"].as_str().unwrap().to_string()
}

/// The graph reply and the joints' model matrices of the pose at `t`.
fn pose(session: &mut Session, t: f64) -> (serde_json::Value, Vec<f32>) {
    let (r, frame) = replies(session, &format!(r#"{{"op":"pose","t":{t}}}"#));
    let b = frame.expect("a pose frame");
    let u = |at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize;
    let (p, w, j) = (u(4), u(8), u(12));
    let start = POSE_HEADER_BYTES + 4 * (16 * p + w);
    let model = b[start..start + 4 * 16 * j]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(r[0]["type"], "graph", "{r:?}");
    (r[0].clone(), model)
}

/// The model matrices of an independent run of the graph under the inputs file `text`.
fn reference(text: &str, t: f64) -> (Vec<f32>, GraphRun) {
    let fox = marionette_gltf::load(assets().join("gltf/Fox.glb")).unwrap();
    let graph_text = std::fs::read_to_string(fox_graph()).unwrap();
    let graph = CharacterGraph::parse(
        "fox_locomotion.toml",
        &graph_text,
        &assets().join("graphs"),
        Arc::new(fox.model),
    )
    .unwrap();
    let inputs = Inputs::parse("inputs.toml", text, &graph.def).unwrap();
    let mut run = GraphRun::new(graph, inputs).unwrap();
    run.seek(t).unwrap();
    let model = run
        .animator()
        .model_matrices()
        .iter()
        .flat_map(|m| m.to_cols_array())
        .collect();
    (model, run)
}

#[test]
fn page_changes_play_as_the_inputs_file_they_record() {
    let mut s = Session::new(fox_with_graph(None));
    let configured = ok(&mut s, r#"{"op":"configure","clip":0}"#);
    assert_eq!(configured["cycle_secs"], 1.0, "no inputs: one second shown");
    let (g, _) = pose(&mut s, 0.5);
    assert_eq!(g["states"][0]["state"], "Idle");
    assert!(g["states"][0]["to"].is_null());
    assert_eq!(g["values"], serde_json::json!([0.0, 0.0]));

    // speed 2 at 1.0 s: Idle → Move over 0.3 s.
    let recorded = ok(
        &mut s,
        r#"{"op":"param","name":"speed","value":2.0,"t":1.0}"#,
    );
    let toml = recorded["inputs_toml"].as_str().unwrap();
    assert_eq!(toml, "[[input]]\ntime = 1.0\nspeed = 2.0\n\n");
    let (g, page) = pose(&mut s, 1.15);
    assert_eq!(g["states"][0]["state"], "Idle");
    assert_eq!(g["states"][0]["to"], "Move");
    let progress = g["states"][0]["progress"].as_f64().unwrap();
    assert!((progress - 0.5).abs() < 1e-5, "progress {progress}");
    assert_eq!(g["values"][0], 2.0);
    // The same pose as the inputs file, written by hand, played from 0 to 1.15 s.
    let (expected, run) = reference("[[input]]\ntime = 1.0\nspeed = 2.0\n", 1.15);
    assert_eq!(page, expected, "page and inputs file differ at 1.15 s");
    let status = run.statuses().next().unwrap();
    assert_eq!(status.transition.map(|t| t.0), Some(1));

    // Forward to 2 s (incremental updates) and back to 1.15 s (a fresh run): Move, then
    // the same pose again.
    let (g, at_two) = pose(&mut s, 2.0);
    assert_eq!(g["states"][0]["state"], "Move");
    let (two, _) = reference("[[input]]\ntime = 1.0\nspeed = 2.0\n", 2.0);
    let worst = at_two
        .iter()
        .zip(&two)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "stepped and direct runs differ by {worst} m");
    let (_, again) = pose(&mut s, 1.15);
    assert_eq!(again, expected);

    // A trigger at 2.0 s, then scrubbing back and changing speed at 0.5 s drops both.
    let r = ok(
        &mut s,
        r#"{"op":"param","name":"look","value":true,"t":2.0}"#,
    );
    assert!(r["inputs_toml"]
        .as_str()
        .unwrap()
        .ends_with("time = 2.0\nlook = true\n\n"));
    let (g, _) = pose(&mut s, 2.1);
    assert_eq!(g["states"][0]["to"], "Look");
    let r = ok(
        &mut s,
        r#"{"op":"param","name":"speed","value":0.25,"t":0.5}"#,
    );
    assert_eq!(r["inputs_toml"], "[[input]]\ntime = 0.5\nspeed = 0.25\n\n");
    let (g, _) = pose(&mut s, 2.1);
    assert_eq!(g["states"][0]["state"], "Move");
    assert!(g["states"][0]["to"].is_null());
}

#[test]
fn an_inputs_file_plays_first_and_sets_the_span() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("view-graph-inputs");
    std::fs::create_dir_all(&dir).unwrap();
    let inputs = dir.join("fox.inputs.toml");
    let text = "[[input]]\ntime = 0.5\nspeed = 3.0\nover = 1.0\n";
    std::fs::write(&inputs, text).unwrap();
    let mut s = Session::new(fox_with_graph(Some(&inputs)));
    let configured = ok(&mut s, r#"{"op":"configure","clip":0}"#);
    assert_eq!(configured["cycle_secs"], 1.5);
    let (g, page) = pose(&mut s, 1.0);
    let speed = g["values"][0].as_f64().unwrap();
    // Half-way up the ramp, as of the run's last 60 Hz step (3 / 60 below at most).
    assert!(
        speed <= 1.5 && speed > 1.5 - 3.0 / 60.0 - 1e-5,
        "half-way up the ramp: {speed}"
    );
    let (expected, _) = reference(text, 1.0);
    assert_eq!(page, expected);
    // The page's change comes after the file's entry, which it keeps.
    let r = ok(&mut s, r#"{"op":"param","name":"speed","value":0,"t":2.0}"#);
    assert_eq!(
        r["inputs_toml"],
        "[[input]]\ntime = 0.5\nspeed = 3.0\nover = 1.0\n\n[[input]]\ntime = 2.0\nspeed = 0.0\n\n"
    );
}

#[test]
fn the_sliders_span_conditions_and_blend_space_points() {
    let fox = fox_with_graph(None);
    let info = fox.description.graph.as_ref().unwrap();
    assert_eq!(info.machines[0].layer, "base");
    assert_eq!(info.machines[0].states, ["Idle", "Move", "Look"]);
    let speed = &info.params[0];
    assert_eq!((speed.kind, speed.min, speed.max), ("float", 0.0, 3.0));
    assert_eq!(info.params[1].kind, "trigger");
}

#[test]
fn bad_changes_are_refused_with_one_line() {
    let mut s = Session::new(fox_with_graph(None));
    ok(&mut s, r#"{"op":"configure","clip":0}"#);
    for (message, says) in [
        (
            r#"{"op":"param","name":"fly","value":1,"t":0}"#,
            "no parameter 'fly'",
        ),
        (
            r#"{"op":"param","name":"speed","value":true,"t":0}"#,
            "is a float",
        ),
        (
            r#"{"op":"param","name":"speed","value":"fast","t":0}"#,
            "not a number or a bool",
        ),
        (
            r#"{"op":"param","name":"look","value":2,"t":0}"#,
            "is a trigger",
        ),
        (
            r#"{"op":"param","name":"speed","value":1,"t":-1}"#,
            "must be in",
        ),
        (
            r#"{"op":"param","name":"speed","value":1e39,"t":0}"#,
            "finite",
        ),
        (r#"{"op":"param","name":"speed","t":0}"#, "malformed"),
        (
            r#"{"op":"configure","clip":0,"blend":{"clip":1,"weight":0.5}}"#,
            "no blend",
        ),
    ] {
        let e = error(&mut s, message);
        assert!(e.contains(says), "{message}: {e}");
        assert!(!e.contains('\n'), "{e}");
    }
    // Nothing was recorded.
    let r = ok(&mut s, r#"{"op":"param","name":"speed","value":1,"t":0}"#);
    assert_eq!(r["inputs_toml"], "[[input]]\ntime = 0.0\nspeed = 1.0\n\n");
    // Without a graph there is nothing to set.
    let plain = ViewAsset::open(&assets().join("gltf/Fox.glb"), None, &[]).unwrap();
    let mut s = Session::new(Arc::new(plain));
    ok(&mut s, r#"{"op":"configure","clip":0}"#);
    let e = error(&mut s, r#"{"op":"param","name":"speed","value":1,"t":0}"#);
    assert!(e.contains("--graph"), "{e}");
}

#[test]
fn bad_graph_files_name_the_file_and_line() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("view-graph-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let graph = dir.join("bad.toml");
    std::fs::write(
        &graph,
        "[[layer]]\nname = \"base\"\nentry = \"Idle\"\n\n[[layer.state]]\nname = \"Idle\"\nmotion = \"Sit\"\n",
    )
    .unwrap();
    let mut fox = ViewAsset::open(&assets().join("gltf/Fox.glb"), None, &[]).unwrap();
    let e = fox.with_graph(&graph, None).unwrap_err();
    assert!(matches!(e, LoadError::Graph(_)));
    let line = e.to_string();
    assert!(line.contains("bad.toml:7"), "{line}");
    assert!(line.contains("Sit"), "{line}");
    assert!(!line.contains('\n'), "{line}");
    let e = fox.with_graph(&dir.join("missing.toml"), None).unwrap_err();
    assert!(e.to_string().contains("missing.toml: cannot read"), "{e}");
    let inputs = dir.join("bad.inputs.toml");
    std::fs::write(&inputs, "[[input]]\ntime = 1.0\nsped = 2.0\n").unwrap();
    let e = fox.with_graph(&fox_graph(), Some(&inputs)).unwrap_err();
    assert!(e.to_string().contains("bad.inputs.toml:3"), "{e}");
    assert!(fox.graph.is_none());
}

fn markers(specs: &[&str]) -> Result<ViewAsset, LoadError> {
    let mut fox = ViewAsset::open(&assets().join("gltf/Fox.glb"), None, &[]).unwrap();
    let specs: Vec<MarkerSpec> = specs.iter().map(|s| s.parse().unwrap()).collect();
    fox.set_markers(&specs)?;
    Ok(fox)
}

#[test]
fn sync_markers_are_listed_in_the_order_the_core_keeps() {
    let fox = markers(&["Run:right@0.6", "2:left@0.05", "Walk:left@0.1"]).unwrap();
    let run = &fox.description.clips[2].markers;
    let listed: Vec<(&str, f64)> = run.iter().map(|m| (m.name.as_str(), m.time_secs)).collect();
    assert_eq!(listed, [("left", 0.05), ("right", 0.6)]);
    assert_eq!(fox.description.clips[1].markers.len(), 1);
    assert!(fox.description.clips[0].markers.is_empty());
    // The animator accepts them (a session's rig holds them).
    let mut s = Session::new(Arc::new(fox));
    ok(&mut s, r#"{"op":"configure","clip":2}"#);

    for (specs, says) in [
        (&["Walk:l@0.9"][..], "outside [0, 0.7083"),
        (&["Walk:l@0.1", "Walk:r@0.1"][..], "share the time"),
        (&["Trot:l@0.1"][..], "no clip 'Trot'"),
    ] {
        let e = markers(specs).err().expect("refused").to_string();
        assert!(e.starts_with("--marker: "), "{e}");
        assert!(e.contains(says), "{specs:?}: {e}");
    }
    for bad in ["Walk@0.1", "Walk:l@x", ":l@0.1"] {
        assert!(bad.parse::<MarkerSpec>().is_err(), "{bad}");
    }
}

#[test]
fn a_page_holds_a_bounded_number_of_inputs() {
    use marionette_view::graph::MAX_PAGE_INPUTS;
    let mut s = Session::new(fox_with_graph(None));
    ok(&mut s, r#"{"op":"configure","clip":0}"#);
    for i in 0..MAX_PAGE_INPUTS {
        let (r, _) = replies(
            &mut s,
            &format!(
                r#"{{"op":"param","name":"speed","value":1,"t":{}}}"#,
                i as f64 * 0.01
            ),
        );
        assert_eq!(r[0]["type"], "recorded");
    }
    let late = format!(
        r#"{{"op":"param","name":"speed","value":2,"t":{}}}"#,
        MAX_PAGE_INPUTS as f64
    );
    let e = error(&mut s, &late);
    assert!(e.contains("at most 4096 input entries"), "{e}");
    // The same time as the last entry merges into it; scrubbing back makes room.
    let last = (MAX_PAGE_INPUTS - 1) as f64 * 0.01;
    ok(
        &mut s,
        &format!(r#"{{"op":"param","name":"speed","value":2,"t":{last}}}"#),
    );
    let r = ok(
        &mut s,
        r#"{"op":"param","name":"speed","value":0,"t":0.005}"#,
    );
    let toml = r["inputs_toml"].as_str().unwrap();
    assert_eq!(toml.matches("[[input]]").count(), 2, "{toml}");
}

#[test]
fn marker_synced_transitions_of_a_graph_use_the_command_line_markers() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("view-graph-markers");
    std::fs::create_dir_all(&dir).unwrap();
    let graph = dir.join("gait.toml");
    std::fs::write(
        &graph,
        "parameters = [{ name = \"run\", type = \"bool\" }]\n\n\
         [[layer]]\nname = \"base\"\nentry = \"Walk\"\n\n\
         [[layer.state]]\nname = \"Walk\"\nmotion = \"Walk\"\n\n\
         [[layer.state]]\nname = \"Run\"\nmotion = \"Run\"\n\n\
         [[layer.transition]]\nfrom = \"Walk\"\nto = \"Run\"\nwhen = [\"run\"]\nduration = 0.2\nsync = \"markers\"\n",
    )
    .unwrap();
    let open = |markers: &[&str]| {
        let mut a = ViewAsset::open(&assets().join("gltf/Fox.glb"), None, &[]).unwrap();
        let specs: Vec<MarkerSpec> = markers.iter().map(|m| m.parse().unwrap()).collect();
        a.set_markers(&specs).unwrap();
        a.with_graph(&graph, None).unwrap();
        Arc::new(a)
    };
    // The bottom layer's normalized time (the pose frame's local field) once Run starts
    // at 0.3 s, with and without markers.
    let ratio_at = |asset: Arc<ViewAsset>, t: f64| {
        let mut s = Session::new(asset);
        ok(&mut s, r#"{"op":"configure","clip":0}"#);
        ok(
            &mut s,
            r#"{"op":"param","name":"run","value":true,"t":0.3}"#,
        );
        let (r, frame) = replies(&mut s, &format!(r#"{{"op":"pose","t":{t}}}"#));
        assert_eq!(r[0]["states"][0]["to"], "Run", "{r:?}");
        let b = frame.unwrap();
        f64::from_le_bytes(b[24..32].try_into().unwrap())
    };
    let with = ratio_at(
        open(&[
            "Walk:left@0.1",
            "Walk:right@0.45",
            "Run:left@0.05",
            "Run:right@0.6",
        ]),
        0.3,
    );
    // Run enters at Walk's marker phase: the core's SyncMarkers map 0.3 s of Walk there.
    let clips = &open(&[]).model.clips;
    let (walk_d, run_d) = (f64::from(clips[1].duration), f64::from(clips[2].duration));
    let walk =
        marionette_core::SyncMarkers::new(walk_d, &[("left", 0.1), ("right", 0.45)]).unwrap();
    let run = marionette_core::SyncMarkers::new(run_d, &[("left", 0.05), ("right", 0.6)]).unwrap();
    let expected = run.local_secs(walk.marker_phase(0.3)) / run_d;
    eprintln!("Run enters at ratio {with:.6} with markers, {expected:.6} expected");
    assert!((with - expected).abs() < 1e-4, "{with} vs {expected}");
    let without = ratio_at(open(&[]), 0.3);
    eprintln!("without markers: {without:.6}");
    assert!(
        (without - expected).abs() > 0.05,
        "markers made no difference"
    );
}
