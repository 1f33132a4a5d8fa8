//! Every `.mcc` container version this build reads, from committed files: each file under
//! `tests/fixtures/mcc/` (named `v<version>_<what>.mcc`) must read, sample as recorded in its
//! `.samples` file when it was written, and refuse any flipped byte with a one-line error.

use marionette_core::compress::{CompressedAsset, ContainerVersion, DecompressionJob};
use std::path::{Path, PathBuf};

fn fixtures() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mcc");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcc"))
        .collect();
    files.sort();
    files
}

fn version_of_name(path: &Path) -> u16 {
    let name = path.file_name().unwrap().to_str().unwrap();
    name[1..name.find('_').unwrap()].parse().unwrap()
}

/// One recorded sample: clip, time, joint (`None` for the weights), values.
type Recorded = (usize, f32, Option<usize>, Vec<f32>);

/// Recorded samples. Lines `time joint values…` or `time weights values…` sample the
/// current clip, 0 until a line `clip N` names another.
fn recorded(path: &Path) -> Vec<Recorded> {
    let text = std::fs::read_to_string(path.with_extension("samples")).unwrap();
    let mut clip = 0;
    let mut out = Vec::new();
    for l in text.lines() {
        if l.starts_with('#') || l.trim().is_empty() {
            continue;
        }
        if let Some(n) = l.strip_prefix("clip ") {
            clip = n.trim().parse().unwrap();
            continue;
        }
        let mut f = l.split_whitespace();
        let time: f32 = f.next().unwrap().parse().unwrap();
        let what = f.next().unwrap();
        let joint = (what != "weights").then(|| what.parse().unwrap());
        out.push((clip, time, joint, f.map(|v| v.parse().unwrap()).collect()));
    }
    out
}

#[test]
fn every_version_has_a_fixture() {
    let versions: Vec<u16> = fixtures().iter().map(|p| version_of_name(p)).collect();
    for v in [ContainerVersion::V1, ContainerVersion::V2] {
        assert!(versions.contains(&(v as u16)), "no fixture for {v:?}");
    }
    assert_eq!(
        ContainerVersion::LATEST as u16,
        *versions.iter().max().unwrap()
    );
}

#[test]
fn fixtures_read_and_sample_as_recorded() {
    for path in fixtures() {
        let bytes = std::fs::read(&path).unwrap();
        let version = u16::from_le_bytes([bytes[4], bytes[5]]);
        assert_eq!(version, version_of_name(&path), "{}", path.display());
        let asset = CompressedAsset::from_bytes(&bytes)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let offsets: Vec<u32> = asset.morph_slots.iter().map(|s| s.offset).collect();
        let samples = recorded(&path);
        assert!(samples.len() >= 5, "{}", path.display());
        let mut clips_checked = vec![false; asset.clips.len()];
        for (index, time, joint, values) in samples {
            let clip = &asset.clips[index].clip;
            clips_checked[index] = true;
            let mut local = asset.skeleton.rest_pose().to_vec();
            let mut weights = asset.rest_weights.clone();
            DecompressionJob {
                clip,
                time,
                local: &mut local,
                weights: &mut weights,
                weight_offsets: &offsets,
            }
            .run()
            .unwrap();
            let got: Vec<f32> = match joint {
                Some(j) => {
                    let x = local[j];
                    let mut v = x.translation.to_array().to_vec();
                    v.extend(x.rotation.to_array());
                    v.extend(x.scale.to_array());
                    v
                }
                None => weights,
            };
            assert_eq!(got.len(), values.len(), "{} t {time}", path.display());
            for (g, w) in got.iter().zip(&values) {
                // Written with `{:?}` (shortest round trip): the same decoder gives the same
                // floats; 1e-6 relative leaves room for a reordered but equivalent decoder.
                assert!(
                    (g - w).abs() <= 1e-6 * w.abs().max(1.0),
                    "{} t {time} joint {joint:?}: {g} vs recorded {w}",
                    path.display()
                );
            }
        }
        assert!(
            clips_checked.iter().all(|&c| c),
            "{}: a clip without samples",
            path.display()
        );
    }
}

#[test]
fn a_flipped_byte_anywhere_is_refused_with_one_line() {
    for path in fixtures() {
        let bytes = std::fs::read(&path).unwrap();
        let step = (bytes.len() / 200).max(1);
        for at in (0..16).chain((16..bytes.len()).step_by(step)) {
            for bit in [0x01u8, 0x80] {
                let mut bad = bytes.clone();
                bad[at] ^= bit;
                let e = match CompressedAsset::from_bytes(&bad) {
                    Ok(_) => panic!("{}: byte {at} ^ {bit:#x} was accepted", path.display()),
                    Err(e) => e.to_string(),
                };
                assert!(e.starts_with("compressed clip file:"), "{e}");
                assert!(!e.contains('\n'), "{e}");
            }
        }
        for cut in [0, 1, 15, 16, bytes.len() / 2, bytes.len() - 1] {
            let e = CompressedAsset::from_bytes(&bytes[..cut])
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("compressed clip file:") && !e.contains('\n'),
                "{e}"
            );
        }
    }
}

/// A container read from a memory map plays in place: every clip's buffer lies inside the
/// mapped file (no copy), and samples as the same container read from a `Vec`. (The
/// fixture's clips are older buffer versions, which are converted on read: it is written
/// again first, as this build writes it.)
#[test]
fn a_memory_mapped_container_is_read_in_place() {
    use marionette_core::compress::{CompressedSampler, SharedBytes};
    use marionette_core::soa::SoaTransform;
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mcc/v2_fox.mcc");
    let current = CompressedAsset::from_bytes(&std::fs::read(&fixture).unwrap())
        .unwrap()
        .to_bytes();
    let path = std::env::temp_dir().join(format!("marionette-mmap-{}.mcc", std::process::id()));
    std::fs::write(&path, &current).unwrap();
    let file = std::fs::File::open(&path).unwrap();
    // SAFETY: the fixture is not modified while mapped (a read-only file of the repository).
    let map = unsafe { memmap2::Mmap::map(&file) }.unwrap();
    let (start, len) = (map.as_ptr() as usize, map.len());
    let shared: SharedBytes = std::sync::Arc::new(map);
    let mapped = CompressedAsset::from_shared(shared).unwrap();
    let copied = CompressedAsset::from_bytes(&current).unwrap();
    std::fs::remove_file(&path).ok();
    assert!(mapped.clips.len() >= 2);
    let rest = mapped.skeleton.rest_pose().to_vec();
    for (m, c) in mapped.clips.iter().zip(&copied.clips) {
        let b = m.clip.as_bytes();
        let at = b.as_ptr() as usize;
        assert!(
            at >= start && at + b.len() <= start + len,
            "clip '{}' was copied out of the map",
            m.name
        );
        assert_eq!(b, c.clip.as_bytes());
        let (sm, sc) = (
            CompressedSampler::new(&m.clip, &rest).unwrap(),
            CompressedSampler::new(&c.clip, &rest).unwrap(),
        );
        let (mut km, mut kc) = (sm.cursor(), sc.cursor());
        let mut pm = vec![SoaTransform::IDENTITY; sm.group_count()];
        let mut pc = pm.clone();
        for i in 0..30 {
            let t = i as f32 * 0.07;
            sm.sample(&mut km, t, &mut pm);
            sc.sample(&mut kc, t, &mut pc);
            assert_eq!(pm, pc, "clip '{}' at {t}", m.name);
        }
    }
}

/// A range past the shared buffer, or a buffer that is not a clip, is refused with one line.
#[test]
fn a_shared_range_outside_the_buffer_is_refused() {
    use marionette_core::compress::{CompressedClip, SharedBytes};
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mcc/v2_fox.mcc");
    let bytes = std::fs::read(fixture).unwrap();
    let len = bytes.len();
    let shared: SharedBytes = std::sync::Arc::new(bytes);
    let err = CompressedClip::from_shared(shared.clone(), 16..len + 1).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("shared buffer range") && !msg.contains('\n'),
        "{msg}"
    );
    // The container's own header is not a clip buffer.
    let err = CompressedClip::from_shared(shared, 0..len).unwrap_err();
    assert!(err.to_string().contains("magic"), "{err}");
}
