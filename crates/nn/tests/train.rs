//! The training pipeline end to end at a tiny size, and the shipped default encoder.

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
    // The id changes with the weights.
    let id = enc.id();
    std::fs::write(
        &out,
        std::fs::read(&out)
            .unwrap()
            .iter()
            .rev()
            .copied()
            .collect::<Vec<_>>(),
    )
    .ok();
    assert!(CompactEncoder::load(&out, &cpu_device())
        .map(|e| e.id() != id)
        .unwrap_or(true));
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
    assert!(CompactEncoder::load(&out, &cpu_device()).is_ok());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn shipped_default_encoder_loads() {
    let path = navmem_nn::default_weights_path();
    if !path.exists() {
        eprintln!("no shipped weights at {}", path.display());
        return;
    }
    let enc = CompactEncoder::load_default(&cpu_device()).unwrap();
    assert_eq!(enc.input_size(), (128, 128));
    assert_eq!(enc.output_shape(), [32, 7, 7]);
    let rgb = vec![128u8; 128 * 128 * 3];
    assert_eq!(enc.encode(&rgb, 1).len(), 32 * 49);
    assert!(std::fs::metadata(&path).unwrap().len() < 4 << 20);
}
