//! cloth.mdd against values read independently from its bytes; PC2 write→read round trip;
//! bad input (truncated, counts that disagree with the size) and a corruption proptest.

use marionette_core::glam::Vec3;
use marionette_core::LoopMode;
use marionette_pointcache::{
    load_mdd, load_pc2, read_mdd, read_pc2, save_pc2, write_pc2, Pc2, PointCacheError,
};
use std::path::{Path, PathBuf};

fn cloth_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/pointcache/cloth.mdd")
}

/// Big-endian f32 at byte `o`, read by hand.
fn f32_at(b: &[u8], o: usize) -> f32 {
    f32::from_bits(u32::from_be_bytes(b[o..o + 4].try_into().unwrap()))
}

#[test]
fn cloth_counts_times_and_chosen_vertices() {
    let bytes = std::fs::read(cloth_path()).unwrap();
    let frames_hdr = i32::from_be_bytes(bytes[0..4].try_into().unwrap()) as usize;
    let verts_hdr = i32::from_be_bytes(bytes[4..8].try_into().unwrap()) as usize;
    assert_eq!((frames_hdr, verts_hdr), (41, 2500));
    let m = load_mdd(&cloth_path()).unwrap();
    assert_eq!(m.frame_count(), 41, "the declared frames are kept");
    assert_eq!(m.vertex_count, 2500);
    // One undeclared frame of vectors follows: 2500 × 12 bytes, reported, not read.
    assert_eq!(m.trailing_bytes, 30_000);
    assert_eq!(m.warnings.len(), 1);
    assert!(m.warnings[0].contains("30000 bytes (1 whole frame(s))"));
    for f in 0..41 {
        assert_eq!(m.frame_times_secs[f], f32_at(&bytes, 8 + 4 * f), "time {f}");
    }
    assert_eq!(m.frame_times_secs[0], 0.0);
    assert!((m.frame_times_secs[40] - 40.0 / 24.0).abs() < 1e-5);
    let base = 8 + 4 * 41;
    let cache = m.to_cache().unwrap();
    let mut out = vec![Vec3::ZERO; 2500];
    for &f in &[0usize, 1, 20, 40] {
        cache
            .sample_local(f64::from(cache.frame_times_secs()[f]), &mut out)
            .unwrap();
        for &v in &[0usize, 1, 49, 1275, 2499] {
            let o = base + (f * 2500 + v) * 12;
            let want = Vec3::new(
                f32_at(&bytes, o),
                f32_at(&bytes, o + 4),
                f32_at(&bytes, o + 8),
            );
            assert_eq!(m.positions[f * 2500 + v], want, "frame {f} vertex {v}");
            assert_eq!(
                out[v], want,
                "sampled at frame {f} time: vertex {v} exactly"
            );
        }
    }
    // Halfway between frames 20 and 21 is the midpoint, within f32 rounding.
    let (t20, t21) = (cache.frame_times_secs()[20], cache.frame_times_secs()[21]);
    cache
        .sample_local(f64::from((t20 + t21) * 0.5), &mut out)
        .unwrap();
    for v in [0usize, 1275, 2499] {
        let a = m.positions[20 * 2500 + v];
        let b = m.positions[21 * 2500 + v];
        assert!((out[v] - (a + b) * 0.5).length() < 1e-4, "vertex {v}");
    }
    // Looping through the shared playback mapping: one duration later, the same frame.
    let pb = cache.playback(0.0, 1.0, LoopMode::Repeat, None).unwrap();
    let mut looped = vec![Vec3::ZERO; 2500];
    cache
        .sample(
            &pb,
            f64::from(cache.duration_secs()) + f64::from(t20),
            &mut looped,
        )
        .unwrap();
    cache.sample_local(f64::from(t20), &mut out).unwrap();
    let worst = looped
        .iter()
        .zip(&out)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn cloth_to_pc2_and_back_is_bit_exact() {
    let m = load_mdd(&cloth_path()).unwrap();
    let pc2 = Pc2 {
        vertex_count: m.vertex_count,
        start_frame: 0.0,
        sample_rate: 1.0,
        positions: m.positions.clone(),
    };
    let path = std::env::temp_dir().join(format!("marionette-cloth-{}.pc2", std::process::id()));
    save_pc2(&pc2, &path).unwrap();
    let back = load_pc2(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    assert_eq!(back, pc2);
    assert_eq!(back.sample_count(), 41);
    let cache = back.to_cache(24.0).unwrap();
    assert_eq!(cache.frame_count(), 41);
    assert_eq!(cache.frame(7).unwrap(), &m.positions[7 * 2500..8 * 2500]);
}

#[test]
fn truncated_and_inconsistent_files_are_errors() {
    let bytes = std::fs::read(cloth_path()).unwrap();
    let declared = 8 + 41 * 4 + 41 * 2500 * 12;
    for cut in [0, 3, 7, 8, 100, 172, 173, declared - 1] {
        let e = read_mdd(&bytes[..cut]).unwrap_err();
        assert!(
            matches!(e, PointCacheError::Truncated { .. }),
            "cut {cut}: {e}"
        );
        assert!(e.to_string().starts_with("MDD: file is"), "{e}");
    }
    // A vertex count that makes the positions larger than the file.
    let mut big = bytes.clone();
    big[4..8].copy_from_slice(&3000i32.to_be_bytes());
    let e = read_mdd(&big).unwrap_err();
    assert!(e.to_string().contains("too short"), "{e}");
    // Trailing bytes that are not whole frames.
    let mut odd = bytes[..declared].to_vec();
    odd.extend_from_slice(&[1, 2, 3]);
    assert!(matches!(
        read_mdd(&odd),
        Err(PointCacheError::SizeMismatch { .. })
    ));
    // Huge counts never allocate.
    let mut huge = bytes[..declared].to_vec();
    huge[0..4].copy_from_slice(&i32::MAX.to_be_bytes());
    huge[4..8].copy_from_slice(&i32::MAX.to_be_bytes());
    assert!(read_mdd(&huge).is_err());
    // PC2: truncated, too long, counts that disagree.
    let pc2 = Pc2 {
        vertex_count: 3,
        start_frame: 1.0,
        sample_rate: 0.5,
        positions: (0..12).map(|i| Vec3::splat(i as f32)).collect(),
    };
    let b = write_pc2(&pc2).unwrap();
    for cut in [0, 11, 31, 32, b.len() - 1] {
        assert!(read_pc2(&b[..cut]).is_err(), "cut {cut}");
    }
    let mut lie = b.clone();
    lie[28..32].copy_from_slice(&5i32.to_le_bytes());
    let e = read_pc2(&lie).unwrap_err();
    assert!(e.to_string().contains("too short for the positions"), "{e}");
    let mut neg = b;
    neg[16..20].copy_from_slice(&(-3i32).to_le_bytes());
    let e = read_pc2(&neg).unwrap_err();
    assert_eq!(e.to_string(), "PC2: vertex count is -3, must be > 0");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
    #[test]
    fn corrupted_point_caches_never_panic(
        cut in 0usize..2000,
        at in 0usize..2000,
        byte in proptest::prelude::any::<u8>(),
        pc2 in proptest::prelude::any::<bool>(),
    ) {
        // A small cache of either format, truncated and with one byte changed.
        let cache = Pc2 {
            vertex_count: 7,
            start_frame: 0.0,
            sample_rate: 1.0,
            positions: (0..7 * 5).map(|i| Vec3::new(i as f32, 1.0, -2.0)).collect(),
        };
        let mut b = if pc2 {
            write_pc2(&cache).unwrap()
        } else {
            let mut m = Vec::new();
            m.extend_from_slice(&5i32.to_be_bytes());
            m.extend_from_slice(&7i32.to_be_bytes());
            for f in 0..5 {
                m.extend_from_slice(&(f as f32 / 24.0).to_be_bytes());
            }
            for p in &cache.positions {
                for c in p.to_array() {
                    m.extend_from_slice(&c.to_be_bytes());
                }
            }
            m
        };
        b.truncate(cut.min(b.len()));
        if !b.is_empty() {
            let i = at % b.len();
            b[i] = byte;
        }
        if pc2 {
            if let Ok(p) = read_pc2(&b) {
                let _ = p.to_cache(24.0);
            }
        } else if let Ok(m) = read_mdd(&b) {
            let _ = m.to_cache();
        }
    }
}
