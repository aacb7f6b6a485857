//! A small scene folder written by hand in SAVN's exact layout (JSON text as
//! `json.dump(networkx.node_link_data(G), f)` writes it, HDF5 files as h5py does).

use std::path::{Path, PathBuf};

use navmem_data::load_scene;
use navmem_sim::{Action, StateKey};

pub const GRAPH: &str = r#"{"directed": true, "multigraph": false, "graph": {}, "nodes": [{"id": "0.00|0.00|0|0"}, {"id": "0.00|0.00|0|30"}, {"id": "0.00|0.00|45|0"}, {"id": "0.00|0.25|0|0"}], "links": [{"source": "0.00|0.00|0|0", "target": "0.00|0.00|0|30"}, {"source": "0.00|0.00|0|0", "target": "0.00|0.00|45|0"}, {"source": "0.00|0.00|0|0", "target": "0.00|0.25|0|0"}, {"source": "0.00|0.00|0|30", "target": "0.00|0.00|0|0"}, {"source": "0.00|0.00|45|0", "target": "0.00|0.00|0|0"}]}"#;
pub const GRID: &str = r#"[{"x": 0.0, "y": 0.9009995460510254, "z": 0.0}, {"x": 0.0, "y": 0.9009995460510254, "z": 0.25}]"#;
pub const VISIBLE: &str = r#"{"Fridge|-01.88|+00.91|+02.40": ["0.00|0.25|0|0"], "Mug|+00.10|+00.90|+00.50": ["0.00|0.00|0|30", "0.00|0.25|0|0"]}"#;

pub fn write_folder(root: &Path, graph: &str, visible: &str) -> PathBuf {
    let dir = root.join("FloorPlan1_physics");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("graph.json"), graph).unwrap();
    std::fs::write(dir.join("grid.json"), GRID).unwrap();
    std::fs::write(dir.join("visible_object_map.json"), visible).unwrap();
    dir
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("navmem-savn-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn k(s: &str) -> StateKey {
    s.parse().unwrap()
}

#[test]
fn hand_written_savn_folder_loads() {
    let root = temp_dir("layout");
    let dir = write_folder(&root, GRAPH, VISIBLE);
    let f = load_scene(&dir).unwrap();
    let nav = &f.nav;
    assert_eq!(nav.id.floorplan(), Some(1));
    assert_eq!(nav.name, "FloorPlan1_physics");
    assert_eq!(nav.graph.len(), 4);
    let id = |s: &str| nav.state_id(&k(s)).unwrap();
    let start = id("0.00|0.00|0|0");
    assert_eq!(start, 0, "state ids follow the node order");
    let step = |s, a| {
        let st = nav.graph.step(s, a);
        (nav.graph.key(st.state).to_string(), st.success)
    };
    assert_eq!(
        step(start, Action::MoveAhead),
        ("0.00|0.25|0|0".into(), true)
    );
    assert_eq!(
        step(start, Action::LookDown),
        ("0.00|0.00|0|30".into(), true)
    );
    assert_eq!(
        step(start, Action::RotateRight),
        ("0.00|0.00|45|0".into(), true)
    );
    assert_eq!(
        step(start, Action::RotateLeft),
        ("0.00|0.00|0|0".into(), false)
    );
    assert_eq!(step(start, Action::LookUp), ("0.00|0.00|0|0".into(), false));
    assert_eq!(
        step(id("0.00|0.00|45|0"), Action::RotateLeft).0,
        "0.00|0.00|0|0"
    );
    assert_eq!(
        step(id("0.00|0.00|0|30"), Action::LookUp).0,
        "0.00|0.00|0|0"
    );
    assert!(
        !nav.graph
            .step(id("0.00|0.25|0|0"), Action::MoveAhead)
            .success
    );

    assert_eq!(nav.objects.len(), 2);
    assert_eq!(nav.objects[0].object_id, "Fridge|-01.88|+00.91|+02.40");
    assert_eq!(nav.objects[0].category, "Fridge");
    assert_eq!(nav.objects[1].category, "Mug");
    assert_eq!(nav.visibility.visible(id("0.00|0.25|0|0")), &[0, 1]);
    assert_eq!(nav.visibility.visible(id("0.00|0.00|0|30")), &[1]);
    assert!(nav.visibility.visible(start).is_empty());
    let d = nav.distances_to_category("Fridge");
    assert_eq!(d[start as usize], 1);
    assert_eq!(d[id("0.00|0.00|45|0") as usize], 2);
    assert_eq!(nav.distances_to_category("Mug")[start as usize], 1);

    let grid = f.grid.unwrap();
    assert_eq!(grid.len(), 2);
    assert_eq!((grid[1].x, grid[1].z), (0.0, 0.25));
    assert!((grid[1].y - 0.901).abs() < 1e-3);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn networkx_variants_load_too() {
    // Newer networkx: "edges"; edge attributes; keys with float rotation / horizon;
    // networkx 1.x: integer link ends.
    let graph = r#"{"directed": true, "multigraph": false, "graph": {"name": "FloorPlan1"}, "nodes": [{"id": "0.00|0.00|0.0|0.0"}, {"id": "0.0|0.25|0|0"}, {"id": "0.00|0.00|315|0"}], "edges": [{"action": "MoveAhead", "source": "0.00|0.00|0|0", "target": "0.0|0.25|0|0"}, {"source": 0, "target": 2}]}"#;
    let root = temp_dir("variants");
    let dir = write_folder(
        &root,
        graph,
        r#"{"Mug|+00.10|+00.90|+00.50": ["0.00|0.25|0.0|0"]}"#,
    );
    let f = load_scene(&dir).unwrap();
    let g = &f.nav.graph;
    assert_eq!(g.len(), 3);
    assert_eq!(
        g.key(g.step(0, Action::MoveAhead).state).to_string(),
        "0.00|0.25|0|0"
    );
    assert_eq!(
        g.key(g.step(0, Action::RotateLeft).state).to_string(),
        "0.00|0.00|315|0"
    );
    assert_eq!(f.nav.visibility.visible(1), &[0]);
    let _ = std::fs::remove_dir_all(&root);
}

#[cfg(feature = "hdf5")]
#[test]
fn h5py_style_images_and_features_load() {
    use navmem_data::h5::hdf5;
    let root = temp_dir("h5");
    let dir = write_folder(&root, GRAPH, VISIBLE);
    let keys = [
        "0.00|0.00|0|0",
        "0.00|0.00|0|30",
        "0.00|0.00|45|0",
        "0.00|0.25|0|0",
    ];
    // What `f.create_dataset(key, data=np.array(...))` gives: a root dataset per key.
    {
        let f = hdf5::File::create(dir.join("images.hdf5")).unwrap();
        for (i, key) in keys.iter().enumerate() {
            let img: Vec<u8> = (0..4 * 5 * 3).map(|p| (p * 7 + i * 31) as u8).collect();
            f.new_dataset::<u8>()
                .shape([4, 5, 3])
                .create(*key)
                .unwrap()
                .write_raw(&img[..])
                .unwrap();
        }
        let f = hdf5::File::create(dir.join("resnet18_featuremap.hdf5")).unwrap();
        // Written in reverse order: lookup is by key, not position.
        for (i, key) in keys.iter().enumerate().rev() {
            let v: Vec<f32> = (0..512 * 7 * 7)
                .map(|p| p as f32 + 1000.0 * i as f32)
                .collect();
            f.new_dataset::<f32>()
                .shape([1, 512, 7, 7])
                .create(*key)
                .unwrap()
                .write_raw(&v[..])
                .unwrap();
        }
        // A float64 file converts.
        let f = hdf5::File::create(dir.join("f64.hdf5")).unwrap();
        for (i, key) in keys.iter().enumerate() {
            f.new_dataset::<f64>()
                .shape([3])
                .create(*key)
                .unwrap()
                .write_raw(&[i as f64, 0.5, -1.0][..])
                .unwrap();
        }
    }
    let folder = load_scene(&dir).unwrap();
    let id = |s: &str| folder.nav.state_id(&k(s)).unwrap();
    let images = folder.read_images().unwrap();
    assert_eq!(images.shape, vec![4, 5, 3]);
    assert_eq!(images.len(), 4);
    for (i, key) in keys.iter().enumerate() {
        let want: Vec<u8> = (0..60).map(|p| (p * 7 + i * 31) as u8).collect();
        assert_eq!(images.get(id(key)), &want[..]);
    }
    let feats = folder
        .read_features("resnet18_featuremap.hdf5", Some(&[1, 512, 7, 7]))
        .unwrap();
    assert_eq!(feats.len(), 4);
    assert_eq!(feats.get(id("0.00|0.25|0|0"))[5], 3005.0);
    assert_eq!(feats.get(id("0.00|0.00|0|30"))[0], 1000.0);
    let f64s = folder.read_features("f64.hdf5", None).unwrap();
    assert_eq!(f64s.get(2), &[2.0, 0.5, -1.0]);
    let _ = std::fs::remove_dir_all(&root);
}
