//! The shipped weights are the files the manifest names, unchanged, and the loader
//! refuses a changed or non-finite copy with the file and the tensor named.

use std::path::PathBuf;

use navmem_nn::weights::{read_manifest, sha256_hex, MANIFEST};
use navmem_nn::{NnError, WeightMap};

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../weights")
}

#[test]
fn every_shipped_file_is_in_the_manifest_with_its_digest() {
    let dir = shipped();
    let listed = read_manifest(&dir.join(MANIFEST)).unwrap();
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n != MANIFEST)
        .collect();
    files.sort();
    assert_eq!(
        listed.keys().cloned().collect::<Vec<_>>(),
        files,
        "{MANIFEST} lists exactly the files of weights/"
    );
    for (name, digest) in &listed {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        assert_eq!(&sha256_hex(&bytes), digest, "{name} changed");
    }
}

/// The corruption of a user who edits a shipped file in place: refused by the manifest.
/// A copy elsewhere with 100,000 values set to NaN: refused by the finite check, the
/// tensor named.
#[test]
fn a_changed_or_nan_copy_of_the_baseline_is_refused() {
    let src = shipped().join("baseline.safetensors");
    let bytes = std::fs::read(&src).unwrap();
    let tmp = std::env::temp_dir().join(format!("navmem-weights-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();

    // In a folder with a manifest naming the original digest.
    std::fs::write(
        tmp.join(MANIFEST),
        format!("{}  baseline.safetensors\n", sha256_hex(&bytes)),
    )
    .unwrap();
    let mut changed = bytes.clone();
    let last = changed.len() - 1;
    changed[last] ^= 0x40;
    std::fs::write(tmp.join("baseline.safetensors"), &changed).unwrap();
    let e = WeightMap::load(&tmp.join("baseline.safetensors")).unwrap_err();
    assert!(matches!(e, NnError::Checksum { .. }), "{e}");
    assert!(e.to_string().contains("baseline.safetensors"), "{e}");
    std::fs::remove_file(tmp.join(MANIFEST)).unwrap();

    // 100,000 f16 values of the largest tensor set to NaN (same size, same header).
    let wm = WeightMap::load(&src).unwrap();
    let (name, _) = wm.tensors.iter().max_by_key(|(_, t)| t.data.len()).unwrap();
    let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let meta: serde_json::Value = serde_json::from_slice(&bytes[8..8 + header]).unwrap();
    let [start, _end] = meta[name.as_str()]["data_offsets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect::<Vec<_>>()[..]
    else {
        panic!("two offsets")
    };
    assert_eq!(meta[name.as_str()]["dtype"], "F16");
    let mut nan = bytes.clone();
    let base = 8 + header + start;
    for i in 0..100_000 {
        nan[base + 2 * i..base + 2 * i + 2].copy_from_slice(&half::f16::NAN.to_le_bytes());
    }
    let p = tmp.join("baseline_nan.safetensors");
    std::fs::write(&p, &nan).unwrap();
    let e = WeightMap::load(&p).unwrap_err();
    match &e {
        NnError::NonFinite { key, count, .. } => {
            assert_eq!(key, name);
            assert_eq!(*count, 100_000);
        }
        other => panic!("expected NonFinite, got {other}"),
    }
    assert!(e.to_string().contains("baseline_nan.safetensors"), "{e}");
    std::fs::remove_dir_all(&tmp).ok();
}
