//! `marionette retarget`: a clip from one skeleton onto a glTF character, written as a new
//! `.glb` with the character's meshes, skins, materials and clips kept and the new clip last.

use crate::convert::{append_clips, check_glb_out, read_gltf};
use crate::load::{self, check_input, write_output};
use marionette_retarget::{retarget, JointMap, RetargetSettings};
use std::path::PathBuf;

/// What to do about foot contacts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FeetMode {
    /// Hold detected contacts on the target with two-bone IK (the foot's translation where
    /// it is placed by position), blended in and out, feet kept above the ground.
    Auto,
    /// Transfer the motion as it is; contacts are only measured.
    Off,
}

#[derive(clap::Args)]
pub struct RetargetArgs {
    /// The clip's file (.bvh, .glb, .gltf, .mcc).
    pub source: PathBuf,
    /// The clip to take (name or index; default: the first).
    #[arg(long)]
    pub clip: Option<String>,
    /// The character to put it on (.glb or .gltf).
    #[arg(long)]
    pub onto: PathBuf,
    /// A joint map (TOML: `[joints]` with `target_joint = "source_joint"` lines); without
    /// it, same joint names, then the built-in conventions, are tried.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Foot contacts: `off` transfers the motion as it is and reports sliding; `auto` holds
    /// them on the target and reports the sliding that is left.
    #[arg(long, value_enum, default_value = "off")]
    pub feet: FeetMode,
    /// Name of the new clip (default: the source clip's name).
    #[arg(long)]
    pub name: Option<String>,
    /// The `.glb` to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &RetargetArgs) -> Result<(), String> {
    check_input(&args.source, &[])?;
    check_input(&args.onto, &[])?;
    let onto_ext = args
        .onto
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(onto_ext.as_deref(), Some("glb" | "gltf")) {
        return Err(format!(
            "--onto {}: the target must be a glTF character (.glb or .gltf)",
            args.onto.display()
        ));
    }
    let mut inputs = vec![args.source.as_path(), args.onto.as_path()];
    if let Some(m) = &args.map {
        inputs.push(m.as_path());
    }
    check_glb_out(&args.out, &inputs)?;
    let source = load::load(&args.source)?;
    let clip_index = match &args.clip {
        Some(c) => crate::sample::resolve_clip(&source, c)
            .map_err(|e| format!("{}: {e}", args.source.display()))?,
        None if source.model.clips.is_empty() => {
            return Err(format!(
                "{}: the file has no animations",
                args.source.display()
            ))
        }
        None => 0,
    };
    let target = read_gltf(&args.onto)?;
    let (src_skel, tgt_skel) = (&source.model.skeleton, &target.asset.model.skeleton);
    let map = match &args.map {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("{}: {}", path.display(), load::io_reason(&e)))?;
            JointMap::from_toml(&text, src_skel, tgt_skel)
                .map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => JointMap::automatic(src_skel, tgt_skel).map_err(|e| e.to_string())?,
    };
    let mut clip = source.model.clips[clip_index].clone();
    clip.name = args
        .name
        .clone()
        .or_else(|| source.clip_names[clip_index].clone())
        .unwrap_or_else(|| format!("retargeted {clip_index}"));
    let settings = RetargetSettings {
        feet: match args.feet {
            FeetMode::Auto => marionette_retarget::FeetMode::Hold,
            FeetMode::Off => marionette_retarget::FeetMode::Off,
        },
        ..RetargetSettings::default()
    };
    let result = retarget(src_skel, &clip, tgt_skel, &map, &settings).map_err(|e| e.to_string())?;
    let glb = append_clips(&target, std::slice::from_ref(&result.clip))
        .map_err(|e| format!("{}: {e}", args.onto.display()))?;
    for w in &glb.warnings {
        eprintln!("warning: {w}");
    }
    write_output(&args.out, &glb.bytes)?;
    let new_index = target.asset.model.clips.len();
    let unmapped = map.unmapped_targets(tgt_skel);
    if args.json {
        let feet: Vec<serde_json::Value> = result
            .feet
            .iter()
            .map(|f| {
                serde_json::json!({
                    "source_joint": f.source_joint,
                    "target_joint": f.target_joint,
                    "contact_samples": f.contact_samples(),
                    "sliding_mean_mm_per_frame": f.sliding_mean_mm,
                    "sliding_max_mm_per_frame": f.sliding_max_mm,
                    "source_sliding_mean_mm_per_frame": f.source_sliding_mean_mm,
                    "lowest_height_m": f.lowest_height,
                })
            })
            .collect();
        let report = serde_json::json!({
            "out": args.out.display().to_string(),
            "map": map.how.to_string(),
            "mapped_joints": map.pairs.len(),
            "target_joints": tgt_skel.joint_count(),
            "unmapped_target_joints": unmapped,
            "hip_height_ratio": result.hip_height_ratio,
            "source_hips": src_skel.names()[result.source_hips as usize],
            "target_hips": tgt_skel.names()[result.target_hips as usize],
            "clip": { "index": new_index, "name": result.clip.name, "duration_secs": result.clip.duration, "samples": result.times_secs.len() },
            "feet": feet,
        });
        println!("{report}");
        return Ok(());
    }
    println!("joint map: {}", map.how);
    println!(
        "mapped {} of {} target joints (hips: {} ← {}), hip-height ratio {:.6}",
        map.pairs.len(),
        tgt_skel.joint_count(),
        tgt_skel.names()[result.target_hips as usize],
        src_skel.names()[result.source_hips as usize],
        result.hip_height_ratio
    );
    if !unmapped.is_empty() {
        let shown: Vec<&str> = unmapped.iter().take(10).map(String::as_str).collect();
        let more = if unmapped.len() > 10 { ", …" } else { "" };
        println!("kept at rest: {}{more}", shown.join(", "));
    }
    for f in &result.feet {
        println!(
            "foot {} → {}: {} of {} samples in contact, sliding {:.2} mm/frame mean ({:.2} max; source {:.2}), lowest {:.2} cm",
            f.source_joint,
            f.target_joint,
            f.contact_samples(),
            f.contacts.len(),
            f.sliding_mean_mm,
            f.sliding_max_mm,
            f.source_sliding_mean_mm,
            100.0 * f.lowest_height
        );
    }
    println!(
        "wrote {} ({} bytes): clip {new_index} '{}', {:.3} s, {} samples",
        args.out.display(),
        glb.bytes.len(),
        result.clip.name,
        result.clip.duration,
        result.times_secs.len()
    );
    Ok(())
}
