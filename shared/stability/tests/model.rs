//! The classifier's model file: it round-trips, every kind of damage is refused with a
//! one-line error naming the file, and the committed model gives the training run's verdicts
//! on its reference frames.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use stability::features::{self, FeatureSet, DESCRIPTOR_LEN};
use stability::file::HEADER_LEN;
use stability::model::{Provenance, RbfSvm, ReferenceFrame};
use stability::{FrameRecord, ModelError, StabilityModel};
use std::path::{Path, PathBuf};

/// A frame touching the F1 and F2 fingertips and the palm.
fn frame(shift: f32) -> FrameRecord {
    let mut readings = vec![0.0; 96];
    let mut contacts = Vec::new();
    let mut cells = Vec::new();
    for (k, cell) in [2u8, 5, 8, 26, 29, 75, 80].iter().enumerate() {
        readings[*cell as usize] = 0.2 + 0.1 * k as f32;
        contacts.push([k as f32 * 7.0 + shift, 40.0 - shift, 60.0 + k as f32]);
        cells.push(*cell);
    }
    FrameRecord {
        joints: [0.1, 1.0 + shift / 100.0, 1.1, 0.9, 0.33, 0.36, 0.3],
        readings,
        contacts,
        cells,
    }
}

/// A small model with made-up weights, its reference frames' decisions computed by itself.
fn model(set: FeatureSet) -> StabilityModel {
    let words = 6;
    let codebook: Vec<[f32; DESCRIPTOR_LEN]> = (0..words)
        .map(|k| std::array::from_fn(|i| ((k * 7 + i) % 5) as f32 * 0.3 - 0.5))
        .collect();
    let dim = set.len(if set.uses_codebook() { words } else { 0 });
    let support: Vec<f32> = (0..3 * dim)
        .map(|i| ((i % 11) as f32 - 5.0) * 0.2)
        .collect();
    let mut m = StabilityModel {
        features: set,
        codebook: if set.uses_codebook() {
            codebook
        } else {
            Vec::new()
        },
        mean: (0..dim).map(|i| i as f32 * 0.01).collect(),
        scale: vec![0.5; dim],
        svm: RbfSvm {
            dim,
            support,
            coef: vec![0.7, -1.2, 0.4],
            rho: 0.05,
            kernel_width: 2.0 * dim as f32,
        },
        threshold: 0.1,
        confidently_unstable_at: -0.4,
        provenance: Provenance {
            data_crc: 7,
            samples: 3,
            c: 10.0,
            kernel_width: 2.0 * dim as f64,
            target_precision: 0.95,
            target_unstable_precision: 0.95,
        },
        reference: Vec::new(),
    };
    m.reference = (0..4)
        .map(|k| {
            let frame = frame(k as f32 * 3.0);
            ReferenceFrame {
                decision: m.decision(&frame.to_frame()),
                frame,
            }
        })
        .collect();
    m
}

/// A file in a folder of `test`'s own: the tests run in parallel and each removes its folder.
fn scratch(test: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "stability-model-test-{}-{test}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn a_model_file_round_trips_with_the_same_decisions() {
    for set in FeatureSet::ALL {
        let m = model(set);
        let path = scratch("round_trip", &format!("{}.model", set.name()));
        m.save(&path).unwrap();
        let back = StabilityModel::load(&path).unwrap();
        assert_eq!(back, m, "{}", set.name());
        for r in &m.reference {
            let f = r.frame.to_frame();
            assert_eq!(back.decision(&f), m.decision(&f));
            assert_eq!(
                back.judge(&f, 0).unwrap().stable,
                (r.decision >= m.threshold) as u32
            );
        }
        // The feature vector has the length the model's shapes say.
        assert_eq!(
            m.features(&m.reference[0].frame.to_frame()).len(),
            m.svm.dim
        );
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }
}

/// Loads `bytes` written at `path` and returns the one-line error.
fn refused(path: &Path, bytes: &[u8]) -> String {
    std::fs::write(path, bytes).unwrap();
    let e = StabilityModel::load(path).unwrap_err().to_string();
    assert!(
        e.starts_with(&path.display().to_string()),
        "names the file: {e}"
    );
    assert!(!e.contains('\n'), "one line: {e}");
    e
}

#[test]
fn damaged_and_mismatched_model_files_are_refused_clearly() {
    let path = scratch("refused", "good.model");
    let m = model(FeatureSet::Combined);
    m.save(&path).unwrap();
    let good = std::fs::read(&path).unwrap();
    let bad = scratch("refused", "bad.model");

    assert!(refused(&bad, &[]).contains("empty file"));
    assert!(
        refused(&bad, b"TGRASPDB and more bytes than a header holds....").contains("bad magic")
    );
    assert!(refused(&bad, &good[..good.len() - 10]).contains("truncated"));
    let mut longer = good.clone();
    longer.extend_from_slice(&[0; 4]);
    assert!(refused(&bad, &longer).contains("past the payload"));
    let mut flipped = good.clone();
    flipped[HEADER_LEN + 40] ^= 0x55;
    assert!(refused(&bad, &flipped).contains("checksum mismatch"));
    let mut reserved = good.clone();
    reserved[30] = 1;
    let e = refused(&bad, &reserved);
    assert!(e.contains("reserved bytes 28-31"), "{e}");
    let mut version = good.clone();
    version[8] = 9;
    let e = refused(&bad, &version);
    assert!(
        e.contains("format version 9")
            && e.contains(&format!("reads {}", stability::model::MODEL_FILE.version)),
        "{e}"
    );

    // Well framed, but its shapes disagree: refused after decoding.
    let mut short = m.clone();
    short.mean.pop();
    short.save(&bad).unwrap();
    let e = StabilityModel::load(&bad).unwrap_err();
    assert!(matches!(e, ModelError::Inconsistent { .. }), "{e}");
    assert!(e.to_string().contains("mean"), "{e}");

    // A reference frame whose decision the model no longer gives.
    let mut drifted = m.clone();
    drifted.reference[1].decision += 0.5;
    drifted.save(&bad).unwrap();
    let e = StabilityModel::load(&bad).unwrap_err().to_string();
    assert!(e.contains("reference frame 1"), "{e}");
    assert!(!Path::new(&format!("{}.tmp", bad.display())).exists());
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn the_committed_model_gives_the_training_runs_verdicts_on_its_reference_frames() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/stability-v2.model");
    // `load` recomputes every reference frame's decision and refuses a model that disagrees.
    let m = StabilityModel::load(&path).unwrap();
    assert!(
        m.reference.len() >= 10,
        "{} reference frames",
        m.reference.len()
    );
    let mut stable = 0;
    for r in &m.reference {
        let f = r.frame.to_frame();
        let d = m.decision(&f);
        assert!((d - r.decision).abs() <= 1e-4 * (1.0 + r.decision.abs()));
        let v = m.judge(&f, 0).unwrap();
        assert_eq!(v.stable, (r.decision >= m.threshold) as u32);
        assert!((v.score - (r.decision - m.threshold)).abs() < 1e-4);
        assert_eq!(
            v.confidently_unstable,
            (r.decision <= m.confidently_unstable_at) as u32,
            "decision {} against the level {}",
            r.decision,
            m.confidently_unstable_at
        );
        assert_eq!(v.validate(), Ok(()));
        stable += v.stable;
    }
    // The reference set holds both verdicts, so it pins the threshold as well.
    assert!(
        stable > 0 && (stable as usize) < m.reference.len(),
        "{stable} stable"
    );
    assert_eq!(m.svm.dim, m.features.len(m.codebook.len()));
    assert!(m.confidently_unstable_at < m.threshold);
    // An empty frame is a dropped grasp.
    let empty = ipc::TactileFrame::empty(ipc::Header::default());
    assert_eq!(m.judge(&empty, 0).unwrap().stable, 0);
    assert_eq!(features::pad_normals(&hand::HandJoints::open(0.0)).len(), 4);
}

mod fuzz {
    //! Arbitrary bytes as a model file: as they come, as a good file with bytes changed, and
    //! as a well-framed file (good header and checksum) around an arbitrary payload, so that
    //! decoding and the shape checks are reached too. Never a panic; every refusal one line
    //! naming the file.

    use super::*;
    use proptest::prelude::*;
    use stability::file;
    use stability::model::MODEL_FILE;

    fn fuzz_dir() -> PathBuf {
        // Its own folder: the other tests remove theirs when done.
        let dir = std::env::temp_dir().join(format!("stability-model-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn good_payload() -> Vec<u8> {
        let path = fuzz_dir().join("good.model");
        model(FeatureSet::Combined).save(&path).unwrap();
        std::fs::read(&path).unwrap()[HEADER_LEN..].to_vec()
    }

    fn bytes_case() -> impl Strategy<Value = (u8, Vec<u8>)> {
        prop_oneof![
            (Just(0u8), prop::collection::vec(any::<u8>(), 0..600)),
            (Just(1u8), prop::collection::vec(any::<u8>(), 1..16)),
            (Just(2u8), prop::collection::vec(any::<u8>(), 0..600)),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(10_000))]
        #[test]
        fn arbitrary_bytes_as_a_model_file_are_refused_clearly((how, bytes) in bytes_case()) {
            let path = fuzz_dir().join("case.model");
            match how {
                0 => std::fs::write(&path, &bytes).unwrap(),
                1 => {
                    // A good payload with a few bytes overwritten, framed with its new checksum.
                    let mut payload = good_payload();
                    for (k, b) in bytes.iter().enumerate() {
                        let at = (*b as usize * 31 + k * 97) % payload.len();
                        payload[at] = payload[at].wrapping_add(*b | 1);
                    }
                    file::write(&path, &MODEL_FILE, &payload).unwrap();
                }
                _ => file::write(&path, &MODEL_FILE, &bytes).unwrap(),
            }
            match StabilityModel::load(&path) {
                Ok(m) => {
                    // Whatever loads must decide every frame with a finite number.
                    let d = m.decision(&frame(0.0).to_frame());
                    prop_assert!(d.is_finite(), "decision {}", d);
                }
                Err(e) => {
                    let e = e.to_string();
                    prop_assert!(e.starts_with(&path.display().to_string()), "names the file: {}", e);
                    prop_assert!(!e.contains('\n'), "one line: {}", e);
                }
            }
        }
    }
}
