//! Load time of one exported scene with a ResNet-sized feature file.
//!
//! `cargo run --release -p navmem-data --example load_bench -- [FloorPlanN] [dir]`
//! exports the scene, writes random float32 (1, 512, 7, 7) features (100 KB) per state,
//! then times `load_scene` (the JSON files) and `read_features` (the HDF5 file).

use std::path::PathBuf;
use std::time::Instant;

use rand::{Rng, SeedableRng};

use navmem_data::{export_builtin, h5, load_scene, RESNET18_FEATURES_FILE};
use navmem_sim::{SceneId, VisibilityConfig};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let id: SceneId = args
        .first()
        .map(|s| s.parse().expect("scene name"))
        .unwrap_or(SceneId::new(26).unwrap());
    let root = args
        .get(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("navmem-load-bench"));
    let t = Instant::now();
    let dir = export_builtin(id, &root, &VisibilityConfig::default(), None).expect("export");
    println!(
        "built + exported {id} in {:.2} s -> {}",
        t.elapsed().as_secs_f64(),
        dir.display()
    );

    let scene = load_scene(&dir).expect("load");
    let keys = scene.nav.graph.keys().to_vec();
    let shape = [1usize, 512, 7, 7];
    let n: usize = shape.iter().product();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let data: Vec<f32> = (0..n * keys.len()).map(|_| rng.random::<f32>()).collect();
    let fpath = dir.join(RESNET18_FEATURES_FILE);
    let t = Instant::now();
    h5::write_features(&fpath, &keys, &shape, &data).expect("write features");
    let bytes = std::fs::metadata(&fpath).map(|m| m.len()).unwrap_or(0);
    println!(
        "wrote {} states x {:?} float32 ({:.1} MB, {:.0} KB/state) in {:.2} s",
        keys.len(),
        shape,
        bytes as f64 / 1e6,
        bytes as f64 / 1e3 / keys.len() as f64,
        t.elapsed().as_secs_f64()
    );
    for run in 1..=3 {
        let t0 = Instant::now();
        let s = load_scene(&dir).expect("load");
        let t1 = Instant::now();
        let f = s
            .read_features(RESNET18_FEATURES_FILE, Some(&shape))
            .expect("features");
        let t2 = Instant::now();
        assert_eq!(f.data.len(), data.len());
        assert!(f.data == data, "features read back differ");
        println!(
            "run {run}: load_scene (JSON) {:.1} ms, read_features {:.1} ms ({:.0} MB/s), total {:.1} ms",
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            bytes as f64 / 1e6 / (t2 - t1).as_secs_f64(),
            (t2 - t0).as_secs_f64() * 1e3
        );
    }
    let _ = std::fs::remove_file(&fpath);
}
