//! Every `marionette …` command documented in `README.md` and `docs/*.md`, run as written.
//!
//! The Markdown is parsed when the test runs, so later edits are covered. Commands come from
//! fenced blocks tagged `sh`, `bash` or `shell`, the `$ ` lines of `console` blocks, and from untagged fenced or
//! indented blocks (only their lines that start with `marionette ` or `$ marionette `). A
//! leading `$ ` and `NAME=value` environment prefixes are stripped (the variables are set),
//! `\` continuations are joined, trailing `# comments` dropped, and
//! `cargo run --release -p marionette-cli -- …` counts as `marionette …`.
//!
//! Skipped, with the reason printed: `cargo test`/`cargo bench`/`apt-get` and other
//! non-`marionette` lines (examples included), and lines with placeholders (`FILE`, `NAME`,
//! `T`, `…`, `...`, `<…>`, `a|b`). Optional flag groups such as `[--json]` or
//! `[--clip NAME]` are dropped and the rest is run, when nothing else is a placeholder.
//!
//! Each command runs with the release binary in the repository root (so `assets/…`
//! resolves) with `WGPU_BACKEND=vulkan` unless the environment says otherwise. Every
//! `--out X` is redirected to the same relative path `X` under a fresh temporary folder per
//! document (a trailing `/` is kept), so nothing is written into the repository; an
//! argument naming a file that an earlier command of the same document wrote there is
//! redirected too (`compress --out 131_03.mcc`, then `info 131_03.mcc`). A command passes
//! when it exits 0 within its time limit and every `--out` exists and is non-trivial (a
//! file over 100 bytes, or a folder holding at least one file). Failures name the document
//! and line.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a single documented command may take before it counts as a failure (a hang,
/// not a speed check: the machine may be shared).
const COMMAND_LIMIT: Duration = Duration::from_secs(180);

/// A command taking longer than this is flagged `SLOW` in the log.
const SLOW: Duration = Duration::from_secs(20);

/// One logical command line of a document.
#[derive(Debug, Clone, PartialEq)]
struct DocLine {
    /// First physical line (1-based).
    line: usize,
    /// The joined text, `$ ` and comment stripped.
    text: String,
}

/// What to do with a [`DocLine`].
#[derive(Debug, PartialEq)]
enum Plan {
    /// Run `marionette` with these arguments and environment variables.
    Run {
        env: Vec<(String, String)>,
        args: Vec<String>,
        /// Optional `[…]` groups were dropped.
        trimmed: bool,
    },
    Skip(String),
}

/// The block kind a line sits in.
#[derive(Clone, Copy, PartialEq)]
enum Block {
    /// Shell block: every line is a command.
    Shell,
    /// `console` block: only `$ ` lines are commands, the rest is output.
    Console,
    /// Untagged fenced block or indented block: only `marionette` lines count.
    Plain,
    /// Another language (`json`, `toml`, …): ignored.
    Other,
}

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("repository root")
}

/// The documents: `README.md` and every `docs/*.md`, in name order.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut docs = vec![root.join("README.md")];
    let mut more: Vec<PathBuf> = fs::read_dir(root.join("docs"))
        .expect("docs/")
        .map(|e| e.expect("docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    more.sort();
    docs.extend(more);
    docs
}

/// Drops a trailing `# comment` (a `#` at the start or after whitespace, outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut prev_space = true;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '\'' || c == '"' => quote = Some(c),
            None if c == '#' && prev_space => return &line[..i],
            None => {}
        }
        prev_space = c.is_whitespace();
    }
    line
}

fn is_marionette_line(trimmed: &str) -> bool {
    let t = trimmed.strip_prefix("$ ").unwrap_or(trimmed).trim_start();
    t.starts_with("marionette ")
}

/// The candidate command lines of a Markdown text.
fn command_lines(markdown: &str) -> Vec<DocLine> {
    let mut out = Vec::new();
    // Open fence: its marker (``` or ~~~ run) and block kind.
    let mut fence: Option<(String, Block)> = None;
    let mut prev_blank = true;
    let mut in_indented = false;
    // A command being continued with `\`: first line and text so far.
    let mut pending: Option<(usize, String, Block)> = None;

    for (i, raw) in markdown.lines().enumerate() {
        let number = i + 1;
        let trimmed = raw.trim_start();

        // Fences open and close blocks.
        if pending.is_none() {
            if let Some((marker, _)) = &fence {
                if trimmed.starts_with(marker.as_str())
                    && trimmed
                        .trim_start_matches(marker.chars().next().unwrap())
                        .trim()
                        .is_empty()
                {
                    fence = None;
                    prev_blank = false;
                    continue;
                }
            } else if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
                let ch = trimmed.chars().next().unwrap();
                let marker: String = trimmed.chars().take_while(|&c| c == ch).collect();
                let tag = trimmed[marker.len()..]
                    .split(|c: char| c.is_whitespace() || c == ',' || c == '{')
                    .next()
                    .unwrap_or("")
                    .to_ascii_lowercase();
                let kind = match tag.as_str() {
                    "sh" | "bash" | "shell" => Block::Shell,
                    "console" => Block::Console,
                    "" => Block::Plain,
                    _ => Block::Other,
                };
                fence = Some((marker, kind));
                in_indented = false;
                continue;
            }
        }

        let block = match &fence {
            Some((_, kind)) => *kind,
            None => {
                let indented = raw.starts_with("    ") || raw.starts_with('\t');
                in_indented = indented && !trimmed.is_empty() && (prev_blank || in_indented);
                prev_blank = trimmed.is_empty();
                if in_indented || pending.is_some() {
                    Block::Plain
                } else {
                    Block::Other
                }
            }
        };

        let (first, mut text, block) = match pending.take() {
            Some((first, text, block)) => (first, text + " ", block),
            None => {
                let wanted = match block {
                    Block::Shell => true,
                    Block::Console => trimmed.starts_with("$ "),
                    Block::Plain => is_marionette_line(trimmed),
                    Block::Other => false,
                };
                if !wanted {
                    continue;
                }
                (number, String::new(), block)
            }
        };

        let body = strip_comment(raw).trim_end();
        if let Some(head) = body.strip_suffix('\\') {
            text.push_str(head.trim());
            pending = Some((first, text, block));
            continue;
        }
        text.push_str(body.trim());
        let text = text.strip_prefix("$ ").unwrap_or(&text).trim().to_string();
        if !text.is_empty() {
            out.push(DocLine { line: first, text });
        }
    }
    out
}

/// Splits a command line into words (single and double quotes group, and are removed).
fn split_words(text: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut quote = None;
    let mut in_word = false;
    for c in text.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => word.push(c),
            None if c == '\'' || c == '"' => {
                quote = Some(c);
                in_word = true;
            }
            None if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut word));
                    in_word = false;
                }
            }
            None => {
                word.push(c);
                in_word = true;
            }
        }
    }
    if in_word {
        words.push(word);
    }
    words
}

/// Whether a word is a placeholder (`FILE`, `NAME_OR_INDEX`, `T`, `…`, `<x>`, `a|b`, `[`).
fn placeholder(word: &str) -> bool {
    if ["…", "...", "<", ">", "[", "]", "|"]
        .iter()
        .any(|p| word.contains(p))
    {
        return true;
    }
    if word.len() == 1 && word.chars().all(|c| c.is_ascii_uppercase()) {
        return true;
    }
    word.split(|c: char| !c.is_ascii_alphabetic())
        .any(|w| w.len() >= 3 && w.chars().all(|c| c.is_ascii_uppercase()))
}

/// Drops balanced `[--flag …]` groups; `None` when a group is not an optional flag group.
fn drop_optional_groups(words: &[String]) -> Option<Vec<String>> {
    let mut kept = Vec::new();
    let mut depth = 0usize;
    for w in words {
        let opens = w.matches('[').count();
        let closes = w.matches(']').count();
        if depth == 0 && opens > 0 {
            if !w.starts_with("[--") {
                return None;
            }
        } else if depth == 0 {
            if closes > 0 {
                return None;
            }
            kept.push(w.clone());
            continue;
        }
        depth = (depth + opens).checked_sub(closes)?;
    }
    (depth == 0).then_some(kept)
}

fn plan(text: &str) -> Plan {
    let mut words = split_words(text);
    let mut env = Vec::new();
    while let Some(first) = words.first() {
        match first.split_once('=') {
            Some((name, value))
                if !name.is_empty()
                    && name
                        .chars()
                        .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_') =>
            {
                env.push((name.to_string(), value.to_string()));
                words.remove(0);
            }
            _ => break,
        }
    }
    let Some(program) = words.first().cloned() else {
        return Plan::Skip("empty".into());
    };
    let args: Vec<String> = match program.as_str() {
        p if p.starts_with('[') => return Plan::Skip("usage synopsis (options list)".into()),
        "marionette" => words[1..].to_vec(),
        "cargo" => {
            let sub = words.get(1).map(String::as_str).unwrap_or("");
            if sub != "run" {
                return Plan::Skip(format!("`cargo {sub}`, not a marionette command"));
            }
            let dashdash = words.iter().position(|w| w == "--");
            let opts = &words[..dashdash.unwrap_or(words.len())];
            if let Some(at) = opts.iter().position(|w| w == "--example") {
                let example = opts.get(at + 1).map(String::as_str).unwrap_or("?");
                return Plan::Skip(format!(
                    "an example (`{example}`), not the marionette binary"
                ));
            }
            let cli = opts
                .windows(2)
                .any(|w| (w[0] == "-p" || w[0] == "--package") && w[1] == "marionette-cli")
                || opts.iter().any(|w| w == "--package=marionette-cli");
            match (cli, dashdash) {
                (true, Some(at)) => words[at + 1..].to_vec(),
                _ => return Plan::Skip("`cargo run` of something else".into()),
            }
        }
        "apt-get" | "apt" | "sudo" => return Plan::Skip("package installation".into()),
        other => return Plan::Skip(format!("`{other}`, not a marionette command")),
    };
    if args.is_empty() {
        return Plan::Skip("no subcommand".into());
    }
    if !args.iter().any(|w| placeholder(w)) {
        return Plan::Run {
            env,
            args,
            trimmed: false,
        };
    }
    match drop_optional_groups(&args) {
        Some(kept) if !kept.is_empty() && !kept.iter().any(|w| placeholder(w)) => Plan::Run {
            env,
            args: kept,
            trimmed: true,
        },
        _ => Plan::Skip("placeholders".into()),
    }
}

/// Bounds a command that would be too slow for a test run; says how, if it did.
///
/// `bench` times crowds of 1,000 and 10,000 characters on 1 and 2 threads by default: it
/// runs here with `--characters 10 --threads 1 --distinct-clips 4` (unless the document
/// gives sizes).
fn bound(args: &mut Vec<String>) -> Option<String> {
    if args.first().map(String::as_str) != Some("bench") {
        return None;
    }
    let mut added = Vec::new();
    for (flag, value) in [
        ("--characters", "10"),
        ("--threads", "1"),
        ("--distinct-clips", "4"),
    ] {
        if !args
            .iter()
            .any(|a| a == flag || a.starts_with(&format!("{flag}=")))
        {
            args.push(flag.into());
            args.push(value.into());
            added.push(format!("{flag} {value}"));
        }
    }
    (!added.is_empty()).then(|| format!(" (bounded for the test: {})", added.join(" ")))
}

fn non_trivial(path: &Path) -> Result<(), String> {
    let meta = fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if meta.is_dir() {
        let files = fs::read_dir(path)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .filter_map(Result::ok)
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .count();
        if files == 0 {
            return Err(format!("{} is an empty folder", path.display()));
        }
    } else if meta.len() <= 100 {
        return Err(format!("{} has only {} bytes", path.display(), meta.len()));
    }
    Ok(())
}

fn tail(text: &str, lines: usize) -> String {
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

/// Runs one planned command in `root`, outputs under `scratch`. `Err` says why it failed.
fn run_one(
    root: &Path,
    scratch: &Path,
    logs: &Path,
    env: &[(String, String)],
    args: &[String],
) -> Result<(String, Duration), String> {
    let mut argv = Vec::new();
    let mut outputs = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let (flag, value) = if a == "--out" {
            let Some(v) = it.next() else {
                return Err("`--out` without a value".into());
            };
            (true, v.clone())
        } else if let Some(v) = a.strip_prefix("--out=") {
            (true, v.to_string())
        } else {
            (false, a.clone())
        };
        if flag {
            let dir = value.ends_with('/');
            let rel = Path::new(value.trim_end_matches('/'));
            let rel = if rel.is_absolute() {
                PathBuf::from(rel.file_name().ok_or("`--out /`")?)
            } else {
                rel.to_path_buf()
            };
            let target = scratch.join(&rel);
            if let Some(parent) = target.parent() {
                fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
            }
            if target.is_dir() {
                let _ = fs::remove_dir_all(&target);
            } else {
                let _ = fs::remove_file(&target);
            }
            let mut s = target.display().to_string();
            if dir {
                s.push('/');
            }
            argv.push("--out".to_string());
            argv.push(s);
            outputs.push(target);
        } else if !value.starts_with('-') && scratch.join(&value).exists() {
            // An earlier command of this document wrote it.
            argv.push(scratch.join(&value).display().to_string());
        } else {
            argv.push(value);
        }
    }

    let stdout_path = logs.join("stdout");
    let stderr_path = logs.join("stderr");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_marionette"));
    cmd.args(&argv)
        .current_dir(root)
        .stdin(Stdio::null())
        .stdout(fs::File::create(&stdout_path).unwrap())
        .stderr(fs::File::create(&stderr_path).unwrap());
    if std::env::var_os("WGPU_BACKEND").is_none() {
        cmd.env("WGPU_BACKEND", "vulkan");
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    let shown = format!("marionette {}", argv.join(" "));
    let start = Instant::now();
    let mut child = cmd.spawn().map_err(|e| format!("{shown}: spawn: {e}"))?;
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if start.elapsed() > COMMAND_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "{shown}\n  took longer than {} s (killed)",
                COMMAND_LIMIT.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let took = start.elapsed();
    let stderr = fs::read_to_string(&stderr_path).unwrap_or_default();
    if !status.success() {
        return Err(format!(
            "{shown}\n  exited with {status}; stderr:\n{}",
            tail(&stderr, 8)
        ));
    }
    for out in &outputs {
        non_trivial(out).map_err(|e| format!("{shown}\n  output: {e}"))?;
    }
    Ok((shown, took))
}

#[test]
fn documented_commands_run() {
    let root = repo_root();
    let unique = format!(
        "marionette-docs-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    );
    let temp = std::env::temp_dir().join(unique);
    let logs = temp.join("logs");
    fs::create_dir_all(&logs).unwrap();
    eprintln!("outputs under {}", temp.display());

    let mut ran = 0;
    let mut skipped = 0;
    let mut failures = Vec::new();
    let mut slow_ones = Vec::new();
    let started = Instant::now();
    for doc in documents(&root) {
        let name = doc
            .strip_prefix(&root)
            .unwrap_or(&doc)
            .display()
            .to_string();
        let text = fs::read_to_string(&doc).unwrap_or_else(|e| panic!("{name}: {e}"));
        let scratch = temp.join(name.replace(['/', '.'], "_"));
        fs::create_dir_all(&scratch).unwrap();
        for DocLine { line, text } in command_lines(&text) {
            match plan(&text) {
                Plan::Skip(why) => {
                    skipped += 1;
                    eprintln!("skip {name}:{line}: {why}: {text}");
                }
                Plan::Run {
                    env,
                    mut args,
                    trimmed,
                } => {
                    ran += 1;
                    let mut note = String::new();
                    if trimmed {
                        note.push_str(" (optional [...] groups dropped)");
                    }
                    if let Some(how) = bound(&mut args) {
                        note.push_str(&how);
                    }
                    match run_one(&root, &scratch, &logs, &env, &args) {
                        Ok((shown, took)) => {
                            let slow = if took > SLOW { " SLOW" } else { "" };
                            eprintln!(
                                "ok   {name}:{line} ({:.1} s{slow}){note}: {shown}",
                                took.as_secs_f64()
                            );
                            if took > SLOW {
                                slow_ones
                                    .push(format!("{name}:{line} {:.1} s", took.as_secs_f64()));
                            }
                        }
                        Err(why) => {
                            eprintln!("FAIL {name}:{line}{note}: {why}");
                            failures.push(format!("{name}:{line}: `{text}`{note}\n  {why}"));
                        }
                    }
                }
            }
        }
    }
    eprintln!(
        "{ran} commands run, {skipped} skipped, {} failed, {:.1} s",
        failures.len(),
        started.elapsed().as_secs_f64()
    );
    if !slow_ones.is_empty() {
        eprintln!("slower than {} s: {}", SLOW.as_secs(), slow_ones.join(", "));
    }
    let _ = fs::remove_dir_all(&temp);
    assert!(ran > 0, "no documented commands found");
    assert!(
        failures.is_empty(),
        "{} documented command(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn parser_reads_blocks_continuations_comments_and_placeholders() {
    let md = "\
Intro `marionette info FILE` inline is not a command.

```sh
# comment only
marionette info assets/gltf/Fox.glb   # trailing comment
WGPU_BACKEND=vulkan marionette render a.glb --clip Run \\
    --out x.gif --size 8x8
cargo run --release -p marionette-cli -- stats a.glb
cargo run --release -p marionette-cli --example crowd -- a b
cargo test --workspace
apt-get install x
marionette sample FILE --time T
marionette stats a.glb [--clip NAME] [--json]
```

```json
{\"marionette \": 1}
```

```
$ marionette info b.glb
b.glb (glTF 2.0)
```

    marionette compress c.bvh --out c.mcc
    not a command
";
    let lines = command_lines(md);
    let texts: Vec<(usize, &str)> = lines.iter().map(|l| (l.line, l.text.as_str())).collect();
    assert_eq!(
        texts,
        vec![
            (5, "marionette info assets/gltf/Fox.glb"),
            (
                6,
                "WGPU_BACKEND=vulkan marionette render a.glb --clip Run --out x.gif --size 8x8"
            ),
            (8, "cargo run --release -p marionette-cli -- stats a.glb"),
            (
                9,
                "cargo run --release -p marionette-cli --example crowd -- a b"
            ),
            (10, "cargo test --workspace"),
            (11, "apt-get install x"),
            (12, "marionette sample FILE --time T"),
            (13, "marionette stats a.glb [--clip NAME] [--json]"),
            (21, "marionette info b.glb"),
            (25, "marionette compress c.bvh --out c.mcc"),
        ]
    );
    let words = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
    assert_eq!(
        plan(texts[1].1),
        Plan::Run {
            env: vec![("WGPU_BACKEND".into(), "vulkan".into())],
            args: words("render a.glb --clip Run --out x.gif --size 8x8"),
            trimmed: false
        }
    );
    assert_eq!(
        plan(texts[2].1),
        Plan::Run {
            env: vec![],
            args: words("stats a.glb"),
            trimmed: false
        }
    );
    assert!(matches!(plan(texts[3].1), Plan::Skip(_)));
    assert!(matches!(plan(texts[4].1), Plan::Skip(_)));
    assert!(matches!(plan(texts[5].1), Plan::Skip(_)));
    assert!(matches!(plan(texts[6].1), Plan::Skip(_)));
    assert_eq!(
        plan(texts[7].1),
        Plan::Run {
            env: vec![],
            args: words("stats a.glb"),
            trimmed: true
        }
    );
    assert!(matches!(
        plan("marionette render FILE [--clip NAME_OR_INDEX[:WEIGHT] | --rest] --out OUT.gif"),
        Plan::Skip(_)
    ));
    assert!(matches!(
        plan("marionette render a.json --out pp.gif [--loop once|repeat]"),
        Plan::Run { trimmed: true, .. }
    ));
}
