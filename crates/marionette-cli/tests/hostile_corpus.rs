//! A sweep over mutants of every bundled format (truncations, overwritten bytes, numbers
//! replaced by extreme ones), run through `info` and `sample --json` the way a hostile
//! corpus is: every run ends with exit 0 or 1 (never a panic's 101, an abort's 134 or a
//! signal), a failure is one `error: …` line, no run takes over 60 s, and none may use more
//! than 1 GiB of heap (`RLIMIT_DATA`: an allocation past it fails, which Rust turns into
//! an abort, so the exit code shows it).

mod common;
use common::*;
use std::io::Read;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const HEAP_LIMIT_BYTES: u64 = 1 << 30;
const TIME_LIMIT: Duration = Duration::from_secs(60);

/// Deterministic xorshift64*, so a failure reproduces.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const EXTREMES: [&str; 10] = [
    "4294967295",
    "18446744073709551615",
    "2147483648",
    "1e308",
    "-1",
    "0",
    "1e-300",
    "65536",
    "-0.0",
    "99999999999999999999999",
];

/// Replaces the `which`-th run of ASCII digits in `text` by `with`.
fn replace_number(text: &[u8], which: usize, with: &str) -> Vec<u8> {
    let mut runs = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i].is_ascii_digit() {
            let s = i;
            while i < text.len() && (text[i].is_ascii_digit() || text[i] == b'.') {
                i += 1;
            }
            runs.push((s, i));
        } else {
            i += 1;
        }
    }
    let Some(&(s, e)) = runs.get(which % runs.len().max(1)) else {
        return text.to_vec();
    };
    [&text[..s], with.as_bytes(), &text[e..]].concat()
}

/// A GLB's JSON chunk and BIN chunk, or `None` for other bytes.
fn glb_chunks(bytes: &[u8]) -> Option<(Vec<u8>, Vec<u8>)> {
    if bytes.len() < 20 || &bytes[..4] != b"glTF" {
        return None;
    }
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = bytes.get(20..20 + len)?.to_vec();
    let bin = bytes.get(20 + len + 8..).unwrap_or(&[]).to_vec();
    Some((json, bin))
}

fn glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let mut j = json.to_vec();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = bin.to_vec();
    b.resize(b.len().div_ceil(4) * 4, 0);
    let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    if !b.is_empty() {
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&b);
    }
    out
}

/// The mutants of one file: truncations, overwritten bytes and (text, or a GLB's JSON
/// chunk) numbers replaced by extreme values.
fn mutants(bytes: &[u8], text: bool, rng: &mut Rng) -> Vec<Vec<u8>> {
    let n = bytes.len();
    let mut out: Vec<Vec<u8>> = [0, 1, n / 7, n / 3, n / 2, n * 9 / 10, n.saturating_sub(1)]
        .iter()
        .map(|&k| bytes[..k.min(n)].to_vec())
        .collect();
    for _ in 0..12 {
        let mut m = bytes.to_vec();
        for _ in 0..1 + rng.below(8) {
            let at = rng.below(n);
            if let Some(b) = m.get_mut(at) {
                *b = rng.next() as u8;
            }
        }
        out.push(m);
    }
    let glb_parts = glb_chunks(bytes);
    if text || glb_parts.is_some() {
        for _ in 0..24 {
            let with = EXTREMES[rng.below(EXTREMES.len())];
            let which = rng.below(4096);
            out.push(match &glb_parts {
                Some((json, bin)) => glb(&replace_number(json, which, with), bin),
                None => replace_number(bytes, which, with),
            });
        }
    }
    out
}

/// Runs `marionette args` under the heap limit and the time limit; checks the outcome.
fn check(args: &[&str], what: &str) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_marionette"));
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: HEAP_LIMIT_BYTES as libc::rlim_t,
                rlim_max: HEAP_LIMIT_BYTES as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_DATA, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let start = Instant::now();
    let mut child = cmd.spawn().expect("run marionette");
    let mut stdout = child.stdout.take().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let out_reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = stdout.read_to_end(&mut s);
        s.len()
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: {args:?} ran past {TIME_LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    out_reader.join().unwrap();
    let err = err_reader.join().unwrap();
    let code = status.code();
    assert!(
        matches!(code, Some(0) | Some(1)),
        "{what}: {args:?} ended with {:?} (signal {:?})\n{err}",
        code,
        status.signal()
    );
    if code == Some(1) {
        let lines: Vec<&str> = err
            .lines()
            .filter(|l| !l.starts_with("warning: "))
            .collect();
        assert_eq!(
            lines.len(),
            1,
            "{what}: {args:?}: not one error line:\n{err}"
        );
        assert!(lines[0].starts_with("error: "), "{what}: {err}");
    }
}

fn sweep(dir: &Path, name: &str, original: &[u8], text: bool, seed: u64, extra: &[&str]) {
    let mut rng = Rng(seed);
    for (i, m) in mutants(original, text, &mut rng).iter().enumerate() {
        let path = dir.join(format!("{i:03}_{name}"));
        std::fs::write(&path, m).unwrap();
        let p = path.to_str().unwrap();
        let what = format!("mutant {i} of {name}");
        check(&["info", p], &what);
        check(&["sample", p, "--time", "0.25", "--json"], &what);
        let out = dir.join("out.mcc");
        for args in extra {
            let mut a = vec![*args, p];
            a.extend_from_slice(&["--out", out.to_str().unwrap()]);
            check(&a, &what);
        }
    }
}

fn work_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "marionette-hostile-corpus-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn gltf_mutants() {
    let dir = work_dir("gltf");
    for (k, name) in [
        "BoxAnimated.glb",
        "RiggedSimple.glb",
        "AnimatedMorphCube.glb",
        "InterpolationTest.glb",
        "Fox.glb",
    ]
    .iter()
    .enumerate()
    {
        let bytes = std::fs::read(assets().join("gltf").join(name)).unwrap();
        sweep(&dir, name, &bytes, false, 0x9E37 + k as u64, &["compress"]);
    }
    // A .gltf with its buffer beside it.
    let src = assets().join("gltf/AnimatedTriangle");
    for f in std::fs::read_dir(&src).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
    }
    let text = std::fs::read(src.join("AnimatedTriangle.gltf")).unwrap();
    sweep(&dir, "AnimatedTriangle.gltf", &text, true, 7, &[]);
}

#[test]
fn bvh_mutants() {
    let dir = work_dir("bvh");
    for (k, name) in ["131_03.bvh", "pirouette.bvh"].iter().enumerate() {
        let full = std::fs::read_to_string(assets().join("bvh").join(name)).unwrap();
        // The hierarchy and four frames: the mutations land in the header as often as not.
        let mut small = String::new();
        let mut frames_left = None;
        for line in full.lines() {
            match frames_left {
                Some(0) => break,
                Some(n) => frames_left = Some(n - 1),
                None if line.starts_with("Frames:") => {
                    small.push_str("Frames: 4\n");
                    continue;
                }
                None if line.starts_with("Frame Time") => frames_left = Some(4),
                None => {}
            }
            small.push_str(line);
            small.push('\n');
        }
        sweep(
            &dir,
            name,
            small.as_bytes(),
            true,
            31 + k as u64,
            &["compress"],
        );
    }
}

#[test]
fn sprite_pointcache_and_mcc_mutants() {
    let dir = work_dir("other");
    std::fs::copy(assets().join("sprites/man.png"), dir.join("man.png")).unwrap();
    let sheet = std::fs::read(assets().join("sprites/man.json")).unwrap();
    sweep(&dir, "man.json", &sheet, true, 3, &[]);
    let mdd = std::fs::read(assets().join("pointcache/cloth.mdd")).unwrap();
    // Header and two frames (2,500 vertices × 12 bytes each).
    sweep(
        &dir,
        "cloth.mdd",
        &mdd[..8 + 4 * 41 + 2 * 30_000],
        false,
        5,
        &[],
    );
    let mcc = dir.join("walk.mcc");
    let (code, _, err) = run(&[
        "compress",
        assets().join("gltf/Fox.glb").to_str().unwrap(),
        "--clip",
        "Walk",
        "--out",
        mcc.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let bytes = std::fs::read(&mcc).unwrap();
    sweep(&dir, "walk.mcc", &bytes, false, 11, &[]);
}

/// `marionette … | head`: a closed stdout ends the process quietly (SIGPIPE, as other
/// command-line tools do), never with a panic message.
#[test]
fn closed_stdout_is_not_a_panic() {
    let fox = assets().join("gltf/Fox.glb");
    let mut child = Command::new(env!("CARGO_BIN_EXE_marionette"))
        .args(["sample", fox.to_str().unwrap(), "--json"])
        .args((0..200).flat_map(|i| ["--time".to_string(), format!("{}", i as f32 * 0.01)]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
        "{:?} {err}",
        out.status
    );
}
