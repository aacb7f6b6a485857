//! The training pipeline end to end at a tiny size, and the shipped default encoder.

use std::collections::BTreeMap;

use navmem_nn::weights::{safetensors_bytes, NamedTensor, StoreDtype, WeightMap};
use navmem_nn::{
    cpu_device, train_encoder, CompactConfig, CompactEncoder, ImageEncoder, TrainConfig,
};

/// A tiny encoder on 2 training rooms and 1 val room, writing to `out`.
fn tiny(out: &std::path::Path) -> TrainConfig {
    TrainConfig {
        out: out.to_path_buf(),
        arch: CompactConfig {
            input: 32,
            layers: vec![[8, 3, 2, 1], [16, 3, 2, 1], [8, 3, 2, 1]],
        },
        monitor_images: 32,
        retrieval_queries: 5,
        max_train_scenes: Some(2),
        max_val_scenes: Some(1),
        progress: false,
        ..TrainConfig::default()
    }
}

#[test]
fn tiny_training_run_writes_loadable_weights_and_a_report() {
    let dir = std::env::temp_dir().join(format!("navmem-nn-train-{}", std::process::id()));
    let out = dir.join("enc.safetensors");
    let cfg = TrainConfig {
        images: 96,
        epochs: 1,
        batch: 32,
        ..tiny(&out)
    };
    let r = train_encoder(&cfg).unwrap();
    assert_eq!(r.output_shape, [8, 4, 4]);
    assert_eq!(r.bytes_per_state_f16, 8 * 16 * 2);
    assert_eq!(r.train_images, 96);
    assert_eq!(r.train_scenes, 2);
    assert!(r.categories.len() > 20 && r.categories.windows(2).all(|w| w[0] < w[1]));
    assert!(r.val_states > 100);
    assert!(r.retrieval.queries == 5);
    assert!(r.depth_mae_m.is_finite() && r.encode_images_per_s_1thread > 0.0);
    assert!(out.with_extension("json").exists());

    let enc = CompactEncoder::load(&out, &cpu_device()).unwrap();
    assert_eq!(enc.input_size(), (32, 32));
    assert_eq!(enc.output_shape(), [8, 4, 4]);
    let rgb: Vec<u8> = (0..3 * 32 * 32 * 3).map(|i| (i % 256) as u8).collect();
    let f = enc.encode(&rgb, 3);
    assert_eq!(f.len(), 3 * 8 * 16);
    assert!(f.iter().all(|v| v.is_finite() && *v >= 0.0));
    // Same image, same features, whatever the batch.
    let f1 = enc.encode(&rgb[..32 * 32 * 3], 1);
    for (a, b) in f1.iter().zip(&f[..8 * 16]) {
        assert!((a - b).abs() < 1e-4);
    }
    // The id follows the weights file's content: a byte-identical copy keeps it, the
    // same file with one weight changed gets another.
    let id = enc.id();
    let copy = dir.join("copy.safetensors");
    std::fs::copy(&out, &copy).expect("copy the trained weights");
    let same = CompactEncoder::load(&copy, &cpu_device()).expect("load the copied weights");
    assert_eq!(same.id(), id, "a byte-identical copy has another id");
    let wm = WeightMap::load(&out).expect("read the trained weights");
    let meta: BTreeMap<String, String> = wm.metadata.clone().into_iter().collect();
    let mut tensors: BTreeMap<String, NamedTensor> = wm.tensors.into_iter().collect();
    let rewrite = |tensors: &BTreeMap<String, NamedTensor>, path: &std::path::Path| {
        std::fs::write(path, safetensors_bytes(tensors, StoreDtype::F16, &meta))
            .unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
        CompactEncoder::load(path, &cpu_device())
            .unwrap_or_else(|e| panic!("load {}: {e}", path.display()))
            .id()
    };
    let unchanged = rewrite(&tensors, &dir.join("unchanged.safetensors"));
    // A weight of the encoder itself, not of a training head.
    let (name, t) = tensors
        .iter_mut()
        .find(|(k, _)| !k.starts_with("heads."))
        .expect("the file has encoder tensors");
    let name = name.clone();
    t.data[0] += 1.0;
    let changed = rewrite(&tensors, &dir.join("changed.safetensors"));
    assert_ne!(changed, unchanged, "changing {name}[0] kept the encoder id");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn tiny_training_run_with_the_place_term() {
    let dir = std::env::temp_dir().join(format!("navmem-nn-place-{}", std::process::id()));
    let out = dir.join("enc.safetensors");
    let cfg = TrainConfig {
        images: 64,
        epochs: 2,
        batch: 16,
        place_weight: 1.0,
        place_group: 4,
        ..tiny(&out)
    };
    let r = train_encoder(&cfg).unwrap();
    assert_eq!(r.train_images, 64);
    assert_eq!(r.epoch_place.len(), 2);
    for (loss, top1) in &r.epoch_place {
        // InfoNCE over 16 candidates starts near ln 16 = 2.77 and cannot go below 0.
        assert!(loss.is_finite() && *loss >= 0.0 && *loss < 6.0, "{loss}");
        assert!((0.0..=1.0).contains(top1));
    }
    CompactEncoder::load(&out, &cpu_device())
        .unwrap_or_else(|e| panic!("load {}: {e}", out.display()));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn shipped_default_encoder_loads() {
    let path = navmem_nn::default_weights_path();
    assert!(
        path.exists(),
        "the shipped encoder weights are missing: {}",
        path.display()
    );
    let enc = CompactEncoder::load_default(&cpu_device())
        .unwrap_or_else(|e| panic!("load {}: {e}", path.display()));
    assert_eq!(enc.input_size(), (128, 128));
    assert_eq!(enc.output_shape(), [32, 7, 7]);
    let rgb = vec![128u8; 128 * 128 * 3];
    assert_eq!(enc.encode(&rgb, 1).len(), 32 * 49);
    assert!(std::fs::metadata(&path).unwrap().len() < 4 << 20);
}
