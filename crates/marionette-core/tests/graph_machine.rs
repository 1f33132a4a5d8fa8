//! State machines driving an animator: transitions fire at the update (and the instant)
//! their conditions or exit times say, triggers are consumed once, any-state transitions
//! and priorities order the choice, interrupted transitions stay continuous, and the
//! quick-time event takes the success branch exactly inside its window.

mod common;

use std::sync::Arc;

use marionette_core::animator::{Animator, LayerSpec, Play, Rig, Transition};
use marionette_core::graph::{
    Compare, Condition, Drive, GraphDef, GraphInstance, MachineDef, ParamDef, ParamId, StateDef,
    TransitionDef,
};
use marionette_core::MotionId;

fn state(name: &str, clip: u32, play: Play) -> StateDef {
    StateDef {
        name: name.into(),
        motion: MotionId(clip),
        play,
        drive: Drive::Fixed,
        layer_weight: None,
    }
}

fn machine(states: Vec<StateDef>, transitions: Vec<TransitionDef>) -> MachineDef {
    MachineDef {
        name: "base".into(),
        layer: 0,
        states,
        transitions,
        entry: 0,
    }
}

struct Run {
    animator: Animator,
    graph: GraphInstance,
}

fn start(rig: Rig, params: Vec<ParamDef>, m: MachineDef) -> Run {
    let rig = Arc::new(rig);
    let def = Arc::new(GraphDef::new(&rig, 1, params, vec![m]).unwrap());
    let mut animator = Animator::new(rig, &[LayerSpec::base("base")]).unwrap();
    let graph = GraphInstance::new(def, &mut animator).unwrap();
    Run { animator, graph }
}

impl Run {
    fn step(&mut self, dt: f64) {
        self.graph.update(&mut self.animator, dt);
    }
    fn now(&self) -> f64 {
        self.animator.time_secs()
    }
    fn state(&self) -> usize {
        self.graph.status(0, self.now()).state
    }
    /// Time of the last "entered" event of `state` in the last update.
    fn entered_at(&self, state: usize) -> Option<f64> {
        self.graph
            .events()
            .iter()
            .rev()
            .find(|e| e.entered && usize::from(e.state) == state)
            .map(|e| e.time_secs)
    }
}

const P: fn(u16) -> ParamId = ParamId;

#[test]
fn exit_time_fires_at_its_instant_whatever_the_step() {
    // A (1 s, looping) → B at exit time 0.75, a cut. Steps of 1/7 s straddle 0.75.
    for dt in [1.0 / 7.0, 1.0 / 60.0, 0.3, 0.001] {
        let mut r = start(
            common::rig(),
            vec![],
            machine(
                vec![
                    state("A", 0, Play::default()),
                    state("B", 1, Play::default()),
                ],
                vec![TransitionDef::new(Some(0), 1, Transition::cross_fade(0.0)).exit_at(0.75)],
            ),
        );
        let mut fired_at = None;
        while r.now() < 2.0 && fired_at.is_none() {
            let before = r.now();
            r.step(dt);
            if let Some(t) = r.entered_at(1) {
                // The update that crosses 0.75 fires it, not the one before or after.
                assert!(before < 0.75 + 1e-9 && r.now() >= 0.75 - 1e-9, "dt {dt}");
                fired_at = Some(t);
            }
        }
        let t = fired_at.expect("fired");
        assert!((t - 0.75).abs() < 1e-6, "dt {dt}: fired at {t}");
        // B has played exactly since 0.75 (0.8 s clip): its normalized time says so.
        let expected = (r.now() - 0.75) / 0.8;
        assert!(
            (r.animator.motion_cycles(0) - expected).abs() < 1e-6,
            "dt {dt}: B at {} cycles, expected {expected}",
            r.animator.motion_cycles(0)
        );
        assert_eq!(r.state(), 1);
    }
}

#[test]
fn exit_time_below_one_repeats_each_cycle_above_one_once() {
    // A → B on exit 0.5 only while `go`; B → A at once when `go` is off.
    let params = vec![ParamDef::bool("go", false)];
    let go = Condition::Bool {
        param: P(0),
        value: true,
    };
    let mut r = start(
        common::rig(),
        params,
        machine(
            vec![
                state("A", 0, Play::default()),
                state("B", 1, Play::default()),
            ],
            vec![
                TransitionDef::new(Some(0), 1, Transition::cross_fade(0.0))
                    .exit_at(0.5)
                    .when(go),
                TransitionDef::new(Some(0), 1, Transition::cross_fade(0.0)).exit_at(2.25),
            ],
        ),
    );
    // 0.5 passes with `go` false: no transition; the next chance is 1.5 (if go) or 2.25.
    r.step(0.6);
    assert_eq!(r.state(), 0);
    r.graph.set_bool(P(0), true).unwrap();
    r.step(0.8); // to 1.4
    assert_eq!(r.state(), 0);
    r.step(0.2); // crosses 1.5
    assert!((r.entered_at(1).unwrap() - 1.5).abs() < 1e-6);
}

#[test]
fn conditions_fire_at_the_start_of_the_next_update() {
    let params = vec![ParamDef::float("speed", 0.0)];
    let mut r = start(
        common::rig(),
        params,
        machine(
            vec![
                state("A", 0, Play::default()),
                state("B", 1, Play::default()),
            ],
            vec![
                TransitionDef::new(Some(0), 1, Transition::cross_fade(0.2)).when(
                    Condition::Float {
                        param: P(0),
                        compare: Compare::Greater,
                        value: 0.5,
                    },
                ),
            ],
        ),
    );
    r.step(0.1);
    r.graph.set_float(P(0), 0.5).unwrap(); // not > 0.5
    r.step(0.1);
    assert_eq!(r.state(), 0);
    assert!(r.graph.status(0, r.now()).transition.is_none());
    r.graph.set_float(P(0), 0.51).unwrap();
    r.step(0.05);
    // Fired at 0.2, the update's start; a quarter of the 0.2 s fade has passed.
    assert!((r.entered_at(1).unwrap() - 0.2).abs() < 1e-9);
    let status = r.graph.status(0, r.now());
    assert_eq!(status.state, 0);
    let (to, progress) = status.transition.unwrap();
    assert_eq!(to, 1);
    assert!((progress - 0.25).abs() < 1e-5, "{progress}");
    // The fade completes at 0.4 exactly, and A exits then.
    r.step(0.2);
    assert_eq!(r.state(), 1);
    let exit = r.graph.events().iter().find(|e| !e.entered).unwrap();
    assert_eq!(exit.state, 0);
    assert!((exit.time_secs - 0.4).abs() < 1e-9);
}

#[test]
fn triggers_are_consumed_once_and_cleared_after_their_update() {
    // A → B and B → C both on `jump`, both cuts: one fire moves one step.
    let params = vec![ParamDef::trigger("jump"), ParamDef::bool("ready", false)];
    let jump = Condition::Trigger(P(0));
    let mut r = start(
        common::rig(),
        params,
        machine(
            vec![
                state("A", 0, Play::default()),
                state("B", 1, Play::default()),
                state("C", 2, Play::default()),
            ],
            vec![
                TransitionDef::new(Some(0), 1, Transition::cross_fade(0.0)).when(jump),
                TransitionDef::new(Some(1), 2, Transition::cross_fade(0.0))
                    .when(jump)
                    .when(Condition::Bool {
                        param: P(1),
                        value: true,
                    }),
            ],
        ),
    );
    r.graph.fire(P(0)).unwrap();
    r.graph.set_bool(P(1), true).unwrap();
    r.step(0.1);
    assert_eq!(r.state(), 1, "the trigger moved A → B only");
    r.step(0.1);
    assert_eq!(r.state(), 1, "and is gone");
    // Fired while B → C cannot fire (ready = false): cleared at the end of that update.
    r.graph.set_bool(P(1), false).unwrap();
    r.graph.fire(P(0)).unwrap();
    r.step(0.1);
    r.graph.set_bool(P(1), true).unwrap();
    r.step(0.1);
    assert_eq!(r.state(), 1, "a trigger does not wait for a later update");
    r.graph.fire(P(0)).unwrap();
    r.step(0.1);
    assert_eq!(r.state(), 2);
}

#[test]
fn any_state_and_priorities_order_the_choice() {
    let params = vec![ParamDef::bool("x", false)];
    let x = Condition::Bool {
        param: P(0),
        value: true,
    };
    let states = || {
        vec![
            state("A", 0, Play::default()),
            state("B", 1, Play::default()),
            state("C", 2, Play::default()),
        ]
    };
    let cut = || Transition::cross_fade(0.0);
    let cases: [(i32, i32, usize); 3] = [
        // (A → B priority, any → C priority, winner)
        (0, 1, 2),
        (2, 1, 1),
        (1, 1, 2), // ties: any-state first
    ];
    for (pb, pc, winner) in cases {
        let mut r = start(
            common::rig(),
            params.clone(),
            machine(
                states(),
                vec![
                    TransitionDef::new(Some(0), 1, cut()).when(x).priority(pb),
                    TransitionDef::new(None, 2, cut()).when(x).priority(pc),
                ],
            ),
        );
        r.graph.set_bool(P(0), true).unwrap();
        r.step(0.1);
        let first = r.graph.events().iter().find(|e| e.entered).unwrap();
        assert_eq!(usize::from(first.state), winner, "priorities {pb}, {pc}");
        // From B the any-state transition follows at once (instant chain); it does not
        // fire from its own target.
        assert_eq!(r.state(), 2, "priorities {pb}, {pc}");
        r.step(0.1);
        assert!(r.graph.events().is_empty());
    }
}

#[test]
fn only_higher_priorities_interrupt_a_transition_in_flight() {
    let params = vec![ParamDef::trigger("go"), ParamDef::trigger("stop")];
    let mk = |interruptible: bool| {
        let mut ab = TransitionDef::new(Some(0), 1, Transition::cross_fade(0.5))
            .when(Condition::Trigger(P(0)))
            .priority(1);
        ab.interruptible = interruptible;
        machine(
            vec![
                state("A", 0, Play::default()),
                state("B", 1, Play::default()),
                state("C", 2, Play::default()),
            ],
            vec![
                ab,
                // Same priority: waits for the fade to end.
                TransitionDef::new(Some(1), 0, Transition::cross_fade(0.3))
                    .when(Condition::Trigger(P(1)))
                    .priority(1),
                // Higher: interrupts.
                TransitionDef::new(None, 2, Transition::cross_fade(0.3))
                    .when(Condition::Trigger(P(1)))
                    .priority(0),
                TransitionDef::new(Some(1), 2, Transition::cross_fade(0.3))
                    .when(Condition::Trigger(P(0)))
                    .priority(5),
            ],
        )
    };
    let mut r = start(common::rig(), params.clone(), mk(true));
    r.graph.fire(P(0)).unwrap();
    r.step(0.1);
    assert_eq!(r.graph.status(0, r.now()).transition.unwrap().0, 1);
    r.graph.fire(P(1)).unwrap(); // B → A (priority 1) and any → C (0): neither interrupts
    r.step(0.1);
    assert_eq!(r.graph.status(0, r.now()).transition.unwrap().0, 1);
    r.graph.fire(P(0)).unwrap(); // B → C (priority 5) interrupts
    r.step(0.1);
    let s = r.graph.status(0, r.now());
    assert_eq!((s.state, s.transition.map(|t| t.0)), (1, Some(2)));
    // A exited when it was interrupted, at 0.2.
    let exit = r.graph.events().iter().find(|e| !e.entered).unwrap();
    assert_eq!((exit.state, exit.time_secs), (0, 0.2));

    let mut r = start(common::rig(), params, mk(false));
    r.graph.fire(P(0)).unwrap();
    r.step(0.1);
    r.graph.fire(P(0)).unwrap();
    r.step(0.1);
    assert_eq!(
        r.graph.status(0, r.now()).transition.unwrap().0,
        1,
        "not interruptible"
    );
}

/// Largest joint displacement between consecutive model poses.
fn largest_move(a: &[glam::Mat4], b: &[glam::Mat4]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.w_axis - y.w_axis).truncate().length())
        .fold(0.0, f32::max)
}

#[test]
fn an_interrupted_transition_is_continuous() {
    // The clips' own largest move per ms, each played alone.
    let rig = Arc::new(common::rig());
    let step = 0.001;
    let mut clip_max = 0.0f32;
    for c in 0..3 {
        let mut a = Animator::new(rig.clone(), &[LayerSpec::base("base")]).unwrap();
        a.play(0, MotionId(c), &Play::default()).unwrap();
        let mut prev = a.model_matrices().to_vec();
        for _ in 0..2000 {
            a.update(step);
            clip_max = clip_max.max(largest_move(&prev, a.model_matrices()));
            prev.copy_from_slice(a.model_matrices());
        }
    }
    // A → B (0.4 s) interrupted by → C (0.4 s) at 0.15 s, by → A (inertialized) at 0.3.
    let params = vec![
        ParamDef::trigger("b"),
        ParamDef::trigger("c"),
        ParamDef::trigger("a"),
    ];
    let m = machine(
        vec![
            state("A", 0, Play::default()),
            state("B", 1, Play::default()),
            state("C", 2, Play::default()),
        ],
        vec![
            TransitionDef::new(Some(0), 1, Transition::cross_fade(0.4))
                .when(Condition::Trigger(P(0))),
            TransitionDef::new(Some(1), 2, Transition::cross_fade(0.4))
                .when(Condition::Trigger(P(1)))
                .priority(1),
            TransitionDef::new(Some(2), 0, Transition::inertialize(0.4))
                .when(Condition::Trigger(P(2)))
                .priority(2),
        ],
    );
    let def = Arc::new(GraphDef::new(&rig, 1, params, vec![m]).unwrap());
    let mut a = Animator::new(rig.clone(), &[LayerSpec::base("base")]).unwrap();
    let mut g = GraphInstance::new(def, &mut a).unwrap();
    let mut prev = a.model_matrices().to_vec();
    let mut worst = 0.0f32;
    for i in 0..1500 {
        match i {
            300 => g.fire(P(0)).unwrap(),
            450 => g.fire(P(1)).unwrap(),
            600 => g.fire(P(2)).unwrap(),
            _ => {}
        }
        g.update(&mut a, step);
        worst = worst.max(largest_move(&prev, a.model_matrices()));
        prev.copy_from_slice(a.model_matrices());
    }
    assert_eq!(g.status(0, a.time_secs()).state, 0);
    assert!(
        worst <= 1.5 * clip_max,
        "largest move per ms {worst} vs the clips' {clip_max}"
    );
}

/// The quick-time event: Approach (1 s, once) → Window at its end; inside Window (0.5 s)
/// `press` goes to Success, else its end goes to Failure.
fn qte() -> (Rig, Vec<ParamDef>, MachineDef) {
    let cut = || Transition::cross_fade(0.0);
    let m = machine(
        vec![
            state("Approach", 0, Play::once()),
            state("Window", 3, Play::once()),
            state("Success", 4, Play::once()),
            state("Failure", 5, Play::once()),
        ],
        vec![
            TransitionDef::new(Some(0), 1, cut()).exit_at(1.0),
            TransitionDef::new(Some(1), 2, Transition::cross_fade(0.1))
                .when(Condition::Trigger(P(0)))
                .priority(1),
            TransitionDef::new(Some(1), 3, Transition::cross_fade(0.1)).exit_at(1.0),
        ],
    );
    (common::rig(), vec![ParamDef::trigger("press")], m)
}

#[test]
fn quick_time_event_succeeds_inside_the_window_start_included_end_excluded() {
    // The window is [1.0, 1.5) s: a press at 1.0 succeeds, at 1.5 the window has closed.
    for (press, success) in [
        (0.5, false),
        (0.999, false),
        (1.0, true),
        (1.25, true),
        (1.499, true),
        (1.5, false),
        (1.8, false),
    ] {
        let (rig, params, m) = qte();
        let mut r = start(rig, params, m);
        // Frames of 1/30 s, with the press landing exactly at its time.
        let mut pressed = false;
        while r.now() < 3.0 {
            let next = (r.now() + 1.0 / 30.0).min(3.0);
            if !pressed && next >= press {
                r.step(press - r.now());
                r.graph.fire(P(0)).unwrap();
                pressed = true;
                continue;
            }
            r.step(next - r.now());
        }
        let expected = if success { 2 } else { 3 };
        assert_eq!(r.state(), expected, "press at {press}");
    }
}

#[test]
fn bad_graphs_are_refused_with_the_place() {
    use marionette_core::graph::Place;
    let rig = common::rig();
    let cut = || Transition::cross_fade(0.0);
    let states = || {
        vec![
            state("A", 0, Play::default()),
            state("B", 1, Play::default()),
            state("C", 2, Play::default()),
        ]
    };
    let err =
        |params: Vec<ParamDef>, m: MachineDef| GraphDef::new(&rig, 1, params, vec![m]).unwrap_err();
    // Unreachable state.
    let e = err(
        vec![],
        machine(
            states(),
            vec![TransitionDef::new(Some(0), 1, cut()).exit_at(1.0)],
        ),
    );
    assert_eq!(
        e.place,
        Place::State {
            machine: 0,
            state: 2
        }
    );
    assert!(e.message.contains("'C': unreachable"), "{e}");
    // A cycle of instant transitions (A → B → A, conditions only).
    let b = Condition::Bool {
        param: P(0),
        value: true,
    };
    let e = err(
        vec![ParamDef::bool("x", false)],
        machine(
            states(),
            vec![
                TransitionDef::new(Some(0), 1, cut()).when(b),
                TransitionDef::new(Some(1), 0, cut()).when(b),
                TransitionDef::new(None, 2, Transition::cross_fade(0.2)),
            ],
        ),
    );
    assert!(
        e.message.contains("A -> B -> A") || e.message.contains("B -> A -> B"),
        "{e}"
    );
    // The same cycle with a trigger on one edge terminates: accepted.
    GraphDef::new(
        &rig,
        1,
        vec![ParamDef::bool("x", false), ParamDef::trigger("t")],
        vec![machine(
            states(),
            vec![
                TransitionDef::new(Some(0), 1, cut()).when(b),
                TransitionDef::new(Some(1), 0, cut()).when(Condition::Trigger(P(1))),
                TransitionDef::new(None, 2, Transition::cross_fade(0.2)),
            ],
        )],
    )
    .unwrap();
    // A parameter of the wrong type.
    let e = err(
        vec![ParamDef::float("x", 0.0)],
        machine(
            states(),
            vec![
                TransitionDef::new(None, 1, cut()).when(b),
                TransitionDef::new(None, 2, cut()).exit_at(1.0),
            ],
        ),
    );
    assert_eq!(
        e.place,
        Place::Transition {
            machine: 0,
            transition: 0
        }
    );
    // An unknown parameter.
    let e = err(
        vec![],
        machine(
            states(),
            vec![
                TransitionDef::new(None, 1, cut()).when(b),
                TransitionDef::new(None, 2, cut()).exit_at(1.0),
            ],
        ),
    );
    assert!(e.message.contains("parameter #0 does not exist"), "{e}");
}

#[test]
fn a_split_update_equals_one_update() {
    // What the machine relies on: update(a) + update_more(b) == update(a + b), events and
    // root motion included.
    let mut rig = common::rig();
    rig.set_events(
        0,
        vec![marionette_core::ClipEvent {
            name: "mark".into(),
            time_secs: 0.2,
        }],
    )
    .unwrap();
    rig.set_root_motion(marionette_core::RootMotionSettings::new(0))
        .unwrap();
    let rig = Arc::new(rig);
    let mk = || {
        let mut a = Animator::new(rig.clone(), &[LayerSpec::base("base")]).unwrap();
        a.play(0, MotionId(0), &Play::default()).unwrap();
        a.update(0.05);
        a
    };
    let (mut one, mut split) = (mk(), mk());
    one.update(0.3);
    split.update(0.1);
    split.update_more(0.2);
    assert_eq!(one.events().len(), 1);
    assert_eq!(split.events().len(), 1);
    assert!((one.events()[0].time_secs - split.events()[0].time_secs).abs() < 1e-9);
    let (d1, d2) = (one.root_motion_delta(), split.root_motion_delta());
    assert!(
        d1.translation.abs_diff_eq(d2.translation, 1e-6),
        "{d1:?} vs {d2:?}"
    );
    assert!(d1.translation.length() > 0.1, "{d1:?}");
    for (x, y) in one.model_matrices().iter().zip(split.model_matrices()) {
        assert!(x.abs_diff_eq(*y, 1e-6));
    }
}

#[test]
fn graph_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<GraphDef>();
    check::<GraphInstance>();
    check::<marionette_core::graph::BlendSpace2D>();
}
