//! `marionette events`: the events a clip fires over a span of global time, as the core
//! animator reports them.

use crate::load::load;
use crate::playback_args::Script;
use crate::sample::resolve_clip;
use clap::Args;
use marionette_core::{ClipEvent, LoopMode, Play};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args)]
pub struct EventsArgs {
    pub file: PathBuf,
    /// Clip name or index.
    #[arg(long)]
    pub clip: String,
    /// An event as NAME@SECONDS (clip-local time; repeatable).
    #[arg(long = "event", required = true)]
    pub events: Vec<String>,
    /// Start of the span, global seconds (exclusive).
    #[arg(long, allow_negative_numbers = true)]
    pub from: f64,
    /// End of the span, global seconds (inclusive; not before `--from`: time runs
    /// forward, reverse play is `--rate -1`).
    #[arg(long, allow_negative_numbers = true)]
    pub to: f64,
    /// Playback rate (negative = reverse).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rate: f64,
    /// Global time the clip starts, seconds.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub start: f64,
    /// Loop mode: once, repeat or pingpong.
    #[arg(long = "loop", default_value = "once")]
    pub loop_mode: String,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Fired {
    name: String,
    local_time: f64,
    global_time: Option<f64>,
    pass: u64,
}

#[derive(Serialize)]
struct Output {
    clip: String,
    duration: f32,
    from: f64,
    to: f64,
    events: Vec<Fired>,
}

pub fn run(args: &EventsArgs) -> Result<(), String> {
    for (what, v) in [
        ("--from", args.from),
        ("--to", args.to),
        ("--rate", args.rate),
        ("--start", args.start),
    ] {
        if !v.is_finite() {
            return Err(format!("{what} {v} is not a finite number"));
        }
    }
    let mode: LoopMode = args.loop_mode.parse().map_err(|e| format!("--loop: {e}"))?;
    let asset = load(&args.file)?;
    let c = resolve_clip(&asset, &args.clip)?;
    let clip = &asset.model.clips[c];
    let mut events = Vec::with_capacity(args.events.len());
    for spec in &args.events {
        let (name, t) = spec
            .rsplit_once('@')
            .ok_or_else(|| format!("--event '{spec}': expected NAME@SECONDS"))?;
        let time_secs: f64 = t
            .parse()
            .map_err(|_| format!("--event '{spec}': '{t}' is not a number of seconds"))?;
        events.push(ClipEvent {
            name: name.to_string(),
            time_secs,
        });
    }
    if args.to < args.from {
        return Err(format!(
            "--to {} is before --from {} (time runs forward; play in reverse with --rate -1)",
            args.to, args.from
        ));
    }
    let mut rig = Script::rig(&asset, None)?;
    rig.set_events(c, events)
        .map_err(|e| format!("--event: {e}"))?;
    let motion = rig.clip(c).map_err(|e| e.to_string())?;
    let play = Play {
        rate: args.rate,
        loop_mode: mode,
        ..Play::once()
    };
    let script = Script::base_layer(rig, vec![Script::cut(args.start, motion, play)]);
    let mut player = script.player()?;
    player.seek(args.from, |_| {}).map_err(|e| e.to_string())?;
    let mut fired = Vec::new();
    let mut dropped = 0;
    player
        .seek(args.to, |a| {
            let spawn = a.global_secs() - a.time_secs();
            dropped += a.events_dropped();
            for e in a.events() {
                fired.push(Fired {
                    name: a.event_name(e).to_string(),
                    local_time: e.local_secs,
                    global_time: Some(spawn + e.time_secs),
                    pass: e.pass,
                });
            }
        })
        .map_err(|e| e.to_string())?;
    if dropped > 0 {
        return Err(format!(
            "{dropped} events beyond {} in one step were not reported; shorten the span",
            marionette_core::animator::MAX_EVENTS_PER_UPDATE
        ));
    }
    let out = Output {
        clip: clip.name.clone(),
        duration: clip.duration,
        from: args.from,
        to: args.to,
        events: fired,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "clip {} ({:.4} s), global ({}, {}]",
            out.clip, out.duration, out.from, out.to
        );
        for e in &out.events {
            println!(
                "  {:>10.5} s  {} (local {:.5} s, pass {})",
                e.global_time.unwrap_or(f64::NAN),
                e.name,
                e.local_time,
                e.pass
            );
        }
    }
    Ok(())
}
