//! Graph evaluation allocates nothing: a counting allocator around 1,000 updates of a
//! machine whose transitions fire, chain, get interrupted and inertialize, with a 2D blend
//! space state, counting the updating thread's allocations (the test harness's own thread
//! may allocate at any moment).

mod common;

#[path = "../../marionette-gltf/tests/common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::mine;
use std::sync::Arc;

use glam::Vec2;
use marionette_core::animator::{Animator, LayerSpec, Play, Transition};
use marionette_core::graph::{
    BlendSpace2D, Compare, Condition, Drive, GraphDef, GraphInstance, MachineDef, ParamDef,
    ParamId, StateDef, TransitionDef,
};
use marionette_core::MotionId;

#[test]
fn graph_updates_allocate_nothing() {
    let mut rig = common::rig();
    let plane = rig
        .add_blend_space_2d(
            "plane",
            BlendSpace2D::freeform(&[
                (Vec2::new(0.0, 0.0), 0),
                (Vec2::new(1.0, 0.0), 1),
                (Vec2::new(0.0, 1.0), 2),
            ])
            .unwrap(),
        )
        .unwrap();
    let rig = Arc::new(rig);
    let p = ParamId;
    let state = |name: &str, motion, drive| StateDef {
        name: name.into(),
        motion,
        play: Play::default(),
        drive,
        layer_weight: None,
    };
    let m = MachineDef {
        name: "base".into(),
        layer: 0,
        states: vec![
            state("Plane", plane, Drive::Space2D(p(0), p(1))),
            state("B", MotionId(1), Drive::Fixed),
            state("C", MotionId(2), Drive::Fixed),
        ],
        transitions: vec![
            TransitionDef::new(Some(0), 1, Transition::cross_fade(0.2))
                .when(Condition::Trigger(p(2))),
            TransitionDef::new(Some(1), 2, Transition::cross_fade(0.2))
                .when(Condition::Trigger(p(2)))
                .priority(1),
            TransitionDef::new(Some(2), 0, Transition::inertialize(0.2)).exit_at(0.5),
            TransitionDef::new(Some(1), 0, Transition::cross_fade(0.0)).when(Condition::Float {
                param: p(0),
                compare: Compare::Greater,
                value: 0.9,
            }),
        ],
        entry: 0,
    };
    let params = vec![
        ParamDef::float("x", 0.2),
        ParamDef::float("y", 0.3),
        ParamDef::trigger("go"),
    ];
    let def = Arc::new(GraphDef::new(&rig, 1, params, vec![m]).unwrap());
    let mut a = Animator::new(rig, &[LayerSpec::base("base")]).unwrap();
    let mut g = GraphInstance::new(def, &mut a).unwrap();
    let frame = |g: &mut GraphInstance, a: &mut Animator, i: usize| {
        if i.is_multiple_of(7) {
            g.fire(p(2)).unwrap();
        }
        g.set_float(p(0), (i % 10) as f32 * 0.1).unwrap();
        g.set_float(p(1), (i % 13) as f32 * 0.05).unwrap();
        g.update(a, 1.0 / 60.0);
    };
    // Warm-up: the first inertialized transition sizes its buffers.
    for i in 0..200 {
        frame(&mut g, &mut a, i);
    }
    let before = mine();
    let mut transitions = 0;
    for i in 0..1000 {
        frame(&mut g, &mut a, i);
        transitions += g.events().iter().filter(|e| e.entered).count();
    }
    let n = mine() - before;
    assert!(transitions > 50, "only {transitions} transitions");
    assert_eq!(n, 0, "1,000 graph updates allocated {n} times");
}
