#![no_main]
use libfuzzer_sys::fuzz_target;
use marionette_core::Model;
use marionette_script::{CharacterGraph, GraphRun, Inputs};
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// RobotExpressive (the graph examples' asset), loaded once per process.
fn model() -> Arc<Model> {
    static MODEL: OnceLock<Arc<Model>> = OnceLock::new();
    MODEL
        .get_or_init(|| {
            let bytes = include_bytes!("../../assets/gltf/RobotExpressive.glb");
            Arc::new(marionette_gltf::load_slice(bytes, None).unwrap().model)
        })
        .clone()
}

// A graph file, then (after a NUL byte) an inputs file: parsed, validated, and a graph that
// passes is run through its inputs for two seconds of updates — state machines,
// transitions and blend spaces driven by whatever the file allows.
fuzz_target!(|data: &[u8]| {
    let (graph_bytes, inputs_bytes) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let (Ok(graph_text), Ok(inputs_text)) = (
        std::str::from_utf8(graph_bytes),
        std::str::from_utf8(inputs_bytes),
    ) else {
        return;
    };
    let Ok(graph) = CharacterGraph::parse("fuzz.toml", graph_text, Path::new("."), model()) else {
        return;
    };
    let Ok(inputs) = Inputs::parse("fuzz.inputs.toml", inputs_text, &graph.def) else {
        return;
    };
    if let Ok(mut run) = GraphRun::new(graph, inputs) {
        let _ = run.seek(2.0);
    }
});
