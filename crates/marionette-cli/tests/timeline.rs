//! `marionette sample --timeline`: the example timeline against plain `sample` runs and
//! against the cross-fade formula computed here; every class of bad timeline file.

use serde_json::Value;
use std::path::PathBuf;

mod common;
use common::run;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fox() -> String {
    root().join("assets/gltf/Fox.glb").display().to_string()
}

fn example() -> String {
    root()
        .join("assets/timelines/fox_walk_run.toml")
        .display()
        .to_string()
}

fn json(args: &[&str]) -> Value {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

/// `sample FILE --json EXTRA...`, first sample.
fn sample(extra: &[&str]) -> Value {
    let f = fox();
    let mut args = vec!["sample", f.as_str(), "--json"];
    args.extend_from_slice(extra);
    json(&args)["samples"][0].clone()
}

/// The example timeline at global time `t`, first sample.
fn timeline(t: f64) -> Value {
    let (f, tl, t) = (fox(), example(), t.to_string());
    json(&["sample", &f, "--json", "--timeline", &tl, "--time", &t])["samples"][0].clone()
}

fn duration(clip: &str) -> f64 {
    json(&["sample", &fox(), "--json", "--clip", clip, "--time", "0"])["clip"]["duration"]
        .as_f64()
        .unwrap()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The independent formula: per node, translation and scale lerp, rotation nlerp with the
/// second quaternion in the first's hemisphere, weight `w` on `b`.
fn lerp_nodes(a: &Value, b: &Value, w: f64) -> Vec<[Vec<f64>; 3]> {
    let (a, b) = (
        a["nodes"].as_array().unwrap(),
        b["nodes"].as_array().unwrap(),
    );
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let lerp = |k: &str| -> Vec<f64> {
                vec_of(&x[k])
                    .iter()
                    .zip(vec_of(&y[k]))
                    .map(|(p, q)| p + (q - p) * w)
                    .collect()
            };
            let (qa, mut qb) = (vec_of(&x["rotation"]), vec_of(&y["rotation"]));
            if qa.iter().zip(&qb).map(|(p, q)| p * q).sum::<f64>() < 0.0 {
                qb.iter_mut().for_each(|q| *q = -*q);
            }
            let q: Vec<f64> = qa.iter().zip(&qb).map(|(p, q)| p + (q - p) * w).collect();
            let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            [
                lerp("translation"),
                q.iter().map(|c| c / n).collect(),
                lerp("scale"),
            ]
        })
        .collect()
}

/// Largest difference between the timeline's local TRS and the formula's, relative to the
/// value where it exceeds 1 (the JSON carries `f32`: Fox translations reach ~100).
fn max_diff(got: &Value, want: &[[Vec<f64>; 3]]) -> f64 {
    let nodes = got["nodes"].as_array().unwrap();
    assert_eq!(nodes.len(), want.len());
    let mut worst = 0.0f64;
    for (n, w) in nodes.iter().zip(want) {
        for (k, expect) in ["translation", "rotation", "scale"].iter().zip(w) {
            for (g, e) in vec_of(&n[*k]).iter().zip(expect) {
                worst = worst.max((g - e).abs() / e.abs().max(1.0));
            }
        }
    }
    worst
}

/// Same shape as `sample` and every field equal (bit for bit: the same code path).
fn assert_same(got: &Value, want: &Value, what: &str) {
    assert_eq!(got["nodes"], want["nodes"], "{what}: nodes");
    assert_eq!(got["meshes"], want["meshes"], "{what}: meshes");
    assert_eq!(got["weights"], want["weights"], "{what}: weights");
}

fn smoothstep(x: f64) -> f64 {
    x * x * (3.0 - 2.0 * x)
}

/// The walk → run fade of the example (linear, 5.0 .. 5.6 s, phase-synced) in closed form:
/// with member cycles `Da`, `Db` and `w = x` the group cycle is `T(x) = Da + (Db − Da)·x`
/// and the phase `u(t) = u₀ + D/(Db − Da)·ln(T(x)/Da)`.
struct WalkRun {
    da: f64,
    db: f64,
    u0: f64,
}

impl WalkRun {
    const T0: f64 = 5.0;
    const D: f64 = 0.6;

    fn new() -> Self {
        let (da, db) = (duration("Walk"), duration("Run"));
        // Walk (start 3, rate 1, repeat) at the fade start.
        let u0 = ((Self::T0 - 3.0) / da).rem_euclid(1.0);
        WalkRun { da, db, u0 }
    }

    fn ratio(&self, t: f64) -> f64 {
        let x = ((t - Self::T0) / Self::D).clamp(0.0, 1.0);
        let cycle = self.da + (self.db - self.da) * x;
        (self.u0 + Self::D / (self.db - self.da) * (cycle / self.da).ln()).rem_euclid(1.0)
    }

    /// The run's effective start after the fade: its phase at the fade end is kept.
    fn run_start(&self) -> f64 {
        let t1 = Self::T0 + Self::D;
        t1 - self.ratio(t1) * self.db
    }
}

#[test]
fn inside_single_entries_it_is_plain_sample() {
    let cases: [(f64, &[&str]); 6] = [
        (-1.0, &["--clip", "Survey", "--loop", "once"]),
        (1.0, &["--clip", "Survey", "--loop", "once"]),
        (4.2, &["--clip", "Walk", "--start", "3", "--loop", "repeat"]),
        (
            9.0,
            &[
                "--clip", "Walk:0.5", "--blend", "Run:0.5", "--sync", "phase", "--rate", "1.25",
                "--start", "8", "--loop", "repeat",
            ],
        ),
        (
            11.0,
            &[
                "--clip", "Walk", "--rate", "-1", "--start", "10", "--loop", "pingpong",
            ],
        ),
        (
            13.37,
            &[
                "--clip", "Walk", "--rate", "-1", "--start", "10", "--loop", "pingpong",
            ],
        ),
    ];
    for (t, opts) in cases {
        let ts = t.to_string();
        let mut args = opts.to_vec();
        args.extend_from_slice(&["--time", &ts]);
        assert_same(&timeline(t), &sample(&args), &format!("t = {t}"));
    }
    // After the phase-synced walk → run fade the run keeps the phase the group reached.
    let wr = WalkRun::new();
    let start = wr.run_start().to_string();
    let want = sample(&[
        "--clip", "Run", "--start", &start, "--loop", "repeat", "--time", "7",
    ]);
    let want: Vec<[Vec<f64>; 3]> = lerp_nodes(&want, &want, 0.0);
    let d = max_diff(&timeline(7.0), &want);
    eprintln!("run after the synced fade: {d:e}");
    assert!(d < 5e-6, "run after the synced fade: {d}");
}

#[test]
fn inside_a_cross_fade_it_is_the_lerp_of_the_two_entries() {
    // Survey → walk, smooth-step over 3.0 .. 3.5 s.
    for t in [3.0, 3.2, 3.45] {
        let ts = t.to_string();
        let a = sample(&["--clip", "Survey", "--loop", "once", "--time", &ts]);
        let b = sample(&[
            "--clip", "Walk", "--start", "3", "--loop", "repeat", "--time", &ts,
        ]);
        let w = smoothstep((t - 3.0) / 0.5);
        let d = max_diff(&timeline(t), &lerp_nodes(&a, &b, w));
        eprintln!("survey -> walk t = {t}: {d:e}");
        assert!(d < 2e-6, "t = {t}, w = {w}: {d}");
    }
    // Run (after its synced fade) → trot, linear over 8.0 .. 8.4 s.
    let run_start = WalkRun::new().run_start().to_string();
    for t in [8.1, 8.2, 8.35] {
        let ts = t.to_string();
        let a = sample(&[
            "--clip", "Run", "--start", &run_start, "--loop", "repeat", "--time", &ts,
        ]);
        let b = sample(&[
            "--clip", "Walk:0.5", "--blend", "Run:0.5", "--sync", "phase", "--rate", "1.25",
            "--start", "8", "--loop", "repeat", "--time", &ts,
        ]);
        let d = max_diff(&timeline(t), &lerp_nodes(&a, &b, (t - 8.0) / 0.4));
        eprintln!("run -> trot t = {t}: {d:e}");
        assert!(d < 5e-6, "t = {t}: {d}");
    }
    // Trot → walking backwards, smooth-step over 10.0 .. 10.3 s.
    let t = 10.1;
    let a = sample(&[
        "--clip", "Walk:0.5", "--blend", "Run:0.5", "--sync", "phase", "--rate", "1.25", "--start",
        "8", "--loop", "repeat", "--time", "10.1",
    ]);
    let b = sample(&[
        "--clip", "Walk", "--rate", "-1", "--start", "10", "--loop", "pingpong", "--time", "10.1",
    ]);
    let d = max_diff(&timeline(t), &lerp_nodes(&a, &b, smoothstep(0.1 / 0.3)));
    eprintln!("trot -> back-up t = {t}: {d:e}");
    assert!(d < 2e-6, "t = {t}: {d}");
}

#[test]
fn a_phase_synced_fade_samples_both_clips_at_one_phase() {
    let wr = WalkRun::new();
    for t in [5.0, 5.15, 5.3, 5.55] {
        let u = wr.ratio(t);
        let (wt, rt) = ((u * wr.da).to_string(), (u * wr.db).to_string());
        let a = sample(&["--clip", "Walk", "--time", &wt]);
        let b = sample(&["--clip", "Run", "--time", &rt]);
        let w = (t - WalkRun::T0) / WalkRun::D;
        let d = max_diff(&timeline(t), &lerp_nodes(&a, &b, w));
        eprintln!("synced walk -> run t = {t}, u = {u}: {d:e}");
        assert!(d < 5e-6, "t = {t}, u = {u}: {d}");
    }
}

#[test]
fn several_times_and_text_output() {
    let (f, tl) = (fox(), example());
    let v = json(&[
        "sample",
        &f,
        "--json",
        "--timeline",
        &tl,
        "--time",
        "0.5",
        "--time",
        "5.3",
        "--time",
        "100",
    ]);
    let samples = v["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 3);
    assert_eq!(samples[1]["time"], 5.3);
    assert_eq!(
        samples[0]["nodes"][0]["world"].as_array().unwrap().len(),
        16
    );
    assert!(!samples[0]["meshes"].as_array().unwrap().is_empty());
    let (code, out, err) = run(&["sample", &f, "--timeline", &tl, "--time", "4"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("timeline "), "{out}");
    assert!(out.contains("t = 4 s"), "{out}");
}

/// A bad timeline file `body` → exit 1, one line naming the file and every needle.
fn rejects(name: &str, body: &str, needles: &[&str]) {
    let dir = std::env::temp_dir().join(format!("marionette-timeline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, body).unwrap();
    let (f, p) = (fox(), path.display().to_string());
    let (code, out, err) = run(&["sample", &f, "--timeline", &p, "--time", "1"]);
    assert_eq!(code, 1, "{name}: {out} {err}");
    assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
    assert!(err.contains(&p), "{name}: no file name in {err}");
    for n in needles {
        assert!(err.contains(n), "{name}: no '{n}' in {err}");
    }
}

const WALK: &str = "[[entry]]\nclip = \"Walk\"\nstart = 0.0\nloop = \"repeat\"\n";

#[test]
fn bad_timelines_say_what_and_where() {
    rejects(
        "syntax",
        &format!("{WALK}\n[[entry]]\nclip = \"Run\nstart = 1.0\n"),
        &[":7:"],
    );
    rejects("empty", "# nothing\n", &["no [[entry]]"]);
    rejects(
        "unknown-clip",
        &format!("{WALK}[[entry]]\nname = \"fly\"\nclip = \"Fly\"\nstart = 1.0\n"),
        &["entry 1 ('fly')", "clip", "Fly"],
    );
    rejects(
        "clip-index",
        &format!("{WALK}[[entry]]\nclip = 7\nstart = 1.0\n"),
        &["entry 1", "clip", "7"],
    );
    rejects(
        "unknown-key",
        &format!("{WALK}speed = 2.0\n"),
        &["entry 0", "speed", ":5:"],
    );
    rejects(
        "unknown-fade-key",
        &format!("{WALK}[[entry]]\nclip = \"Run\"\nstart = 1.0\nfade = {{ duration = 0.2, shape = \"s\" }}\n"),
        &["entry 1", "shape"],
    );
    rejects(
        "unknown-top-level",
        &format!("speed = 1\n{WALK}"),
        &["speed", ":1:"],
    );
    rejects(
        "wrong-type",
        &format!("{WALK}[[entry]]\nclip = \"Run\"\nstart = 1.0\nrate = \"fast\"\n"),
        &["entry 1", "field `rate`", ":8:"],
    );
    rejects(
        "missing-start",
        "[[entry]]\nclip = \"Walk\"\n",
        &["entry 0", "start"],
    );
    rejects(
        "nan-rate",
        &format!("{WALK}rate = nan\n"),
        &["entry 0", "rate", "NaN"],
    );
    rejects(
        "inf-rate",
        &format!("{WALK}rate = -inf\n"),
        &["entry 0", "rate", "inf"],
    );
    rejects(
        "inf-start",
        "[[entry]]\nclip = \"Walk\"\nstart = inf\n",
        &["entry 0", "start", "inf"],
    );
    for (name, d, needle) in [
        ("negative-fade", "-0.5", "-0.5"),
        ("nan-fade", "nan", "NaN"),
        ("inf-fade", "inf", "inf"),
    ] {
        rejects(
            name,
            &format!(
                "{WALK}[[entry]]\nname = \"run\"\nclip = \"Run\"\nstart = 1.0\n[entry.fade]\nduration = {d}\n"
            ),
            &["entry 1 ('run')", "fade.duration", needle],
        );
    }
    rejects(
        "bad-curve",
        &format!("{WALK}[[entry]]\nclip = \"Run\"\nstart = 1.0\nfade = {{ duration = 0.2, curve = \"cubic\" }}\n"),
        &["entry 1", "fade.curve", "cubic"],
    );
    rejects(
        "bad-loop",
        "[[entry]]\nclip = \"Walk\"\nstart = 0.0\nloop = \"sideways\"\n",
        &["entry 0", "loop", "sideways"],
    );
    rejects(
        "bad-sync",
        &format!("{WALK}sync = \"marker\"\n"),
        &["entry 0", "sync", "marker"],
    );
    rejects(
        "negative-blend-weight",
        &format!("{WALK}blend = [{{ clip = \"Run\", weight = -1.0 }}]\n"),
        &["entry 0", "blend[0].weight", "-1"],
    );
    rejects(
        "nan-weight",
        &format!("{WALK}weight = nan\nblend = [{{ clip = \"Run\", weight = 0.5 }}]\n"),
        &["entry 0", "weight", "NaN"],
    );
    rejects(
        "out-of-order",
        &format!("{WALK}[[entry]]\nname = \"early\"\nclip = \"Run\"\nstart = 0.0\n"),
        &["entry 1 ('early')", "start", "increasing order"],
    );
    rejects(
        "overlap",
        &format!(
            "{WALK}[[entry]]\nclip = \"Run\"\nstart = 1.0\nfade = {{ duration = 1.0 }}\n\
             [[entry]]\nname = \"third\"\nclip = \"Survey\"\nstart = 1.5\n"
        ),
        &["entry 2 ('third')", "overlaps", "entry 1", "2"],
    );
    rejects(
        "first-fade",
        "[[entry]]\nclip = \"Walk\"\nstart = 0.0\nfade = { duration = 0.3 }\n",
        &["entry 0", "fade", "first entry"],
    );
    rejects(
        "sync-once",
        "[[entry]]\nclip = \"Walk\"\nstart = 0.0\n[[entry]]\nclip = \"Run\"\nstart = 1.0\nloop = \"repeat\"\nfade = { duration = 0.3, sync = \"phase\" }\n",
        &["entry 1", "fade.sync", "previous", "repeat"],
    );
    rejects(
        "sync-group",
        &format!("{WALK}[[entry]]\nclip = \"Run\"\nstart = 1.0\nloop = \"repeat\"\nblend = [{{ clip = \"Walk\", weight = 0.5 }}]\nfade = {{ duration = 0.3, sync = \"phase\" }}\n"),
        &["entry 1", "fade.sync", "single clips"],
    );
}

#[test]
fn bad_invocations_are_one_line_and_exit_1() {
    let (f, tl) = (fox(), example());
    let missing = root().join("assets/timelines/no_such.toml");
    let missing = missing.display().to_string();
    for (args, needles) in [
        (
            vec![
                "sample",
                &f,
                "--timeline",
                &tl,
                "--clip",
                "Walk",
                "--time",
                "1",
            ],
            vec!["--timeline", "--clip"],
        ),
        (
            vec![
                "sample",
                &f,
                "--timeline",
                &tl,
                "--rate",
                "2",
                "--loop",
                "repeat",
                "--time",
                "1",
            ],
            vec!["--rate", "--loop"],
        ),
        (
            vec![
                "sample",
                &f,
                "--timeline",
                &tl,
                "--blend",
                "Run:0.5",
                "--time",
                "1",
            ],
            vec!["--blend"],
        ),
        (
            vec!["sample", &f, "--timeline", &tl, "--time", "nan"],
            vec!["--time"],
        ),
        (
            vec!["sample", &f, "--timeline", &missing, "--time", "1"],
            vec!["no_such.toml"],
        ),
    ] {
        let (code, out, err) = run(&args);
        assert_eq!(code, 1, "{args:?}: {out} {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: no '{n}' in {err}");
        }
    }
}
