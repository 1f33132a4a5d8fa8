//! The state-machine crowd of `marionette bench` (each character an animator and a graph:
//! 4 states, a freeform 2D blend space, a phase-synced fade into it in flight) beside the
//! two-clip crowd, timed in interleaved rounds: a target for `perf` and a quick ratio.
//!
//! `cargo run --release -p marionette-gltf --example state_machine_profile -- FILE [CHARACTERS] [THREADS] [ROUNDS] [sm|crowd|both]`

use std::sync::Arc;
use std::time::Instant;

use marionette_core::animator::{Animator, LayerSpec, Outputs, Rig};
use marionette_core::crowd::{Crowd, TwoClipState};
use marionette_core::graph::{crowd_graph, GraphInstance};
use rayon::prelude::*;

fn spread(i: usize) -> TwoClipState {
    TwoClipState {
        phase: (i as f32 * 0.618_034).fract(),
        weight: (i as f32 * 0.381_966 + 0.25).fract(),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "/work/ozzpeer/arnaud_walk_jog_crossarms.glb".into());
    let characters: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(10_000);
    let threads: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(2);
    let rounds: usize = args.get(4).and_then(|a| a.parse().ok()).unwrap_or(5);
    let which = args.get(5).cloned().unwrap_or_else(|| "both".into());
    let model = Arc::new(marionette_gltf::load(&file).unwrap().model);
    let (clip_a, clip_b) = (0usize, 1usize.min(model.clips.len() - 1));
    let mut rig = Rig::new(model.clone()).unwrap();
    // The graph `marionette bench` runs.
    let graph = crowd_graph(&mut rig, clip_a, clip_b).unwrap();
    let blend = rig
        .add_blend("crowd blend", &[(clip_a, 0.5), (clip_b, 0.5)], true)
        .unwrap();
    let rig = Arc::new(rig);
    let (x, y, go) = (graph.x, graph.y, graph.go);
    let def = Arc::new(graph.def);
    let layers = [LayerSpec::base("base")];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut chars: Vec<(Animator, GraphInstance)> = pool.install(|| {
        (0..characters)
            .into_par_iter()
            .map(|i| {
                let mut a =
                    Animator::with_outputs(rig.clone(), &layers, Outputs::PALETTES).unwrap();
                let mut g = GraphInstance::new(def.clone(), &mut a).unwrap();
                let s = spread(i);
                g.fire(go).unwrap();
                g.set_float(x, s.weight).unwrap();
                g.set_float(y, s.phase).unwrap();
                g.update(&mut a, 500.0 + f64::from(s.phase));
                (a, g)
            })
            .collect()
    });
    let states: Vec<TwoClipState> = (0..characters).map(spread).collect();
    let mut crowd = Crowd::two_clip(rig.clone(), blend, &states).unwrap();
    let prefetch = std::env::var_os("NO_PREFETCH").is_none();
    let dist: usize = std::env::var("PF_DIST")
        .ok()
        .and_then(|d| d.parse().ok())
        .unwrap_or(1);
    let mut k = 0usize;
    let mut sm_frame = |chars: &mut [(Animator, GraphInstance)]| {
        k += 1;
        chars.par_chunks_mut(64).for_each(|chunk| {
            for i in 0..chunk.len() {
                if prefetch {
                    if let Some((a, g)) = chunk.get(i + 2 * dist) {
                        a.prefetch();
                        g.prefetch();
                    }
                    if let Some((a, _)) = chunk.get(i + dist) {
                        a.prefetch_motions();
                    }
                }
                let (a, g) = &mut chunk[i];
                let wobble = ((k + i) % 16) as f32 / 16.0;
                let _ = g.set_float(x, wobble);
                g.update(a, 1.0 / 60.0);
            }
        });
    };
    let frames = (2_000_000 / characters.max(1)).clamp(5, 200);
    let (mut sm_ms, mut crowd_ms) = (Vec::new(), Vec::new());
    pool.install(|| {
        for r in 0..rounds {
            if which != "crowd" {
                let t: Vec<f64> = (0..frames)
                    .map(|_| {
                        let s = Instant::now();
                        sm_frame(&mut chars);
                        s.elapsed().as_secs_f64() * 1e3
                    })
                    .collect();
                sm_ms.push(median(t));
            }
            if which != "sm" {
                let t: Vec<f64> = (0..frames)
                    .map(|_| {
                        let s = Instant::now();
                        crowd.update(1.0 / 60.0);
                        s.elapsed().as_secs_f64() * 1e3
                    })
                    .collect();
                crowd_ms.push(median(t));
            }
            if !sm_ms.is_empty() && !crowd_ms.is_empty() {
                println!(
                    "round {r}: state machine {:.2} ms, two-clip crowd {:.2} ms, ratio {:.3}",
                    sm_ms[r],
                    crowd_ms[r],
                    sm_ms[r] / crowd_ms[r]
                );
            } else {
                println!("round {r}: {:?} {:?}", sm_ms.last(), crowd_ms.last());
            }
        }
    });
    let p = chars[7].0.palette(0);
    println!("check: palette[3] = {:?}", p[3.min(p.len() - 1)].w_axis);
}
