//! 2D blend spaces (freeform, gradient band, polar gradient band, grid): weights are non-negative, sum to 1, are exactly one point's at that
//! point, and move continuously; a state machine's 2D state at a point's parameter shows
//! that clip alone.

mod common;

use std::sync::Arc;

use glam::Vec2;
use marionette_core::animator::{Animator, LayerSpec, Play};
use marionette_core::graph::{
    BlendSpace2D, Drive, GraphDef, GraphInstance, MachineDef, ParamDef, ParamId, StateDef,
};
use marionette_core::MotionId;

/// A deterministic generator (xorshift), values in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn spaces() -> Vec<(String, BlendSpace2D)> {
    let mut out = vec![
        (
            "locomotion star".to_string(),
            BlendSpace2D::freeform(&[
                (Vec2::new(0.0, 0.0), 0),
                (Vec2::new(0.0, 1.5), 1),
                (Vec2::new(0.0, 4.0), 2),
                (Vec2::new(-1.5, 0.0), 3),
                (Vec2::new(1.5, 0.0), 4),
                (Vec2::new(0.0, -1.5), 5),
            ])
            .unwrap(),
        ),
        (
            "square (co-circular)".to_string(),
            BlendSpace2D::freeform(&[
                (Vec2::new(-1.0, -1.0), 0),
                (Vec2::new(1.0, -1.0), 1),
                (Vec2::new(1.0, 1.0), 2),
                (Vec2::new(-1.0, 1.0), 3),
                (Vec2::new(0.0, 0.0), 4),
            ])
            .unwrap(),
        ),
        (
            "grid 4 x 2".to_string(),
            BlendSpace2D::grid(
                &[-1.0, 0.0, 1.0, 3.0],
                &[0.0, 2.0],
                &[0, 1, 2, 3, 4, 5, 0, 1],
            )
            .unwrap(),
        ),
    ];
    out.push((
        "gradient-band star".to_string(),
        BlendSpace2D::gradient_band(&[
            (Vec2::new(0.0, 0.0), 0),
            (Vec2::new(0.0, 1.5), 1),
            (Vec2::new(0.0, 4.0), 2),
            (Vec2::new(-1.5, 0.0), 3),
            (Vec2::new(1.5, 0.0), 4),
        ])
        .unwrap(),
    ));
    // Directional sets for polar bands: an idle at the origin, directions all round.
    out.push((
        "polar locomotion star".to_string(),
        BlendSpace2D::polar_gradient_band(&[
            (Vec2::new(0.0, 0.0), 0),
            (Vec2::new(0.0, 1.5), 1),
            (Vec2::new(0.0, 4.0), 2),
            (Vec2::new(-1.5, 0.0), 3),
            (Vec2::new(1.5, 0.0), 4),
            (Vec2::new(0.0, -1.5), 5),
        ])
        .unwrap(),
    ));
    let mut rng = Rng(0xdead_beef_1234_5678);
    for k in 0..10 {
        // An idle, then 4 to 7 directions at most 120° apart, at random speeds.
        let n = 4 + k % 4;
        let mut pts = vec![(Vec2::ZERO, 0)];
        for i in 0..n {
            let a = (i as f32 + 0.4 * rng.next()) * std::f32::consts::TAU / n as f32;
            let r = 0.5 + 2.5 * rng.next();
            pts.push((Vec2::new(a.cos(), a.sin()) * r, i + 1));
        }
        out.push((
            format!("random polar {k}"),
            BlendSpace2D::polar_gradient_band(&pts).unwrap(),
        ));
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for k in 0..20 {
        let n = 3 + k % 6;
        let pts: Vec<(Vec2, usize)> = (0..n)
            .map(|i| (Vec2::new(rng.next() * 4.0 - 2.0, rng.next() * 4.0 - 2.0), i))
            .collect();
        out.push((format!("random {k}"), BlendSpace2D::freeform(&pts).unwrap()));
        out.push((
            format!("random band {k}"),
            BlendSpace2D::gradient_band(&pts).unwrap(),
        ));
    }
    out
}

#[test]
fn weights_are_a_partition_of_unity_exact_at_points() {
    let mut rng = Rng(12345);
    for (name, s) in spaces() {
        let n = s.points().len();
        let mut w = [0.0f32; 8];
        for _ in 0..2000 {
            let p = Vec2::new(rng.next() * 10.0 - 5.0, rng.next() * 10.0 - 5.0);
            s.weights(p, &mut w);
            let sum: f32 = w[..n].iter().sum();
            assert!((sum - 1.0).abs() < 1e-5, "{name} at {p}: sum {sum}");
            assert!(w[..n].iter().all(|&x| x >= 0.0), "{name} at {p}: {w:?}");
        }
        for (i, &(p, _)) in s.points().iter().enumerate() {
            s.weights(p, &mut w);
            for (j, &x) in w[..n].iter().enumerate() {
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!(
                    (x - expected).abs() < 1e-6,
                    "{name}: point {i} gives {j} weight {x}"
                );
            }
        }
    }
}

#[test]
fn weights_move_continuously() {
    // Along random segments crossing the space in 20,000 steps of ≤ 1e-3, no weight moves
    // more than 0.02 per step: a jump (a wrong triangle, an edge decided two ways) moves
    // a weight by far more (tens of percent).
    let mut rng = Rng(777);
    for (name, s) in spaces() {
        let n = s.points().len();
        for _ in 0..10 {
            let a = Vec2::new(rng.next() * 8.0 - 4.0, rng.next() * 8.0 - 4.0);
            let b = Vec2::new(rng.next() * 8.0 - 4.0, rng.next() * 8.0 - 4.0);
            let mut prev = [0.0f32; 8];
            let mut w = [0.0f32; 8];
            s.weights(a, &mut prev);
            let steps = 20_000;
            for k in 1..=steps {
                let p = a.lerp(b, k as f32 / steps as f32);
                s.weights(p, &mut w);
                let jump = (0..n).map(|i| (w[i] - prev[i]).abs()).fold(0.0, f32::max);
                assert!(jump < 0.02, "{name}: weights jump by {jump} at {p}");
                prev = w;
            }
        }
    }
}

#[test]
fn a_2d_state_at_a_point_shows_that_clip_alone() {
    let mut rig = common::rig();
    let space = BlendSpace2D::freeform(&[
        (Vec2::new(0.0, 0.0), 0),
        (Vec2::new(1.0, 0.0), 1),
        (Vec2::new(0.0, 1.0), 2),
        (Vec2::new(1.0, 1.0), 3),
    ])
    .unwrap();
    let motion = rig.add_blend_space_2d("plane", space).unwrap();
    let rig = Arc::new(rig);
    let m = MachineDef {
        name: "base".into(),
        layer: 0,
        states: vec![StateDef {
            name: "Plane".into(),
            motion,
            play: Play::default(),
            drive: Drive::Space2D(ParamId(0), ParamId(1)),
            layer_weight: None,
        }],
        transitions: vec![],
        entry: 0,
    };
    let params = vec![ParamDef::float("x", 1.0), ParamDef::float("y", 0.0)];
    let def = Arc::new(GraphDef::new(&rig, 1, params, vec![m]).unwrap());
    let mut a = Animator::new(rig.clone(), &[LayerSpec::base("base")]).unwrap();
    let mut g = GraphInstance::new(def, &mut a).unwrap();
    // Point (1, 0) is clip 1 (0.8 s): the space's cycle is its cycle.
    let mut alone = Animator::new(rig.clone(), &[LayerSpec::base("base")]).unwrap();
    alone.play(0, MotionId(1), &Play::default()).unwrap();
    for _ in 0..50 {
        g.update(&mut a, 0.037);
        alone.update(0.037);
        for (x, y) in a.model_matrices().iter().zip(alone.model_matrices()) {
            assert!(x.abs_diff_eq(*y, 1e-6), "{x} vs {y}");
        }
    }
    // Half-way between clips 1 and 3 both weigh 0.5 (the pose differs from either).
    g.set_float(ParamId(1), 0.5).unwrap();
    g.update(&mut a, 0.0);
    alone.update(0.0);
    let moved = a
        .model_matrices()
        .iter()
        .zip(alone.model_matrices())
        .any(|(x, y)| !x.abs_diff_eq(*y, 1e-3));
    assert!(moved);
}
