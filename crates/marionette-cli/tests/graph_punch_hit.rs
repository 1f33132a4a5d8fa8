//! The book's punch / hit reaction as two characters' machines on one master clock: the
//! player's punch fires `contact`; the NPC's `hit` trigger lands at the contact's global
//! time (its update split there), whatever the frame rate — exactly what replaying
//! `punch_hit_npc.inputs.toml` (hit at 0.75 s) gives.

use std::sync::Arc;

use marionette_core::graph::GraphInstance;
use marionette_core::{Animator, MasterClock};
use marionette_script::{graph::default_asset, CharacterGraph, GraphRun, Inputs};

mod common;
use common::assets;

fn graph(name: &str) -> (CharacterGraph, Inputs) {
    let path = assets().join("graphs").join(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let shown = path.display().to_string();
    let folder = path.parent().unwrap();
    let asset = default_asset(&shown, &text, folder).unwrap().unwrap();
    let model = Arc::new(marionette_gltf::load(&asset).unwrap().model);
    let g = CharacterGraph::parse(&shown, &text, folder, model).unwrap();
    let ipath = path.with_extension("inputs.toml");
    let itext = std::fs::read_to_string(&ipath).unwrap();
    let inputs = Inputs::parse(&ipath.display().to_string(), &itext, &g.def).unwrap();
    (g, inputs)
}

fn character(g: &CharacterGraph) -> (Animator, GraphInstance) {
    let mut a = Animator::new(g.rig.clone(), &g.layers).unwrap();
    let i = GraphInstance::new(g.def.clone(), &mut a).unwrap();
    (a, i)
}

#[test]
fn the_hit_lands_at_the_contacts_global_time_on_any_frame_rate() {
    let (player_g, player_inputs) = graph("punch_hit.toml");
    let (npc_g, npc_inputs) = graph("punch_hit_npc.toml");
    let punch_at = player_inputs.entries[0].time_secs;
    let punch = player_g.def.find_param("punch").unwrap();
    let hit = npc_g.def.find_param("hit").unwrap();
    for hz in [30.0, 24.0, 60.0, 7.0] {
        let dt = 1.0 / hz;
        let mut master = MasterClock::new();
        let (mut pa, mut pg) = character(&player_g);
        let (mut na, mut ng) = character(&npc_g);
        let mut replay = GraphRun::new(npc_g.clone(), npc_inputs.clone()).unwrap();
        let mut contact = None;
        let mut hit_entered = None;
        let mut pressed = false;
        while master.now_secs() < 2.5 {
            let t0 = master.now_secs();
            let t1 = master.advance(dt).unwrap();
            // The player: the press lands at its time (the frame split there).
            if !pressed && t1 >= punch_at {
                pg.update(&mut pa, punch_at - t0);
                pg.fire(punch).unwrap();
                pressed = true;
                pg.update(&mut pa, t1 - punch_at);
            } else {
                pg.update(&mut pa, t1 - t0);
            }
            let c = pa
                .events()
                .iter()
                .find(|e| pa.event_name(e) == "contact")
                .map(|e| pa.global_secs() - pa.time_secs() + e.time_secs);
            // The NPC, after the player: split at the contact's global time.
            match c {
                Some(tc) => {
                    contact = Some(tc);
                    ng.update(&mut na, tc - t0);
                    ng.fire(hit).unwrap();
                    ng.update(&mut na, t1 - tc);
                }
                None => ng.update(&mut na, t1 - t0),
            }
            if let Some(e) = ng.events().iter().find(|e| e.entered && e.state == 1) {
                hit_entered = Some(e.time_secs);
            }
            // The NPC replayed from its inputs file, same frames: the same pose.
            replay.seek(t1).unwrap();
            for (x, y) in na
                .model_matrices()
                .iter()
                .zip(replay.animator().model_matrices())
            {
                assert!(x.abs_diff_eq(*y, 1e-4), "{hz} Hz at {t1}: {x} vs {y}");
            }
        }
        let tc = contact.expect("contact fired");
        assert!((tc - 0.75).abs() < 1e-6, "{hz} Hz: contact at {tc}");
        let th = hit_entered.expect("hit");
        assert!(
            (th - tc).abs() < 1e-9,
            "{hz} Hz: hit at {th}, contact at {tc}"
        );
    }
}
