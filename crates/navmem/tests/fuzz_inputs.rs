//! Every file a user hands navmem, random and mutated: episode files, trainer configs,
//! feature-cache files, weights (safetensors), checkpoints and trainer states. Each reader
//! returns a value or an error that names the file; none panics (a panic fails the run).
//! The graph.json / visible_object_map.json parsers have their own (navmem-data's fuzz).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use navmem_data::features::SceneFeatures;
use navmem_nn::weights::{safetensors_bytes, NamedTensor, StoreDtype};
use navmem_nn::WeightMap;
use navmem_rl::{A2cConfig, Checkpoint, ResumeState};
use navmem_sim::{generate, NavScene, SceneId, VisibilityConfig};
use navmem_task::EpisodeSet;

const CASES: u32 = 2000;

fn tmp_dir() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("navmem-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    })
}

/// A valid input with random edits: byte replacements, insertions, deletions, repeats,
/// and a truncation.
fn mutated(base: Vec<u8>, alphabet: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    let edit = (
        any::<prop::sample::Index>(),
        0u8..5,
        prop::sample::select(alphabet.to_vec()),
        any::<u8>(),
    );
    (
        prop::collection::vec(edit, 1..10),
        any::<prop::sample::Index>(),
        any::<bool>(),
    )
        .prop_map(move |(edits, cut, truncate)| {
            let mut b = base.clone();
            for (at, op, c, raw) in edits {
                if b.is_empty() {
                    break;
                }
                let i = at.index(b.len());
                match op {
                    0 => b[i] = c,
                    1 => b.insert(i, c),
                    2 => {
                        b.remove(i);
                    }
                    3 => b[i] = raw,
                    _ => {
                        let j = (i + 40).min(b.len());
                        let piece = b[i..j].to_vec();
                        b.splice(i..i, piece);
                    }
                }
            }
            if truncate && !b.is_empty() {
                b.truncate(cut.index(b.len()));
            }
            b
        })
}

/// Random bytes or a mutation of `base`.
fn bytes_like(base: Vec<u8>, alphabet: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..256),
        4 => mutated(base, alphabet),
    ]
}

fn run<S: Strategy>(name: &str, strategy: S, check: impl Fn(S::Value)) -> usize
where
    S::Value: std::fmt::Debug,
{
    let count = AtomicUsize::new(0);
    let mut runner = TestRunner::new(Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&strategy, |v| {
            count.fetch_add(1, Ordering::Relaxed);
            check(v);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let n = count.load(Ordering::Relaxed);
    println!("{name}: {n} cases");
    n
}

fn scene26() -> &'static NavScene {
    static S: OnceLock<NavScene> = OnceLock::new();
    S.get_or_init(|| {
        NavScene::from_layout(
            &generate(SceneId::new(26).unwrap()),
            &VisibilityConfig::default(),
        )
    })
}

/// The first episodes of the shipped test set (FloorPlan26's), as a file.
fn episode_text() -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../episodes/test.json");
    let mut set = EpisodeSet::load(&path).unwrap();
    set.episodes.truncate(6);
    set.to_json().into_bytes()
}

fn check_episodes(bytes: Vec<u8>) {
    let p = tmp_dir().join("episodes-case.json");
    std::fs::write(&p, &bytes).unwrap();
    match EpisodeSet::load(&p) {
        Ok(set) => {
            for ep in &set.episodes {
                if ep.scene == "FloorPlan26" {
                    if let Err(e) = ep.check(scene26()) {
                        assert!(!e.is_empty());
                    }
                }
            }
        }
        Err(e) => assert!(e.to_string().contains("episodes-case.json"), "{e}"),
    }
}

fn check_config(bytes: Vec<u8>) {
    let text = String::from_utf8_lossy(&bytes);
    if let Ok(cfg) = A2cConfig::from_toml(&text) {
        // What parses is usable: it validates and round-trips.
        cfg.validate().unwrap();
        assert_eq!(A2cConfig::from_toml(&cfg.to_toml()).unwrap(), cfg);
    }
}

fn feature_file() -> Vec<u8> {
    let keys: Vec<_> = scene26().graph.keys()[..5].to_vec();
    let values: Vec<f32> = (0..5 * 12).map(|i| i as f32 * 0.05 - 1.0).collect();
    let f = SceneFeatures::from_f32("enc", "FloorPlan26", &[3, 2, 2], &keys, &values).unwrap();
    let p = tmp_dir().join("base.nvfc");
    f.write(&p).unwrap();
    std::fs::read(&p).unwrap()
}

fn check_feature_file(bytes: Vec<u8>) {
    let p = tmp_dir().join("case.nvfc");
    std::fs::write(&p, &bytes).unwrap();
    match SceneFeatures::read(&p) {
        Ok(f) => {
            assert!(f.raw().iter().all(|v| v.is_finite()));
            assert_eq!(f.raw().len(), f.len() * f.per_state());
        }
        Err(e) => assert!(e.to_string().contains("case.nvfc"), "{e}"),
    }
}

fn weights_file() -> Vec<u8> {
    let mut t = BTreeMap::new();
    t.insert(
        "a.weight".to_string(),
        NamedTensor {
            shape: vec![3, 4],
            data: (0..12).map(|i| i as f32 * 0.1).collect(),
        },
    );
    t.insert(
        "a.bias".to_string(),
        NamedTensor {
            shape: vec![4],
            data: vec![0.5; 4],
        },
    );
    let mut meta = BTreeMap::new();
    meta.insert("format".to_string(), "fuzz".to_string());
    safetensors_bytes(&t, StoreDtype::F16, &meta)
}

fn check_weights(bytes: Vec<u8>) {
    let p = tmp_dir().join("case.safetensors");
    std::fs::write(&p, &bytes).unwrap();
    match WeightMap::load(&p) {
        Ok(wm) => {
            for t in wm.tensors.values() {
                assert!(t.data.iter().all(|v| v.is_finite()));
                assert_eq!(t.data.len(), t.shape.iter().product::<usize>());
            }
        }
        Err(e) => assert!(e.to_string().contains("case.safetensors"), "{e}"),
    }
    if let Err(e) = Checkpoint::load(&p) {
        assert!(e.to_string().contains("case.safetensors"), "{e}");
    }
}

/// A small policy's checkpoint (the format of the shipped ones, a few hundred weights).
fn checkpoint_file() -> Vec<u8> {
    let cfg = navmem_rl::PolicyConfig {
        feature_shape: [2, 1, 1],
        embed_dim: 3,
        image_channels: 2,
        target_channels: 2,
        action_channels: 2,
        fused_channels: 2,
        hidden: 4,
        ..Default::default()
    };
    let policy = navmem_rl::Policy::init(&cfg, 1, &navmem_nn::Device::flex());
    let ck = Checkpoint::from_policy(&policy, Default::default());
    let p = tmp_dir().join("base-ck.safetensors");
    ck.save_f16(&p).unwrap();
    assert_eq!(Checkpoint::load(&p).unwrap().config, cfg);
    std::fs::read(&p).unwrap()
}

fn check_resume_state(bytes: Vec<u8>) {
    let p = tmp_dir().join("case-resume.safetensors");
    std::fs::write(&p, &bytes).unwrap();
    if let Err(e) = ResumeState::load(&p) {
        assert!(e.to_string().contains("case-resume.safetensors"), "{e}");
    }
}

fn resume_file() -> Vec<u8> {
    use rand::SeedableRng;
    let st = ResumeState {
        updates: 3,
        optimizer: vec![1, 2, 3, 4],
        param_ids: [("a.weight".to_string(), 7u64)].into_iter().collect(),
        rng: rand_chacha::ChaCha8Rng::seed_from_u64(1),
        h: vec![0.5; 4],
        c: vec![-0.5; 4],
        starts: vec![true, false],
        env: serde_json::json!({"slots": [], "rng": null}),
    };
    let bytes = st.to_bytes().unwrap();
    let p = tmp_dir().join("base-resume.safetensors");
    std::fs::write(&p, &bytes).unwrap();
    let back = ResumeState::load(&p).unwrap();
    assert_eq!(
        (back.updates, back.h, back.starts),
        (3, vec![0.5; 4], vec![true, false])
    );
    bytes
}

#[test]
fn every_user_file_reader_returns_a_named_error_never_a_panic() {
    const JSON: &[u8] = b"{}[]\":,|.-0123456789 ae\\tfn";
    const TOML: &[u8] = b"[]=\".-0123456789 _\nabcdefghijklmnopqrstuvwxyz#e";
    let toml = A2cConfig::default().to_toml().into_bytes();
    let mut total = 0;
    total += run(
        "episode files",
        bytes_like(episode_text(), JSON),
        check_episodes,
    );
    total += run(
        "trainer configs (TOML)",
        bytes_like(toml, TOML),
        check_config,
    );
    total += run(
        "feature-cache files",
        bytes_like(feature_file(), JSON),
        check_feature_file,
    );
    total += run(
        "weights (safetensors)",
        bytes_like(weights_file(), JSON),
        check_weights,
    );
    total += run(
        "checkpoints",
        bytes_like(checkpoint_file(), JSON),
        check_weights,
    );
    total += run(
        "trainer states",
        bytes_like(resume_file(), JSON),
        check_resume_state,
    );
    println!("user-file fuzz: {total} cases in all, no panic");
    assert_eq!(total, 6 * CASES as usize);
    std::fs::remove_dir_all(tmp_dir()).ok();
}
