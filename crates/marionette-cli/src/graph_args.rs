//! `--graph G.toml --inputs I.toml` of `marionette sample` and `render`: a character graph
//! (state machines, blend spaces; `docs/GRAPHS.md`) played under timed inputs by the core
//! animator, through `marionette-script`'s [`GraphRun`].

use std::path::{Path, PathBuf};

use crate::load::{load, Asset};
use crate::sample::{print_samples, Output, SampleArgs};
use clap::Args;
use marionette_script::{CharacterGraph, GraphRun, Inputs};
use serde::Serialize;

/// The graph options (flattened into the playback options).
#[derive(Args, Default)]
pub struct GraphArgs {
    /// A character graph (TOML, see docs/GRAPHS.md) instead of --clip and the playback
    /// options: its state machines drive the layers; --time is global time since spawn.
    #[arg(long, value_name = "G.toml")]
    pub graph: Option<PathBuf>,
    /// Timed parameter changes and triggers for --graph (TOML, see docs/GRAPHS.md).
    #[arg(long, value_name = "I.toml", requires = "graph")]
    pub inputs: Option<PathBuf>,
}

/// A layer's state in a sample.
#[derive(Serialize)]
pub struct StateOut {
    pub layer: String,
    pub state: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transition: Option<TransitionOut>,
}

/// The transition in flight.
#[derive(Serialize)]
pub struct TransitionOut {
    pub to: String,
    pub progress: f32,
}

fn read(path: &Path) -> Result<(String, String), String> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{shown}: cannot read ({})", crate::load::io_reason(&e)))?;
    Ok((shown, text))
}

/// Reads the graph (against `asset`) and the inputs (none: no input).
pub fn load_run(graph: &Path, inputs: Option<&Path>, asset: &Asset) -> Result<GraphRun, String> {
    let (shown, text) = read(graph)?;
    let folder = graph.parent().unwrap_or(Path::new("."));
    let g = CharacterGraph::parse(&shown, &text, folder, asset.model.clone())
        .map_err(|e| e.to_string())?;
    let inputs = match inputs {
        Some(path) => {
            let (shown, text) = read(path)?;
            Inputs::parse(&shown, &text, &g.def).map_err(|e| e.to_string())?
        }
        None => Inputs::default(),
    };
    GraphRun::new(g, inputs)
}

/// Each layer's state and transition in flight now.
pub fn states(run: &GraphRun) -> Vec<StateOut> {
    let def = &run.graph().def;
    run.statuses()
        .zip(def.machines())
        .map(|(s, m)| StateOut {
            layer: m.name.clone(),
            state: m.states[s.state].name.clone(),
            transition: s.transition.map(|(to, progress)| TransitionOut {
                to: m.states[to].name.clone(),
                progress,
            }),
        })
        .collect()
}

/// The flags `--graph` replaces.
pub fn refuse_with(given: &[&str]) -> Result<(), String> {
    if given.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "--graph cannot be combined with {} (the graph sets the clips and their playback)",
            given.join(", ")
        ))
    }
}

/// `marionette sample FILE --graph G.toml [--inputs I.toml] --time T…`.
pub fn sample(args: &SampleArgs, graph: &Path) -> Result<(), String> {
    let mut given =
        crate::timeline::playback_flags_given(args.clip.is_some(), &args.playback, "once");
    if args.timeline.is_some() {
        given.push("--timeline");
    }
    if args.root_motion.is_some() {
        given.push("--root-motion (set [root_motion] in the graph)");
    }
    refuse_with(&given)?;
    if let Some(t) = args.times.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
        return Err(format!(
            "--time {t} must be a finite number of seconds >= 0"
        ));
    }
    let asset = load(&args.file)?;
    let mut run = load_run(graph, args.playback.graph.inputs.as_deref(), &asset)?;
    let mut buffers = asset.model.pose_buffers();
    let mut samples = Vec::with_capacity(args.times.len());
    for &time in &args.times {
        run.seek(time)?;
        run.animator()
            .write_pose_buffers(&mut buffers)
            .map_err(|e| e.to_string())?;
        let mut sample = crate::sample::capture(&asset, time, &buffers)?;
        sample.states = Some(states(&run));
        samples.push(sample);
    }
    let out = Output {
        clip: None,
        samples,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
    } else {
        print_samples(&out.samples);
        for s in &out.samples {
            if let Some(states) = &s.states {
                let shown: Vec<String> = states
                    .iter()
                    .map(|st| match &st.transition {
                        Some(t) => {
                            format!("{}: {} -> {} ({:.2})", st.layer, st.state, t.to, t.progress)
                        }
                        None => format!("{}: {}", st.layer, st.state),
                    })
                    .collect();
                println!("t = {} s states: {}", s.time, shown.join(", "));
            }
        }
    }
    Ok(())
}

/// Seconds a graph render shows by default: one second past the last input.
pub fn default_span_secs(run: &GraphRun) -> f64 {
    run.inputs().end_secs() + 1.0
}
