//! Bad input gives an error naming the file and the offending key, never a panic.

use std::path::{Path, PathBuf};

use navmem_data::{load_scene, DataError};

const GRID: &str = r#"[{"x": 0.0, "y": 0.9009995460510254, "z": 0.0}, {"x": 0.0, "y": 0.9009995460510254, "z": 0.25}]"#;
const GOOD_GRAPH: &str = r#"{"directed": true, "multigraph": false, "graph": {}, "nodes": [{"id": "0.00|0.00|0|0"}, {"id": "0.00|0.25|0|0"}], "links": [{"source": "0.00|0.00|0|0", "target": "0.00|0.25|0|0"}]}"#;
const GOOD_VIS: &str = r#"{"Fridge|-01.88|+00.91|+02.40": ["0.00|0.25|0|0"]}"#;

fn folder(tag: &str, graph: Option<&str>, vis: Option<&str>) -> PathBuf {
    let root = std::env::temp_dir().join(format!("navmem-bad-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let dir = root.join("FloorPlan1_physics");
    std::fs::create_dir_all(&dir).unwrap();
    if let Some(g) = graph {
        std::fs::write(dir.join("graph.json"), g).unwrap();
    }
    if let Some(v) = vis {
        std::fs::write(dir.join("visible_object_map.json"), v).unwrap();
    }
    std::fs::write(dir.join("grid.json"), GRID).unwrap();
    dir
}

fn cleanup(dir: &Path) {
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// Load and expect an error whose message has every one of `needles`.
fn expect_err(tag: &str, graph: Option<&str>, vis: Option<&str>, needles: &[&str]) -> DataError {
    let dir = folder(tag, graph, vis);
    let e = load_scene(&dir).expect_err("bad input must not load");
    let msg = e.to_string();
    for n in needles {
        assert!(msg.contains(n), "{tag}: {msg:?} lacks {n:?}");
    }
    cleanup(&dir);
    e
}

#[test]
fn missing_files() {
    let e = expect_err(
        "nograph",
        None,
        Some(GOOD_VIS),
        &["graph.json", "not found"],
    );
    assert!(matches!(e, DataError::Missing { .. }));
    expect_err(
        "novis",
        Some(GOOD_GRAPH),
        None,
        &["visible_object_map.json", "not found"],
    );
}

#[test]
fn malformed_json() {
    let e = expect_err(
        "json",
        Some(r#"{"nodes": [{"id": "0.00|0.00|0|0"}"#),
        Some(GOOD_VIS),
        &["graph.json", "malformed JSON", "line 1"],
    );
    assert!(matches!(e, DataError::Json { .. }));
    expect_err(
        "visjson",
        Some(GOOD_GRAPH),
        Some("{\"Fridge|1|2|3\": [}"),
        &["visible_object_map.json", "malformed JSON"],
    );
    expect_err(
        "nonodes",
        Some(r#"{"directed": true, "links": []}"#),
        Some(GOOD_VIS),
        &["graph.json", "\"nodes\""],
    );
    expect_err(
        "nolinks",
        Some(r#"{"nodes": []}"#),
        Some("{}"),
        &["graph.json", "links"],
    );
    expect_err(
        "undirected",
        Some(r#"{"directed": false, "nodes": [], "links": []}"#),
        Some("{}"),
        &["graph.json", "DiGraph"],
    );
    expect_err(
        "vislist",
        Some(GOOD_GRAPH),
        Some("[1, 2]"),
        &["visible_object_map.json"],
    );
}

#[test]
fn node_key_that_does_not_parse() {
    for key in [
        "0.00|0.00|10|0",
        "0.10|0.00|0|0",
        "0.00|0.00|0",
        "a|b|c|d",
        "0.00|0.00|0|60",
    ] {
        let g = format!(
            r#"{{"directed": true, "nodes": [{{"id": "0.00|0.00|0|0"}}, {{"id": "{key}"}}], "links": []}}"#
        );
        let e = expect_err("badkey", Some(&g), Some("{}"), &["graph.json", key]);
        assert!(matches!(e, DataError::BadKey { .. }), "{e}");
    }
    let e = expect_err(
        "numkey",
        Some(r#"{"nodes": [{"id": 7}], "links": []}"#),
        Some("{}"),
        &["graph.json", "7"],
    );
    assert!(matches!(e, DataError::BadKey { .. }));
    expect_err(
        "dupkey",
        Some(r#"{"nodes": [{"id": "0.00|0.00|0|0"}, {"id": "0.00|0.00|0.0|0"}], "links": []}"#),
        Some("{}"),
        &["graph.json", "0.00|0.00|0.0|0", "twice"],
    );
}

#[test]
fn edge_to_an_unknown_node() {
    let g = r#"{"directed": true, "nodes": [{"id": "0.00|0.00|0|0"}], "links": [{"source": "0.00|0.00|0|0", "target": "0.00|0.25|0|0"}]}"#;
    let e = expect_err(
        "unknown",
        Some(g),
        Some("{}"),
        &["graph.json", "0.00|0.00|0|0", "0.00|0.25|0|0", "not a node"],
    );
    assert!(matches!(e, DataError::UnknownNode { .. }));
    let g = r#"{"directed": true, "nodes": [{"id": "0.00|0.00|0|0"}], "links": [{"source": 3, "target": "0.00|0.00|0|0"}]}"#;
    expect_err("unknownidx", Some(g), Some("{}"), &["graph.json", "3"]);
}

#[test]
fn edge_that_no_action_explains() {
    for (a, b) in [
        ("0.00|0.00|0|0", "0.00|0.00|90|0"),
        ("0.00|0.00|0|0", "0.25|0.00|0|0"),
        ("0.00|0.00|0|0", "0.00|0.50|0|0"),
        ("0.00|0.00|0|0", "0.00|0.00|0|0"),
        ("0.00|0.00|0|0", "0.00|0.25|0|30"),
    ] {
        let nodes = if a == b {
            format!(r#"{{"id": "{a}"}}"#)
        } else {
            format!(r#"{{"id": "{a}"}}, {{"id": "{b}"}}"#)
        };
        let g = format!(
            r#"{{"directed": true, "nodes": [{nodes}], "links": [{{"source": "{a}", "target": "{b}"}}]}}"#
        );
        let e = expect_err("noaction", Some(&g), Some("{}"), &["graph.json", a, b]);
        assert!(matches!(e, DataError::BadEdge { .. }), "{e}");
    }
    // An action attribute that contradicts the keys, or is not an action.
    for act in ["\"RotateLeft\"", "\"Jump\"", "\"Done\"", "3"] {
        let g = format!(
            r#"{{"directed": true, "nodes": [{{"id": "0.00|0.00|0|0"}}, {{"id": "0.00|0.25|0|0"}}], "links": [{{"action": {act}, "source": "0.00|0.00|0|0", "target": "0.00|0.25|0|0"}}]}}"#
        );
        expect_err(
            "badaction",
            Some(&g),
            Some("{}"),
            &["graph.json", "0.00|0.00|0|0", "0.00|0.25|0|0"],
        );
    }
}

#[test]
fn object_id_that_does_not_parse() {
    for oid in [
        "Fridge|abc|+00.91|+02.40",
        "Fridge",
        "|+00.10|+00.90|+00.50",
        "Mug|1|2",
        "Mug|1|inf|2",
    ] {
        let v = format!(r#"{{"{oid}": ["0.00|0.25|0|0"]}}"#);
        let e = expect_err(
            "oid",
            Some(GOOD_GRAPH),
            Some(&v),
            &["visible_object_map.json", oid],
        );
        assert!(matches!(e, DataError::BadObjectId { .. }), "{e}");
    }
    let v = r#"{"Mug|1|2|3": ["0.00|0.25|0|0"], "Mug|1|2|3": []}"#;
    expect_err(
        "dupoid",
        Some(GOOD_GRAPH),
        Some(v),
        &["visible_object_map.json", "Mug|1|2|3", "twice"],
    );
    let v = r#"{"Mug|1|2|3": "0.00|0.25|0|0"}"#;
    expect_err(
        "oidnotlist",
        Some(GOOD_GRAPH),
        Some(v),
        &["visible_object_map.json", "Mug|1|2|3"],
    );
}

#[test]
fn visible_state_that_is_not_a_node() {
    for key in ["0.00|0.50|0|0", "0.00|0.25|7|0"] {
        let v = format!(r#"{{"Fridge|-01.88|+00.91|+02.40": ["0.00|0.25|0|0", "{key}"]}}"#);
        let e = expect_err(
            "visstate",
            Some(GOOD_GRAPH),
            Some(&v),
            &[
                "visible_object_map.json",
                "Fridge|-01.88|+00.91|+02.40",
                key,
            ],
        );
        assert!(matches!(e, DataError::BadVisibleState { .. }));
    }
}

#[test]
fn bad_grid_and_bad_folder_name() {
    let dir = folder("grid", Some(GOOD_GRAPH), Some(GOOD_VIS));
    std::fs::write(dir.join("grid.json"), r#"[{"x": 0.1, "y": 0.9, "z": 0.0}]"#).unwrap();
    let msg = load_scene(&dir).unwrap_err().to_string();
    assert!(msg.contains("grid.json") && msg.contains("0.1"), "{msg}");
    std::fs::write(dir.join("grid.json"), r#"[{"x": 0.0, "z": 0.0}]"#).unwrap();
    let msg = load_scene(&dir).unwrap_err().to_string();
    assert!(msg.contains("grid.json") && msg.contains("\"y\""), "{msg}");
    let other = dir.parent().unwrap().join("Kitchen7");
    std::fs::rename(&dir, &other).unwrap();
    let msg = load_scene(&other).unwrap_err().to_string();
    assert!(msg.contains("Kitchen7"), "{msg}");
    cleanup(&other);
}

#[cfg(feature = "hdf5")]
mod hdf5_files {
    use super::*;
    use navmem_data::h5::{hdf5, read_features, read_images};

    fn write(path: &Path, sets: &[(&str, Vec<usize>)]) {
        let f = hdf5::File::create(path).unwrap();
        for (k, shape) in sets {
            let n: usize = shape.iter().product();
            f.new_dataset::<f32>()
                .shape(shape.clone())
                .create(*k)
                .unwrap()
                .write_raw(&vec![0.5f32; n][..])
                .unwrap();
        }
    }

    fn scene(tag: &str) -> (PathBuf, navmem_data::SceneFolder) {
        let dir = folder(tag, Some(GOOD_GRAPH), Some(GOOD_VIS));
        let f = load_scene(&dir).unwrap();
        (dir, f)
    }

    #[test]
    fn feature_dataset_of_the_wrong_shape() {
        let (dir, f) = scene("h5shape");
        let p = dir.join("resnet18_featuremap.hdf5");
        write(
            &p,
            &[
                ("0.00|0.00|0|0", vec![1, 512, 7, 7]),
                ("0.00|0.25|0|0", vec![1, 512, 7, 6]),
            ],
        );
        let msg = read_features(&p, &f.nav.graph, None)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("resnet18_featuremap.hdf5")
                && msg.contains("0.00|0.25|0|0")
                && msg.contains("[1, 512, 7, 6]"),
            "{msg}"
        );
        let msg = read_features(&p, &f.nav.graph, Some(&[1, 512, 1, 1]))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("resnet18_featuremap.hdf5") && msg.contains("0.00|0.00|0|0"),
            "{msg}"
        );
        cleanup(&dir);
    }

    #[test]
    fn nan_features_are_refused_naming_the_state() {
        let (dir, f) = scene("h5nan");
        let p = dir.join("resnet18_featuremap.hdf5");
        let keys: Vec<String> = f.nav.graph.keys().iter().map(|k| k.to_string()).collect();
        let h = hdf5::File::create(&p).unwrap();
        for (i, k) in keys.iter().enumerate() {
            let mut v = [0.5f32; 8];
            if i == keys.len() - 1 {
                v[3] = f32::NAN;
            }
            h.new_dataset::<f32>()
                .shape(vec![8])
                .create(k.as_str())
                .unwrap()
                .write_raw(&v[..])
                .unwrap();
        }
        drop(h);
        let e = read_features(&p, &f.nav.graph, None).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, DataError::NonFinite { .. }), "{msg}");
        assert!(
            msg.contains("resnet18_featuremap.hdf5")
                && msg.contains(keys.last().unwrap().as_str())
                && msg.contains("NaN"),
            "{msg}"
        );
        cleanup(&dir);
    }

    #[test]
    fn state_without_features() {
        let (dir, f) = scene("h5missing");
        let p = dir.join("resnet18_featuremap.hdf5");
        write(&p, &[("0.00|0.00|0|0", vec![4]), ("junk", vec![4])]);
        let e = f
            .read_features("resnet18_featuremap.hdf5", None)
            .unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, DataError::MissingState { .. }));
        assert!(
            msg.contains("resnet18_featuremap.hdf5") && msg.contains("0.00|0.25|0|0"),
            "{msg}"
        );
        cleanup(&dir);
    }

    #[test]
    fn images_of_the_wrong_type_or_shape_and_broken_files() {
        let (dir, f) = scene("h5images");
        let p = dir.join("images.hdf5");
        write(
            &p,
            &[
                ("0.00|0.00|0|0", vec![2, 2, 3]),
                ("0.00|0.25|0|0", vec![2, 2, 3]),
            ],
        );
        let msg = read_images(&p, &f.nav.graph).unwrap_err().to_string();
        assert!(
            msg.contains("images.hdf5") && msg.contains("0.00|0.00|0|0") && msg.contains("uint8"),
            "{msg}"
        );
        {
            let h = hdf5::File::create(&p).unwrap();
            h.new_dataset::<u8>()
                .shape([2, 2, 4])
                .create("0.00|0.00|0|0")
                .unwrap();
        }
        let msg = read_images(&p, &f.nav.graph).unwrap_err().to_string();
        assert!(
            msg.contains("images.hdf5")
                && msg.contains("0.00|0.00|0|0")
                && msg.contains("[2, 2, 4]"),
            "{msg}"
        );
        std::fs::write(&p, b"this is not an HDF5 file").unwrap();
        let msg = read_images(&p, &f.nav.graph).unwrap_err().to_string();
        assert!(msg.contains("images.hdf5") && msg.contains("HDF5"), "{msg}");
        std::fs::remove_file(&p).unwrap();
        let msg = f.read_images().unwrap_err().to_string();
        assert!(
            msg.contains("images.hdf5") && msg.contains("not found"),
            "{msg}"
        );
        cleanup(&dir);
    }
}
