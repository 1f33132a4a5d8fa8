//! The four-state graph of `marionette bench`'s state-machine crowd (and of the
//! `state_machine_profile` example that profiles it), built in one place.

use super::{
    BlendSpace2D, Compare, Condition, Drive, GraphDef, GraphError, MachineDef, ParamDef, ParamId,
    StateDef, TransitionDef,
};
use crate::animator::{MotionId, Play, Rig, SyncMode, Transition};

/// The graph and the parameters a crowd drives.
pub struct CrowdGraph {
    /// One machine on layer 0: `A` (clip a), `Move` (a freeform 2D blend space over the two
    /// clips, driven by `x`, `y`), `B` (clip b), `Hold` (clip b at half speed); `A → Move`
    /// on `go`, phase-synced over 1,000 s; `Move → B` when `x > 2`; `B → Hold` at exit time
    /// 4; any state → `A` on `stop` (inertialized, priority 1).
    pub def: GraphDef,
    /// The floats that place `Move` in its blend space.
    pub x: ParamId,
    /// See `x`.
    pub y: ParamId,
    /// Trigger of `A → Move`.
    pub go: ParamId,
    /// Trigger of any state → `A`.
    pub stop: ParamId,
}

/// Adds the blend space to `rig` and builds [`CrowdGraph`] over clips `clip_a`, `clip_b`.
pub fn crowd_graph(rig: &mut Rig, clip_a: usize, clip_b: usize) -> Result<CrowdGraph, GraphError> {
    let space = BlendSpace2D::freeform(&[
        (glam::Vec2::new(0.0, 0.0), clip_a),
        (glam::Vec2::new(1.0, 0.0), clip_b),
        (glam::Vec2::new(0.0, 1.0), clip_b),
        (glam::Vec2::new(1.0, 1.0), clip_a),
    ])?;
    let plane = rig
        .add_blend_space_2d("bench plane", space)
        .map_err(|e| GraphError::new(e.to_string()))?;
    let (x, y, go, stop) = (ParamId(0), ParamId(1), ParamId(2), ParamId(3));
    let state = |name: &str, motion, play, drive| StateDef {
        name: name.into(),
        motion,
        play,
        drive,
        layer_weight: None,
    };
    let (ma, mb) = (MotionId(clip_a as u32), MotionId(clip_b as u32));
    let machine = MachineDef {
        name: "base".into(),
        layer: 0,
        states: vec![
            state("A", ma, Play::repeat(1.0), Drive::Fixed),
            state("Move", plane, Play::repeat(1.0), Drive::Space2D(x, y)),
            state("B", mb, Play::repeat(1.0), Drive::Fixed),
            state("Hold", mb, Play::repeat(0.5), Drive::Fixed),
        ],
        transitions: vec![
            TransitionDef::new(
                Some(0),
                1,
                Transition::cross_fade(1000.0).synced(SyncMode::Phase),
            )
            .when(Condition::Trigger(go)),
            TransitionDef::new(Some(1), 2, Transition::cross_fade(0.3)).when(Condition::Float {
                param: x,
                compare: Compare::Greater,
                value: 2.0,
            }),
            TransitionDef::new(Some(2), 3, Transition::cross_fade(0.3)).exit_at(4.0),
            TransitionDef::new(None, 0, Transition::inertialize(0.2))
                .when(Condition::Trigger(stop))
                .priority(1),
        ],
        entry: 0,
    };
    let params = vec![
        ParamDef::float("x", 0.0),
        ParamDef::float("y", 0.0),
        ParamDef::trigger("go"),
        ParamDef::trigger("stop"),
    ];
    Ok(CrowdGraph {
        def: GraphDef::new(rig, 1, params, vec![machine])?,
        x,
        y,
        go,
        stop,
    })
}
