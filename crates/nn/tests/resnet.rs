//! ResNet-18 against an independent numpy computation (tests/fixtures/make_resnet_reference.py):
//! the same formula weights in torchvision layout, loaded through the real file paths.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use navmem_nn::resnet::formula_weights;
use navmem_nn::weights::{safetensors_bytes, write_atomic, NamedTensor, StoreDtype};
use navmem_nn::{cpu_device, ImageEncoder, NnError, ResNetEncoder, WeightMap};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn reference(width: usize) -> (Vec<usize>, Vec<f32>) {
    let s = std::fs::read_to_string(fixtures().join("resnet18_reference.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    let r = &v[format!("width{width}")];
    let shape = r["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect();
    let vals = r["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    (shape, vals)
}

/// The two 64x64 test images of the fixture script.
fn test_images() -> Vec<u8> {
    let mut v = Vec::new();
    for n in 0..2usize {
        for y in 0..64usize {
            for x in 0..64usize {
                for c in 0..3usize {
                    v.push(((37 * n + 11 * y + 7 * x + 61 * c + (x * y) % 13) % 256) as u8);
                }
            }
        }
    }
    v
}

fn assert_close(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let worst = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        worst <= 1e-3 * scale,
        "{what}: max abs error {worst} vs max |ref| {scale}"
    );
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("navmem-nn-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn full_width_resnet18_matches_numpy_reference() {
    // torchvision's ResNet-18 trunk (base width 64, 11.2M parameters), weights written to a
    // safetensors file and loaded by key name.
    let tensors: BTreeMap<String, NamedTensor> = formula_weights(64)
        .into_iter()
        .map(|(k, shape, data)| (k, NamedTensor { shape, data }))
        .collect();
    let dir = temp_dir("full");
    let path = dir.join("resnet18.safetensors");
    write_atomic(
        &path,
        &safetensors_bytes(&tensors, StoreDtype::F32, &BTreeMap::new()),
    )
    .unwrap();
    let enc = ResNetEncoder::load(&path, (64, 64), &cpu_device()).unwrap();
    assert_eq!(enc.output_shape(), [512, 2, 2]);
    let (shape, want) = reference(64);
    assert_eq!(shape, vec![2, 512, 2, 2]);
    let got = enc.encode(&test_images(), 2);
    assert_close(&got, &want, "width 64");
    // 224x224 input gives SAVN's 512x7x7.
    let enc224 = ResNetEncoder::load(&path, (224, 224), &cpu_device()).unwrap();
    assert_eq!(enc224.output_shape(), [512, 7, 7]);
    assert!(enc224.id().starts_with("resnet18-w64-224x224-"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn python_written_safetensors_and_pth_load_by_name() {
    let (_, want) = reference(4);
    for file in ["resnet18_w4.safetensors", "resnet18_w4.pth"] {
        let enc = ResNetEncoder::load(&fixtures().join(file), (64, 64), &cpu_device())
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(enc.output_shape(), [32, 2, 2]);
        assert_close(&enc.encode(&test_images(), 2), &want, file);
    }
    // Both files hold the same tensors.
    let a = WeightMap::load(&fixtures().join("resnet18_w4.safetensors")).unwrap();
    let b = WeightMap::load(&fixtures().join("resnet18_w4.pth")).unwrap();
    assert_eq!(a.tensors.len(), b.tensors.len());
    for (k, t) in &a.tensors {
        assert_eq!(Some(t), b.tensors.get(k), "{k}");
    }
}

#[test]
fn missing_and_ill_shaped_keys_name_file_and_key() {
    let base: BTreeMap<String, NamedTensor> = formula_weights(4)
        .into_iter()
        .map(|(k, shape, data)| (k, NamedTensor { shape, data }))
        .collect();
    let dir = temp_dir("errors");

    let mut missing = base.clone();
    missing.remove("layer3.0.downsample.1.running_var");
    let p = dir.join("missing.safetensors");
    write_atomic(
        &p,
        &safetensors_bytes(&missing, StoreDtype::F32, &BTreeMap::new()),
    )
    .unwrap();
    let err = ResNetEncoder::load(&p, (64, 64), &cpu_device())
        .err()
        .unwrap();
    assert!(matches!(err, NnError::MissingKey { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains("missing.safetensors") && msg.contains("layer3.0.downsample.1.running_var"),
        "{msg}"
    );

    let mut bad = base.clone();
    bad.insert(
        "layer2.1.conv2.weight".into(),
        NamedTensor {
            shape: vec![8, 8, 1, 1],
            data: vec![0.0; 64],
        },
    );
    let p = dir.join("bad.safetensors");
    write_atomic(
        &p,
        &safetensors_bytes(&bad, StoreDtype::F16, &BTreeMap::new()),
    )
    .unwrap();
    let msg = ResNetEncoder::load(&p, (64, 64), &cpu_device())
        .err()
        .unwrap()
        .to_string();
    assert!(
        msg.contains("bad.safetensors")
            && msg.contains("layer2.1.conv2.weight")
            && msg.contains("[8, 8, 3, 3]"),
        "{msg}"
    );

    let p = dir.join("garbage.pth");
    std::fs::write(&p, b"not a checkpoint").unwrap();
    let msg = ResNetEncoder::load(&p, (64, 64), &cpu_device())
        .err()
        .unwrap()
        .to_string();
    assert!(msg.contains("garbage.pth"), "{msg}");
    std::fs::remove_dir_all(dir).ok();
}
