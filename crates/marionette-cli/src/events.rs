//! `marionette events`: the events a clip fires over a span of global time.

use crate::load::load;
use crate::sample::resolve_clip;
use clap::Args;
use marionette_core::{ClipEvent, EventTrack, LoopMode, Playback};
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
    /// End of the span, global seconds (inclusive).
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
    let duration = f64::from(clip.duration);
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
    let track = EventTrack::new(duration, events).map_err(|e| format!("--event: {e}"))?;
    let playback =
        Playback::new(duration, args.start, args.rate, mode, None).map_err(|e| e.to_string())?;
    let mut fired = Vec::new();
    track
        .crossed(&playback, args.from, args.to, |f| {
            fired.push(Fired {
                name: track.events()[f.event].name.clone(),
                local_time: f.local_secs,
                global_time: f.global_secs,
                pass: f.pass,
            })
        })
        .map_err(|e| e.to_string())?;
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
