//! The example graphs (`assets/graphs/*.toml` with their `.inputs.toml`): no pops — across
//! each example's inputs, stepped every 5 ms, no joint moves further in 5 ms than 1.5 × the
//! most any of the asset's clips moves it in 5 ms; the per-sample `"states"` output; and
//! the quick-time event's two branches from the command line.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use marionette_core::animator::{Animator, LayerSpec, Play};
use marionette_core::{LoopMode, MotionId};
use marionette_script::{graph::default_asset, CharacterGraph, GraphRun, Inputs};
use serde_json::Value;

mod common;
use common::{assets, run};

const STEP_SECS: f64 = 0.005;

fn examples() -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(assets().join("graphs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "toml")
                && !p.to_string_lossy().ends_with(".inputs.toml")
        })
        .collect();
    out.sort();
    assert!(out.len() >= 2, "{out:?}");
    out
}

fn inputs_of(graph: &Path) -> PathBuf {
    graph.with_extension("inputs.toml")
}

/// Joint positions (model space) of `a`.
fn positions(a: &Animator) -> Vec<glam::Vec3> {
    a.model_matrices()
        .iter()
        .map(|m| m.w_axis.truncate())
        .collect()
}

/// Per joint, the most any clip of `rig` moves it in 5 ms (each clip played once).
fn clip_limits(graph: &CharacterGraph, clips: usize) -> Vec<f32> {
    let mut most = vec![0.0f32; graph.rig.model().skeleton.joint_count()];
    for c in 0..clips {
        let mut a = Animator::new(graph.rig.clone(), &[LayerSpec::base("base")]).unwrap();
        let play = Play {
            loop_mode: LoopMode::Once,
            ..Play::default()
        };
        a.play(0, MotionId(c as u32), &play).unwrap();
        let d = f64::from(graph.rig.clip_duration(c));
        let mut prev = positions(&a);
        let mut t = 0.0;
        while t + STEP_SECS <= d + 1e-9 {
            a.update(STEP_SECS);
            t += STEP_SECS;
            let now = positions(&a);
            for (m, (p, q)) in most.iter_mut().zip(prev.iter().zip(&now)) {
                *m = m.max((*p - *q).length());
            }
            prev = now;
        }
    }
    most
}

fn load_graph(path: &Path) -> (CharacterGraph, Inputs, usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let shown = path.display().to_string();
    let folder = path.parent().unwrap();
    let asset = default_asset(&shown, &text, folder)
        .unwrap()
        .expect("asset");
    let model = Arc::new(marionette_gltf::load(&asset).unwrap().model);
    let clips = model.clips.len();
    let g = CharacterGraph::parse(&shown, &text, folder, model).unwrap();
    let itext = std::fs::read_to_string(inputs_of(path)).unwrap();
    let inputs = Inputs::parse(&inputs_of(path).display().to_string(), &itext, &g.def).unwrap();
    (g, inputs, clips)
}

/// Joints whose own clips move them at least this share of the fastest joint's 5 ms move
/// are also held to their own bound (an IK pole target that clips hold at different
/// constants moves in any transition between them, however smooth).
const MOVING_SHARE: f32 = 0.05;

#[test]
fn no_joint_pops_across_every_example() {
    for path in examples() {
        let (g, inputs, clips) = load_graph(&path);
        let limits = clip_limits(&g, clips);
        let fastest = limits.iter().copied().fold(0.0f32, f32::max);
        let end = inputs.end_secs() + 1.5;
        let mut run = GraphRun::new(g, inputs).unwrap();
        let mut prev = positions(run.animator());
        // (ratio, time, joint): against the fastest clip joint, and against the joint's own.
        let mut any = (0.0f32, 0.0, 0);
        let mut own = (0.0f32, 0.0, 0);
        let mut k = 1;
        while k as f64 * STEP_SECS <= end {
            let t = k as f64 * STEP_SECS;
            run.seek(t).unwrap();
            let now = positions(run.animator());
            for (j, (p, q)) in prev.iter().zip(&now).enumerate() {
                let moved = (*p - *q).length();
                if moved / fastest > any.0 {
                    any = (moved / fastest, t, j);
                }
                if limits[j] >= MOVING_SHARE * fastest && moved / limits[j] > own.0 {
                    own = (moved / limits[j], t, j);
                }
            }
            prev = now;
            k += 1;
        }
        eprintln!(
            "{}: largest 5 ms move / clips' largest = {:.3} (joint {}, {:.3} s); / the joint's own clips' = {:.3} (joint {}, {:.3} s)",
            path.display(),
            any.0, any.2, any.1, own.0, own.2, own.1
        );
        assert!(any.0 <= 1.5, "{}: {any:?}", path.display());
        assert!(own.0 <= 1.5, "{}: {own:?}", path.display());
    }
}

fn sample_json(graph: &Path, inputs: &Path, times: &[&str]) -> Value {
    let robot = assets().join("gltf/RobotExpressive.glb");
    let mut args = vec![
        "sample",
        robot.to_str().unwrap(),
        "--graph",
        graph.to_str().unwrap(),
        "--inputs",
        inputs.to_str().unwrap(),
        "--json",
    ];
    for t in times {
        args.push("--time");
        args.push(t);
    }
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

#[test]
fn samples_report_each_layers_state_and_transition() {
    let g = assets().join("graphs/robot_locomotion.toml");
    let v = sample_json(&g, &inputs_of(&g), &["1.0", "1.45", "3.15"]);
    let states = |i: usize| v["samples"][i]["states"].as_array().unwrap().clone();
    // 1.0 s: walking, nothing in flight.
    let s = states(0);
    assert_eq!(s.len(), 3);
    assert_eq!(
        s[0],
        serde_json::json!({"layer": "base", "state": "Locomotion"})
    );
    // 1.45 s: the punch (fired at 1.4, 0.1 s fade) is half-way in.
    let s = states(1);
    assert_eq!(s[1]["layer"], "upper");
    assert_eq!(s[1]["state"], "Rest");
    assert_eq!(s[1]["transition"]["to"], "Punch");
    let p = s[1]["transition"]["progress"].as_f64().unwrap();
    assert!((p - 0.5).abs() < 1e-4, "{p}");
    // 3.15 s: jumping (0.15 s inertialization from 3.1) and surprised (0.15 s fade).
    let s = states(2);
    assert_eq!(s[0]["transition"]["to"], "Jump");
    assert_eq!(s[2]["transition"]["to"], "Surprised");
    let p = s[0]["transition"]["progress"].as_f64().unwrap();
    assert!((p - 1.0 / 3.0).abs() < 1e-4, "{p}");
}

#[test]
fn quick_time_event_branches_from_the_command_line() {
    // The window is [2.0, 2.5) s (see the graph's header).
    let g = assets().join("graphs/qte.toml");
    let dir = std::env::temp_dir().join(format!("marionette-qte-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (press, expected) in [
        (1.9, "Failure"),
        (2.01, "Celebrate"),
        (2.3, "Celebrate"),
        (2.49, "Celebrate"),
        (2.51, "Failure"),
    ] {
        let inputs = dir.join(format!("press_{press}.inputs.toml"));
        std::fs::write(
            &inputs,
            format!("[[input]]\ntime = {press}\npress = true\n"),
        )
        .unwrap();
        let v = sample_json(&g, &inputs, &["4.5"]);
        let s = &v["samples"][0]["states"][0];
        assert_eq!(s["state"], expected, "press at {press}: {s}");
    }
}
