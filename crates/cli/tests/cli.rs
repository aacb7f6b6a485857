//! The `navmem` binary as a user runs it: JSON contracts, pictures, clear errors.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The binary with its feature cache in `cache` (tests do not share the user's cache).
fn navmem_in(cache: impl AsRef<Path>) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_navmem"));
    c.env("NAVMEM_CACHE", cache.as_ref());
    c
}

/// The feature cache of the tests that do not test the cache itself, so that each room is
/// encoded once per test run rather than once per test: `$NAVMEM_TEST_CACHE` (tools/test.sh
/// gives the Python tests the same one), else a folder in cargo's temporary folder for
/// tests. Cache files are written atomically, so tests running at once fill it together.
fn test_cache() -> PathBuf {
    std::env::var_os("NAVMEM_TEST_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_TARGET_TMPDIR")).join("feature-cache"))
}

/// Run `c`, check it succeeded (else fail with its stderr) and parse its stdout as JSON.
fn json_of(c: &mut Command) -> serde_json::Value {
    serde_json::from_slice(&succeeds(c).stdout).expect("JSON on stdout")
}

/// Run `c` and check it succeeded (else fail with its stderr).
fn succeeds(c: &mut Command) -> std::process::Output {
    let out = c.output().expect("navmem runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Run `c`, check it failed and that its stderr says `what`.
fn fails_saying(c: &mut Command, what: &str) {
    let out = c.output().expect("navmem runs");
    assert!(
        !out.status.success(),
        "expected a refusal mentioning {what}"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(what), "{err}");
}

fn navmem(args: &[&str]) -> (bool, String, String) {
    let out = navmem_in(test_cache())
        .args(args)
        .output()
        .expect("navmem runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn scenes_json_lists_every_scene_with_its_contract_fields() {
    let (ok, out, err) = navmem(&["scenes", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 120);
    for r in rows {
        for k in [
            "name",
            "room_type",
            "split",
            "positions",
            "states",
            "objects",
        ] {
            assert!(r.get(k).is_some(), "missing {k} in {r}");
        }
        assert_eq!(
            r["states"].as_u64().unwrap(),
            16 * r["positions"].as_u64().unwrap()
        );
    }
    let (ok, out, _) = navmem(&["scenes", "--split", "test", "--type", "bathroom", "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let names: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "FloorPlan426",
            "FloorPlan427",
            "FloorPlan428",
            "FloorPlan429",
            "FloorPlan430"
        ]
    );
}

#[test]
fn oracle_eval_json_gives_100_success_and_spl() {
    let (ok, out, err) = navmem(&["eval", "--agent", "oracle", "--split", "val", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let o = &v["overall"];
    assert_eq!(o["episodes"], 1000);
    for k in ["success", "spl", "success_l5", "spl_l5"] {
        assert_eq!(o[k].as_f64().unwrap(), 100.0, "{k}");
    }
    assert_eq!(v["by_room_type"].as_object().unwrap().len(), 4);
    // It reads the true map, and says so wherever its figures go.
    assert_eq!(v["agent"], "oracle [true map]");
    assert_eq!(v["privileged"], serde_json::json!(["true map"]));
}

#[test]
fn render_and_birdview_write_pngs() {
    let dir = std::env::temp_dir().join(format!("navmem-cli-{}", std::process::id()));
    let png = dir.join("view.png");
    let (ok, _, err) = navmem(&[
        "render",
        "FloorPlan28",
        "--size",
        "64x48",
        "--view",
        "all",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let img = image::open(&png).unwrap();
    assert_eq!(img.height(), 48);
    let map = dir.join("map.png");
    let (ok, _, err) = navmem(&[
        "birdview",
        "FloorPlan26",
        "--episode",
        "3",
        "-o",
        map.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(image::open(&map).unwrap().width() > 200);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_gives_errors_that_name_the_value() {
    let (ok, _, err) = navmem(&["render", "FloorPlan999", "-o", "/tmp/x.png"]);
    assert!(!ok);
    assert!(err.contains("FloorPlan999"), "{err}");
    let (ok, _, err) = navmem(&[
        "render",
        "FloorPlan1",
        "--state",
        "0.1|0|0|0",
        "-o",
        "/tmp/x.png",
    ]);
    assert!(!ok);
    assert!(err.contains("0.1|0|0|0"), "{err}");
    let (ok, _, err) = navmem(&[
        "render",
        "FloorPlan1",
        "--size",
        "12by3",
        "-o",
        "/tmp/x.png",
    ]);
    assert!(!ok);
    assert!(err.contains("12by3"), "{err}");
    let (ok, _, err) = navmem(&[
        "eval",
        "--agent",
        "oracle",
        "--episodes",
        "/nonexistent/eps.json",
    ]);
    assert!(!ok);
    assert!(err.contains("/nonexistent/eps.json"), "{err}");
}

#[test]
#[ignore = "slow (encodes the 20 val rooms): tools/test.sh runs it (--include-ignored)"]
fn eval_explore_json_reports_every_explorer_in_percent() {
    let (ok, out, err) = navmem(&["eval-explore", "--split", "val", "--runs", "1", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for a in ["explorer", "random", "frontier"] {
        let p = v["agents"][a]["objects_found"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&p), "{a}: {p}");
        assert!(v["agents"][a]["positions"].as_f64().unwrap() >= 1.0);
    }
    assert!(
        v["agents"]["frontier"]["objects_found"].as_f64()
            > v["agents"]["random"]["objects_found"].as_f64()
    );
    // The shipped explorer beats random on the val rooms too.
    assert!(
        v["agents"]["explorer"]["objects_found"].as_f64()
            > v["agents"]["random"]["objects_found"].as_f64()
    );
}

#[test]
fn explore_writes_the_visited_states_and_a_map() {
    let dir = std::env::temp_dir().join(format!("navmem-explore-{}", std::process::id()));
    let (ok, out, err) = navmem(&[
        "explore",
        "FloorPlan229",
        "--agent",
        "frontier",
        "--steps",
        "40",
        "-o",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let states: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("states.json")).unwrap()).unwrap();
    assert_eq!(states.len(), 41, "start + one state per step");
    assert_eq!(v["steps"], 40);
    assert!(image::open(dir.join("birdview.png")).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn exported_savn_folders_evaluate_like_the_builtin_world() {
    let dir = std::env::temp_dir().join(format!("navmem-export-{}", std::process::id()));
    let (ok, _, err) = navmem(&["export", "--split", "val", "--out", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "eval", "--agent", "random", "--split", "val", "--seed", "3", "--json",
        ];
        args.extend_from_slice(extra);
        let (ok, out, err) = navmem(&args);
        assert!(ok, "{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()["overall"].clone()
    };
    assert_eq!(run(&[]), run(&["--dataset", dir.to_str().unwrap()]));
    // Episodes drawn from the dataset's scenes are the shipped set, byte for byte.
    let drawn = dir.join("val_episodes.json");
    let gen = || {
        let (ok, _, err) = navmem(&[
            "gen-episodes",
            "--dataset",
            dir.to_str().unwrap(),
            "--split",
            "val",
            "-o",
            drawn.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
        err
    };
    gen();
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../episodes/val.json");
    assert_eq!(
        std::fs::read_to_string(&drawn).unwrap(),
        std::fs::read_to_string(shipped).unwrap()
    );
    // A dataset with only some scenes of the split: the episodes use those, the command
    // names the missing ones, and they evaluate on the dataset.
    for n in [21, 22] {
        std::fs::remove_dir_all(dir.join(format!("FloorPlan{n}_physics"))).unwrap();
    }
    let err = gen();
    assert!(
        err.contains("lacks 2") && err.contains("FloorPlan21, FloorPlan22"),
        "{err}"
    );
    let set: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&drawn).unwrap()).unwrap();
    let eps = set["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 1000);
    assert!(eps
        .iter()
        .all(|e| e["scene"] != "FloorPlan21" && e["scene"] != "FloorPlan22"));
    let v = run(&[
        "--dataset",
        dir.to_str().unwrap(),
        "--episodes",
        drawn.to_str().unwrap(),
        "--sample",
        "50",
    ]);
    assert_eq!(v["episodes"], 50);
    // Without --episodes, eval --dataset draws the same episodes itself.
    assert_eq!(
        run(&["--dataset", dir.to_str().unwrap(), "--sample", "50"]),
        v
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn features_are_cached_reused_and_invalidated_by_another_encoder() {
    let dir = std::env::temp_dir().join(format!("navmem-features-{}", std::process::id()));
    let cache = dir.join("cache");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "features",
            "--scenes",
            "FloorPlan426",
            "--cache",
            cache.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        let (ok, out, err) = navmem(&args);
        assert!(ok, "{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()
    };
    let first = run(&[]);
    assert_eq!(first["scenes_reused"], 0);
    assert_eq!(first["bytes_per_state"].as_u64().unwrap() % 2, 0);
    let second = run(&[]);
    assert_eq!(second["scenes_reused"], 1);
    assert_eq!(first["encoder"], second["encoder"]);
    // Other weights (one value changed) are another encoder: the cache is rebuilt.
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../weights/encoder_default.safetensors");
    let mut bytes = std::fs::read(&shipped).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x01;
    let other = dir.join("other.safetensors");
    std::fs::write(&other, bytes).unwrap();
    let third = run(&["--weights", other.to_str().unwrap()]);
    assert_eq!(third["scenes_reused"], 0);
    assert_ne!(third["encoder"], first["encoder"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "slow (encodes and trains on generated rooms): tools/test.sh runs it (--include-ignored)"]
fn generated_training_rooms_are_listed_rendered_cached_and_trained_on() {
    let dir = std::env::temp_dir().join(format!("navmem-gen-{}", std::process::id()));
    let cache = dir.join("cache");
    let names_of = |v: &serde_json::Value| -> Vec<String> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|r| r["name"].as_str().unwrap().to_string())
            .collect()
    };
    // Eight generated training rooms, two of each type; validation keeps the named rooms.
    let train = json_of(navmem_in(&cache).args([
        "--train-rooms",
        "8",
        "scenes",
        "--split",
        "train",
        "--json",
    ]));
    let names = names_of(&train);
    assert_eq!(names.len(), 8, "{train}");
    assert!(names.iter().all(|n| n.starts_with("Gen-")), "{names:?}");
    assert!(names.contains(&"Gen-LivingRoom-00002".to_string()));
    assert!(train
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["split"] == "train"));
    let val = json_of(navmem_in(&cache).args([
        "--train-rooms",
        "8",
        "scenes",
        "--split",
        "val",
        "--json",
    ]));
    assert_eq!(names_of(&val).len(), 20);
    assert!(names_of(&val).iter().all(|n| n.starts_with("FloorPlan")));
    // Rendered and mapped by name.
    let png = dir.join("view.png");
    succeeds(
        navmem_in(&cache)
            .args(["render", "Gen-Kitchen-00002", "--size", "64x48", "-o"])
            .arg(&png),
    );
    assert_eq!(image::open(&png).unwrap().height(), 48);
    let map = dir.join("map.png");
    succeeds(
        navmem_in(&cache)
            .args(["birdview", "Gen-Bathroom-00001", "-o"])
            .arg(&map),
    );
    assert!(image::open(&map).unwrap().width() > 200);
    // Their features are cached like the named rooms', then reused.
    let features = || {
        json_of(navmem_in(&cache).args([
            "--train-rooms",
            "4",
            "features",
            "--split",
            "train",
            "--json",
        ]))
    };
    let first = features();
    assert_eq!(
        (first["scenes"].as_u64(), first["scenes_reused"].as_u64()),
        (Some(4), Some(0)),
        "{first}"
    );
    assert_eq!(features()["scenes_reused"], 4);
    // A baseline trains on them, and its run folder names them.
    let run = dir.join("run");
    let train_on = |rooms: &str, frames: &str| {
        let mut c = navmem_in(&cache);
        c.args([
            "--train-rooms",
            rooms,
            "train",
            "baseline",
            "--frames",
            frames,
        ])
        .args([
            "--checkpoint-every",
            "1600",
            "--val-episodes",
            "4",
            "--json",
            "--out",
        ])
        .arg(&run);
        c
    };
    let v = json_of(&mut train_on("4", "1600"));
    assert_eq!(v["summary"]["frames"], 1600, "{v}");
    let recorded: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(run.join("train_scenes.json")).unwrap())
            .unwrap();
    assert_eq!(
        recorded,
        [
            "Gen-Kitchen-00001",
            "Gen-LivingRoom-00001",
            "Gen-Bedroom-00001",
            "Gen-Bathroom-00001"
        ]
    );
    // eval-rooms reads the run's training set and evaluates its checkpoint.
    let plot = dir.join("rooms.png");
    let curve = json_of(
        navmem_in(&cache)
            .arg("eval-rooms")
            .arg(&run)
            .args([
                "--split", "val", "--sample", "4", "--seeds", "2", "--json", "--plot",
            ])
            .arg(&plot),
    );
    assert_eq!(curve["runs"][0]["train_rooms"], 4, "{curve}");
    assert_eq!(curve["runs"][0]["generated"], true);
    assert_eq!(curve["runs"][0]["per_seed"].as_array().unwrap().len(), 2);
    assert_eq!(curve["episodes"], 4);
    assert!(image::open(&plot).unwrap().width() > 400);
    fails_saying(
        navmem_in(&cache).arg("eval-rooms").arg(&dir),
        "train_scenes.json",
    );
    // Resuming it on another training set is refused, naming the record.
    fails_saying(train_on("8", "3200").arg("--resume"), "train_scenes.json");
    // Exported in SAVN's layout, a generated room is a training room of the dataset.
    let data = dir.join("data");
    succeeds(
        navmem_in(&cache)
            .args(["export", "--scenes", "Gen-Kitchen-00001", "--out"])
            .arg(&data),
    );
    let listed = json_of(
        navmem_in(&cache)
            .arg("--dataset")
            .arg(&data)
            .args(["scenes", "--json"]),
    );
    assert_eq!(listed[0]["name"], "Gen-Kitchen-00001_physics", "{listed}");
    assert_eq!(listed[0]["split"], "train");
    // Bad sizes and names are named errors.
    fails_saying(
        navmem_in(&cache).args(["--train-rooms", "3", "scenes"]),
        "3 generated training rooms",
    );
    fails_saying(
        navmem_in(&cache)
            .args(["render", "Gen-Kitchen-1", "-o"])
            .arg(&png),
        "Gen-Kitchen-1",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scenes_render_and_birdview_read_a_dataset_folder() {
    let dir = std::env::temp_dir().join(format!("navmem-ds-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (ok, _, err) = navmem(&[
        "export",
        "--scenes",
        "FloorPlan426",
        "--images",
        "--size",
        "32x24",
        "--out",
        d,
    ]);
    assert!(ok, "{err}");
    let (ok, out, err) = navmem(&["scenes", "--dataset", d, "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v[0]["name"], "FloorPlan426_physics");
    assert_eq!(v[0]["room_type"], "Bathroom");
    let png = dir.join("view.png");
    let (ok, _, err) = navmem(&[
        "render",
        "FloorPlan426",
        "--dataset",
        d,
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (32, 24));
    let (ok, _, err) = navmem(&[
        "render",
        "FloorPlan426",
        "--dataset",
        d,
        "--view",
        "depth",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("RGB"), "{err}");
    let map = dir.join("map.png");
    let (ok, _, err) = navmem(&[
        "birdview",
        "FloorPlan426",
        "--dataset",
        d,
        "-o",
        map.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(image::open(&map).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dataset_feature_files_are_used_as_they_are() {
    let dir = std::env::temp_dir().join(format!("navmem-dsf-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (ok, _, err) = navmem(&["export", "--scenes", "FloorPlan427", "--out", d]);
    assert!(ok, "{err}");
    // A SAVN-style feature file: float32 (1, 8, 2, 2) per state key.
    let folder = dir.join("FloorPlan427_physics");
    let scene = navmem::data::load_scene(&folder).unwrap();
    let keys = scene.nav.graph.keys().to_vec();
    let data: Vec<f32> = (0..keys.len() * 32).map(|i| i as f32 * 0.5).collect();
    navmem::data::h5::write_features(
        &folder.join("resnet18_featuremap.hdf5"),
        &keys,
        &[1, 8, 2, 2],
        &data,
    )
    .unwrap();
    // This test process wrote the file through the HDF5 library, whose file lock can
    // outlive the write within the process; the reading child must not wait on it.
    let v = json_of(
        Command::new(env!("CARGO_BIN_EXE_navmem"))
            .args(["features", "--dataset", d, "--json"])
            .env("HDF5_USE_FILE_LOCKING", "FALSE"),
    );
    assert_eq!(
        v["scenes"][0]["states"].as_u64().unwrap() as usize,
        keys.len()
    );
    assert_eq!(v["scenes"][0]["shape"], serde_json::json!([1, 8, 2, 2]));
    // A missing file is an error naming it.
    let (ok, _, err) = navmem(&["features", "--dataset", d, "--features", "nope.hdf5"]);
    assert!(!ok && err.contains("nope.hdf5"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn learned_agents_on_exported_features_evaluate_like_the_builtin_path() {
    let dir = std::env::temp_dir().join(format!("navmem-dsagents-{}", std::process::id()));
    let cache = dir.join("cache");
    let data = dir.join("data");
    let eps = few_test_episodes(&dir, 5);
    let set: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&eps).unwrap()).unwrap();
    let mut scenes: Vec<&str> = set["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["scene"].as_str().unwrap())
        .collect();
    scenes.dedup();
    succeeds(
        navmem_in(&cache)
            .args(["export", "--features", "feats.hdf5", "--out"])
            .arg(&data)
            .arg("--scenes")
            .arg(scenes.join(","))
            // Images at the default encoder's input size, for --encode-images below.
            .args(["--images", "--size", "128x128"]),
    );
    let eval = |agent: &str, features: Option<&str>| {
        let mut c = navmem_in(&cache);
        c.args([
            "eval", "--agent", agent, "--alone", "--seeds", "2", "--json",
        ])
        .arg("--episodes")
        .arg(&eps);
        if let Some(f) = features {
            c.arg("--dataset").arg(&data).args(["--features", f]);
        }
        c.env("HDF5_USE_FILE_LOCKING", "FALSE");
        json_of(&mut c)
    };
    let builtin_baseline = eval("baseline", None);
    for agent in ["baseline", "memory"] {
        let builtin = eval(agent, None);
        assert_eq!(builtin["overall"]["episodes"], 5);
        assert_eq!(
            builtin,
            eval(agent, Some("feats.hdf5")),
            "{agent}: dataset path = built-in path"
        );
    }
    // The dataset's images encoded by the default encoder give the cache's features: the
    // same figures again.
    let v = json_of(
        navmem_in(&cache)
            .args([
                "features",
                "--encode-images",
                "--features",
                "encoded.hdf5",
                "--json",
            ])
            .arg("--dataset")
            .arg(&data)
            .env("HDF5_USE_FILE_LOCKING", "FALSE"),
    );
    assert_eq!(v["shape"], serde_json::json!([32, 7, 7]), "{v}");
    assert_eq!(
        builtin_baseline,
        eval("baseline", Some("encoded.hdf5")),
        "features encoded from the dataset's images = the cache's"
    );
    // Features of another shape than the policy's: refused with both shapes.
    let folder = data.join(format!("{}_physics", scenes[0]));
    let keys = navmem::data::load_scene(&folder)
        .unwrap()
        .nav
        .graph
        .keys()
        .to_vec();
    let odd: Vec<f32> = vec![0.5; keys.len() * 8 * 2 * 2];
    navmem::data::h5::write_features(&folder.join("odd.hdf5"), &keys, &[1, 8, 2, 2], &odd).unwrap();
    let mut c = navmem_in(&cache);
    c.args([
        "eval",
        "--agent",
        "baseline",
        "--features",
        "odd.hdf5",
        "--dataset",
    ])
    .arg(&data)
    .arg("--episodes")
    .arg(&eps)
    .env("HDF5_USE_FILE_LOCKING", "FALSE");
    let out = c.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("[8, 2, 2]") && err.contains("[32, 7, 7]"),
        "{err}"
    );
    // A feature file the folders lack is named.
    fails_saying(
        navmem_in(&cache)
            .args([
                "eval",
                "--agent",
                "baseline",
                "--features",
                "nope.hdf5",
                "--dataset",
            ])
            .arg(&data)
            .arg("--episodes")
            .arg(&eps),
        "nope.hdf5",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "slow (trains every network on a dataset, then reproduce --preset smoke): tools/test.sh runs it (--include-ignored)"]
fn the_pipeline_trains_and_runs_on_savn_shaped_dataset_features() {
    // A dataset of one training, one val and one test room with SAVN's 512 x 7 x 7
    // feature maps (float32 (1, 512, 7, 7) per state key, as h5py writes them; values
    // made up).
    let dir = std::env::temp_dir().join(format!("navmem-ds512-{}", std::process::id()));
    let data = dir.join("data");
    let d = data.to_str().unwrap();
    let (ok, _, err) = navmem(&[
        "export",
        "--scenes",
        "FloorPlan401,FloorPlan421,FloorPlan426",
        "--out",
        d,
    ]);
    assert!(ok, "{err}");
    for scene in ["FloorPlan401", "FloorPlan421", "FloorPlan426"] {
        let folder = data.join(format!("{scene}_physics"));
        let keys = navmem::data::load_scene(&folder)
            .unwrap()
            .nav
            .graph
            .keys()
            .to_vec();
        let per = 512 * 7 * 7;
        let values: Vec<f32> = (0..keys.len() * per)
            .map(|i| ((i as u64).wrapping_mul(2_654_435_761) % 1000) as f32 / 500.0)
            .collect();
        navmem::data::h5::write_features(
            &folder.join("feats.hdf5"),
            &keys,
            &[1, 512, 7, 7],
            &values,
        )
        .unwrap();
    }
    // SAVN's target words: glove_map300d.hdf5, one 300-d dataset per category name.
    let glove = dir.join("glove_map300d.hdf5");
    {
        let f = navmem::data::h5::hdf5::File::create(&glove).unwrap();
        for (i, name) in navmem::world::builtin_categories().iter().enumerate() {
            let v: Vec<f32> = (0..300)
                .map(|k| ((i * 7 + k) % 23) as f32 / 23.0 - 0.5)
                .collect();
            f.new_dataset_builder()
                .with_data(&v)
                .create(name.as_str())
                .unwrap();
        }
    }
    let cache = dir.join("cache");
    let run = dir.join("run");
    let with_data = |c: &mut Command| {
        c.args(["--dataset", d, "--features", "feats.hdf5", "--glove"])
            .arg(&glove)
            .env("HDF5_USE_FILE_LOCKING", "FALSE");
    };
    let mut train = navmem_in(&cache);
    train
        .args([
            "train",
            "baseline",
            "--frames",
            "1600",
            "--checkpoint-every",
            "1600",
        ])
        .args(["--val-episodes", "4", "--json", "--out"])
        .arg(&run);
    with_data(&mut train);
    let v = json_of(&mut train);
    assert_eq!(
        v["summary"]["last_validation"]["figures"]["episodes"], 4,
        "{v}"
    );
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("feature_shape = [512, 7, 7]"), "{config}");
    assert!(config.contains("embed_dim = 300"), "{config}");
    // Episodes drawn from the dataset's val room, then the trained policy evaluated there.
    let eps = dir.join("val.json");
    let (ok, _, err) = navmem(&[
        "gen-episodes",
        "--dataset",
        d,
        "--split",
        "val",
        "-o",
        eps.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let best = run.join("best.safetensors");
    let mut eval = navmem_in(&cache);
    eval.args([
        "eval", "--agent", "baseline", "--split", "val", "--sample", "10", "--json",
    ])
    .arg("--checkpoint")
    .arg(&best)
    .arg("--episodes")
    .arg(&eps);
    with_data(&mut eval);
    let v = json_of(&mut eval);
    assert_eq!(v["overall"]["episodes"], 10);
    // Without the 300-d words, and on the built-in rooms' 32 x 7 x 7 features, the same
    // checkpoint is refused.
    let eval_best = || {
        let mut c = navmem_in(&cache);
        c.args([
            "eval", "--agent", "baseline", "--split", "val", "--sample", "2",
        ])
        .args(["--dataset", d, "--features", "feats.hdf5", "--checkpoint"])
        .arg(&best)
        .env("HDF5_USE_FILE_LOCKING", "FALSE");
        c
    };
    fails_saying(eval_best().arg("--episodes").arg(&eps), "takes 300-d words");
    fails_saying(
        navmem_in(&cache)
            .args([
                "eval",
                "--agent",
                "baseline",
                "--split",
                "val",
                "--sample",
                "2",
                "--checkpoint",
            ])
            .arg(&best)
            .arg("--glove")
            .arg(&glove),
        "wants [512, 7, 7] features",
    );
    // A words file without one of the dataset's targets is refused, naming the file and
    // the target; the targets of room types the dataset does not hold are not asked for.
    let short = dir.join("glove_short.hdf5");
    {
        let f = navmem::data::h5::hdf5::File::create(&short).unwrap();
        for name in navmem::world::builtin_categories() {
            if name != "SoapBottle" && name != "Toaster" {
                f.new_dataset_builder()
                    .with_data(&[0.5f32; 300])
                    .create(name.as_str())
                    .unwrap();
            }
        }
    }
    fails_saying(
        eval_best().arg("--glove").arg(&short),
        "glove_short.hdf5: no vector for the target(s) SoapBottle",
    );
    // The whole pipeline on the dataset: explorer, S_f, S_o and baseline trained on its
    // training room (tiny budgets), the memory policy and the no-hint control fine-tuned
    // from that baseline, then the report on its test room.
    let out = dir.join("reproduce");
    let mut rep = navmem_in(&cache);
    rep.args(["reproduce", "--preset", "smoke", "--json", "--out"])
        .arg(&out);
    with_data(&mut rep);
    succeeds(&mut rep);
    let weights = out.join("weights");
    let shipped = [
        "explorer",
        "sf",
        "so",
        "baseline",
        "memory_start",
        "baseline_control",
    ];
    for name in shipped {
        assert!(
            weights.join(format!("{name}.safetensors")).exists(),
            "{name}"
        );
    }
    for name in ["explorer", "baseline", "memory", "baseline_control"] {
        let config =
            std::fs::read_to_string(out.join("runs").join(name).join("config.toml")).unwrap();
        assert!(
            config.contains("feature_shape = [512, 7, 7]"),
            "{name}: {config}"
        );
    }
    // Every stage's time is on record, and the record refuses another preset's stages.
    let stages = json_file(&out.join("stages.json"));
    let names = field_of_each(&stages["stages"], "stage");
    assert_eq!(names, [&shipped[..], &["report"]].concat(), "{stages}");
    assert!(stages["total_seconds"].as_f64().unwrap() > 0.0, "{stages}");
    let mut quick = navmem_in(&cache);
    quick
        .args(["reproduce", "--preset", "quick", "--out"])
        .arg(&out);
    with_data(&mut quick);
    fails_saying(&mut quick, "holds the smoke preset's stages");
    let report = table1_of_report(&out);
    // The memory policy and the control are fine-tuned with one budget (the smoke
    // preset's 3,200 frames, counted from the warm start) and validated.
    for name in ["memory", "baseline_control"] {
        let metrics =
            std::fs::read_to_string(out.join("runs").join(name).join("metrics.jsonl")).unwrap();
        let rows: Vec<serde_json::Value> = metrics
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let frames = rows.iter().filter_map(|r| r["frames"].as_u64()).max();
        assert_eq!(frames, Some(3200), "{name}: {metrics}");
        assert!(rows.iter().any(|r| r["kind"] == "val"), "{name}: {metrics}");
    }
    // The pose-aware agent built its memory from an exploration of the test room (the demo).
    assert_eq!(report["demo"]["scene"], "FloorPlan426", "{report}");
    assert!(
        report["demo"]["memory"]["nodes"].as_u64().unwrap() > 1,
        "{report}"
    );
    // The dataset has no images: the demo draws the map with the path, not the views.
    assert!(out.join("img/demo/birdview.png").exists(), "{report}");
    // The exploration and memory commands on the dataset with those weights.
    let mut mem = navmem_in(&cache);
    mem.args([
        "eval-memory",
        "--split",
        "test",
        "--episodes",
        "2",
        "--json",
        "--weights-dir",
    ])
    .arg(&weights);
    with_data(&mut mem);
    let v = json_of(&mut mem);
    assert_eq!(v["diagnostics"]["episodes"], 2, "{v}");
    let mut ex = navmem_in(&cache);
    ex.args([
        "eval-explore",
        "--split",
        "test",
        "--agents",
        "explorer,frontier",
        "--runs",
        "1",
        "--steps",
        "20",
        "--json",
        "--weights-dir",
    ])
    .arg(&weights);
    with_data(&mut ex);
    let v = json_of(&mut ex);
    assert_eq!(v["agents"]["explorer"]["runs"], 1, "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The first `n` shipped test episodes as an episode file.
fn few_test_episodes(dir: &std::path::Path, n: usize) -> std::path::PathBuf {
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../episodes/test.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shipped).unwrap()).unwrap();
    let eps = v["episodes"].as_array().unwrap()[..n].to_vec();
    v["episodes"] = serde_json::Value::Array(eps);
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("episodes.json");
    std::fs::write(&path, v.to_string()).unwrap();
    path
}

#[test]
fn eval_sample_takes_an_even_subset_and_logs_progress_when_not_a_terminal() {
    let (ok, out, err) = navmem(&["eval", "--agent", "random", "--sample", "25"]);
    assert!(ok, "{err}");
    assert!(out.contains("| **all** | 25 |"), "{out}");
    // stderr is a pipe here: plain progress lines instead of a bar.
    assert!(err.contains("random seed 0: 25/25"), "{err}");
    let (ok, _, err) = navmem(&["eval", "--agent", "random", "--sample", "0"]);
    assert!(!ok);
    assert!(err.contains("--sample 0"), "{err}");
}

#[test]
fn shipped_baseline_evaluates_over_seeds_deterministically() {
    let dir = std::env::temp_dir().join(format!("navmem-baseline-{}", std::process::id()));
    let eps = few_test_episodes(&dir, 6);
    let cache = dir.join("cache");
    let run = || {
        json_of(
            navmem_in(&cache)
                .args([
                    "eval", "--agent", "baseline", "--split", "test", "--seeds", "2", "--json",
                ])
                .arg("--episodes")
                .arg(&eps),
        )
    };
    let a = run();
    assert_eq!(a["seeds"], serde_json::json!([0, 1]));
    assert_eq!(a["overall"]["episodes"], 6);
    assert_eq!(a["per_seed"].as_array().unwrap().len(), 2);
    let s = a["overall"]["success"].as_f64().unwrap();
    assert!((0.0..=100.0).contains(&s));
    assert!(a["std"]["overall"]["success"].as_f64().unwrap() >= 0.0);
    assert_eq!(a, run(), "same seeds, same figures");
    // A checkpoint that is not a policy is refused with its name.
    let bad = dir.join("bad.safetensors");
    std::fs::write(&bad, b"not a checkpoint").unwrap();
    fails_saying(
        navmem_in(&cache)
            .args(["eval", "--agent", "baseline", "--checkpoint"])
            .arg(&bad)
            .arg("--episodes")
            .arg(&eps),
        "bad.safetensors",
    );
    // The cache file of the scene with its payload overwritten by f16 NaN (same size,
    // same header): a warning names it, it is rebuilt, and the figures do not move.
    let files: Vec<_> = walk(&cache)
        .into_iter()
        .filter(|p| p.ends_with("FloorPlan26.nvfc"))
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let mut bytes = std::fs::read(&files[0]).unwrap();
    // The payload (f16 values, ~3 KB per state) ends the file; its last megabyte, from an
    // even offset from the end, is whole values.
    let n = bytes.len();
    let tail = 1_000_000.min(n / 2) & !1;
    for c in bytes[n - tail..].chunks_exact_mut(2) {
        c.copy_from_slice(&[0x00, 0x7e]); // f16 NaN, little-endian
    }
    std::fs::write(&files[0], &bytes).unwrap();
    let out = navmem_in(&cache)
        .args([
            "eval", "--agent", "baseline", "--split", "test", "--seeds", "2", "--json",
        ])
        .arg("--episodes")
        .arg(&eps)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("FloorPlan26.nvfc") && err.contains("rebuilding"),
        "{err}"
    );
    let again: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(again, a, "the rebuilt cache gives the same figures");
    // The shipped baseline with 100,000 f16 values set to NaN: refused, tensor named.
    let shipped =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/baseline.safetensors");
    let mut w = std::fs::read(&shipped).unwrap();
    let header = u64::from_le_bytes(w[..8].try_into().unwrap()) as usize;
    let meta: serde_json::Value = serde_json::from_slice(&w[8..8 + header]).unwrap();
    let start = meta["lstm.weight_ih"]["data_offsets"][0].as_u64().unwrap() as usize;
    let base = 8 + header + start;
    for i in 0..100_000 {
        w[base + 2 * i..base + 2 * i + 2].copy_from_slice(&[0x00, 0x7e]);
    }
    let nan = dir.join("baseline_nan.safetensors");
    std::fs::write(&nan, &w).unwrap();
    fails_saying(
        navmem_in(&cache)
            .args(["eval", "--agent", "baseline", "--checkpoint"])
            .arg(&nan)
            .arg("--episodes")
            .arg(&eps),
        "baseline_nan.safetensors: tensor \"lstm.weight_ih\" holds 100000 NaN/inf values",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every file under `dir`.
fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn shipped_explorer_explores_with_a_map_and_states() {
    let dir = std::env::temp_dir().join(format!("navmem-explorer-{}", std::process::id()));
    let v = json_of(
        navmem_in(test_cache())
            .args([
                "explore",
                "FloorPlan28",
                "--agent",
                "explorer",
                "--steps",
                "50",
                "--json",
                "-o",
            ])
            .arg(&dir),
    );
    assert_eq!(v["agent"], "explorer");
    let states: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("states.json")).unwrap()).unwrap();
    assert_eq!(states.len(), 51);
    assert!(image::open(dir.join("birdview.png")).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn memory_diagnostics_report_percentages() {
    let v = json_of(navmem_in(test_cache()).args([
        "eval-memory",
        "--episodes",
        "3",
        "--steps",
        "40",
        "--json",
    ]));
    let d = &v["diagnostics"];
    assert_eq!(d["episodes"], 3);
    assert_eq!(d["mean_nodes"], 41.0, "start + one node per step");
    for k in [
        "shortcut_precision",
        "target_node_accuracy",
        "reloc_top1_within1",
        "reloc_top3_within2",
        "hint_closer",
    ] {
        let p = d[k].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&p), "{k}: {p}");
    }
    // Top-3 relocalisation can only be as good as the best explored state allows.
    assert!(d["reloc_top3_within1"].as_f64() <= d["reloc_possible_within1"].as_f64());
    // The pose-aware agent's explorer: the occupancy map on the depth camera.
    assert_eq!(v["exploration"], "Map");
    let d_default = d.clone();
    // The privileged frontier diagnostic explores instead of the map explorer...
    let v = json_of(navmem_in(test_cache()).args([
        "--exploration",
        "frontier",
        "eval-memory",
        "--episodes",
        "3",
        "--steps",
        "40",
        "--json",
    ]));
    assert_eq!(v["exploration"], "Frontier");
    assert_eq!(v["diagnostics"]["mean_nodes"], 41.0);
    // ... and is refused where it would train something other than the memory policy.
    fails_saying(
        navmem_in(test_cache()).args([
            "--exploration",
            "frontier",
            "train",
            "explorer",
            "--frames",
            "10",
        ]),
        "--exploration frontier is a diagnostic",
    );
    // eval-memory measures S_f and S_o, so the oracles do not apply to it.
    fails_saying(
        navmem_in(test_cache()).args(["--relocalize", "oracle", "eval-memory", "--episodes", "3"]),
        "do not apply",
    );
    // --place-encoder: the default encoder's own weights give the same features, so the
    // shipped S_f fits them and the figures are those of the first run.
    let enc = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../weights/encoder_default.safetensors"
    );
    let placed = json_of(
        navmem_in(test_cache())
            .args(["--place-encoder", enc])
            .args(["eval-memory", "--episodes", "3", "--steps", "40", "--json"]),
    );
    assert_eq!(placed["diagnostics"], d_default);
    // A missing file is named.
    fails_saying(
        navmem_in(test_cache()).args([
            "--place-encoder",
            "no/such/encoder.safetensors",
            "eval-memory",
        ]),
        "no/such/encoder.safetensors",
    );
}

#[test]
fn memory_eval_compares_with_baseline_and_random_on_the_same_episodes() {
    let dir = std::env::temp_dir().join(format!("navmem-evalmemagent-{}", std::process::id()));
    let eps = few_test_episodes(&dir, 4);
    let eval = |args: &[&str]| {
        let mut c = navmem_in(test_cache());
        c.args(args).arg("--episodes").arg(&eps);
        c
    };
    let v = json_of(&mut eval(&[
        "eval", "--agent", "memory", "--split", "test", "--json",
    ]));
    assert_eq!(v["agent"], "memory");
    assert_eq!(v["overall"]["episodes"], 4);
    for other in ["baseline", "random"] {
        assert_eq!(v["compared"][other]["agent"], other);
        assert_eq!(v["compared"][other]["overall"]["episodes"], 4);
    }
    // A baseline checkpoint has no hint inputs: refused by name.
    let baseline =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/baseline.safetensors");
    fails_saying(
        &mut eval(&[
            "eval",
            "--agent",
            "memory",
            "--alone",
            "--checkpoint",
            baseline.to_str().unwrap(),
        ]),
        "no hint inputs",
    );
    // The random-start ablation runs with its own shipped policy (memory).
    let v = json_of(&mut eval(&[
        "--explore-from",
        "random",
        "eval",
        "--agent",
        "memory",
        "--alone",
        "--json",
    ]));
    assert_eq!(v["overall"]["episodes"], 4);
    // The pose-aware agent on the same episodes, with its oracle-target diagnostic, with
    // the search policy confirming Done at the goal and with every goal scouted (walk
    // there, search from there); a memory policy (hint inputs) is refused as its search
    // policy.
    for extra in [
        &[][..],
        &["--target-node", "oracle"][..],
        &["--pose-confirm", "0.5"][..],
        &["--pose-trust", "2", "--pose-scout", "0"][..],
    ] {
        let mut args = extra.to_vec();
        args.extend(["eval", "--agent", "pose-memory", "--alone", "--json"]);
        let v = json_of(&mut eval(&args));
        // A run that reads the truth says so in its name and its "privileged" list.
        let oracle = extra.contains(&"oracle");
        let (name, labels) = if oracle {
            (
                "pose-memory [oracle target]",
                serde_json::json!(["oracle target"]),
            )
        } else {
            ("pose-memory", serde_json::json!([]))
        };
        assert_eq!(v["agent"], name, "{v}");
        assert_eq!(v["privileged"], labels, "{v}");
        assert_eq!(v["overall"]["episodes"], 4, "{v}");
    }
    // The text output of a privileged run says so before its table, and names the agent
    // with what it reads in Table 1.
    let (ok, text, err) = {
        let out = eval(&["--target-node", "oracle", "eval", "--agent", "pose-memory"])
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    assert!(ok, "{err}");
    assert!(
        text.starts_with(
            "PRIVILEGED: pose-memory [oracle target] reads the simulator's truth (oracle target)"
        ),
        "{text}"
    );
    assert!(text.contains("| pose-memory [oracle target] |"), "{text}");
    assert!(!text.contains("| pose-memory |"), "{text}");
    // Settings the pose-aware agent cannot honour are refused by name.
    fails_saying(
        &mut eval(&[
            "--explore-from",
            "random",
            "eval",
            "--agent",
            "pose-memory",
            "--alone",
        ]),
        "--agent pose-memory with --explore-from random",
    );
    // Lock-step (the default batch) and one by one give the same figures.
    for agent in ["memory", "pose-memory"] {
        let at = |batch: &str| {
            json_of(&mut eval(&[
                "--batch", batch, "eval", "--agent", agent, "--alone", "--json",
            ]))
        };
        assert_eq!(at("1")["overall"], at("3")["overall"], "{agent}");
    }
    // Their speed per phase, in lock-step with the trained explorer (the map explorer
    // plays its episodes one by one).
    let v = json_of(navmem_in(test_cache()).args([
        "--pose-explorer",
        "learned",
        "bench",
        "eval",
        "--agents",
        "memory,pose-memory",
        "--sample",
        "3",
        "--widths",
        "3",
        "--json",
    ]));
    for a in v["agents"].as_array().unwrap() {
        let runs = a["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 2, "{a}");
        assert_eq!(runs[1]["episodes_differing_from_batch_1"], 0, "{a}");
        let phases = runs[1]["phase_thread_seconds"].as_object().unwrap();
        for p in ["explore", "memory", "relocalise", "policy"] {
            assert!(phases[p].as_f64().unwrap() > 0.0, "{p} in {a}");
        }
    }
    let memory =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/memory.safetensors");
    fails_saying(
        &mut eval(&[
            "eval",
            "--agent",
            "pose-memory",
            "--alone",
            "--checkpoint",
            memory.to_str().unwrap(),
        ]),
        "takes no hints",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn memory_demo_prints_its_contract_and_writes_the_graph_and_gif() {
    let dir = std::env::temp_dir().join(format!("navmem-demomem-{}", std::process::id()));
    let v = json_of(
        navmem_in(test_cache())
            .args(["demo", "--agent", "memory", "--json", "--out"])
            .arg(dir.join("demo")),
    );
    for k in [
        "scene",
        "target",
        "success",
        "path_length",
        "optimal_length",
    ] {
        assert!(!v[k].is_null(), "{k} missing in {v}");
    }
    assert_eq!(v["memory"]["nodes"], 201, "start + 200 exploration steps");
    assert!(image::open(dir.join("demo/memory_graph.png")).is_ok());
    let gif = image::open(dir.join("demo/episode.gif")).unwrap();
    assert!(gif.width() > 300, "first-person view beside the map");
    // The default demo agent is the pose-aware one: its memory says where odometry put
    // the views and which node it walked to.
    let out = navmem_in(test_cache())
        .args(["demo", "--out"])
        .arg(dir.join("pose"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("the pose-memory agent looks for"), "{text}");
    assert!(text.contains("odometry"), "{text}");
    let v = json_of(
        navmem_in(test_cache())
            .args(["demo", "--json", "--out"])
            .arg(dir.join("pose")),
    );
    assert_eq!(v["agent"], "pose-memory", "{v}");
    assert_eq!(v["memory"]["nodes"], 201, "{v}");
    assert!(v["memory"]["cells"].as_u64().unwrap() > 1, "{v}");
    assert!(image::open(dir.join("pose/birdview.png")).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The JSON file at `path`.
fn json_file(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The string `field` of each object of the array `list`.
fn field_of_each<'a>(list: &'a serde_json::Value, field: &str) -> Vec<&'a str> {
    list.as_array()
        .unwrap()
        .iter()
        .map(|r| r[field].as_str().unwrap())
        .collect()
}

/// The report.json `navmem report` wrote into `out`, after checking its Table 1 rows: the
/// new memory agent, the paper's, the baseline, the equal-budget control and the bounds.
fn table1_of_report(out: &Path) -> serde_json::Value {
    let report = json_file(&out.join("report.json"));
    let rows = field_of_each(&report["table1"], "agent");
    let want = [
        "pose-memory",
        "memory",
        "baseline",
        "control",
        "random",
        "planner",
    ];
    assert_eq!(rows, want, "{report}");
    report
}

#[test]
#[ignore = "slow (evaluates every agent and draws the report): tools/test.sh runs it (--include-ignored)"]
fn report_writes_table1_with_every_agent() {
    let dir = std::env::temp_dir().join(format!("navmem-report-{}", std::process::id()));
    succeeds(
        navmem_in(test_cache())
            .args([
                "report",
                "--episodes",
                "4",
                "--seeds",
                "1",
                "--json",
                "--out",
            ])
            .arg(dir.join("r")),
    );
    table1_of_report(&dir.join("r"));
    let md = std::fs::read_to_string(dir.join("r/report.md")).unwrap();
    assert!(md.contains("Table 1") && md.contains("| memory |") && md.contains("| control |"));
    assert!(md.contains("the pose-aware memory agent"));
    assert!(dir.join("r/img/demo/birdview.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Malformed episode files are refused by every agent with one line naming the file and
/// the bad value, exit code 1, never a panic.
#[test]
fn malformed_episode_files_are_named_errors_for_every_agent() {
    let dir = std::env::temp_dir().join(format!("navmem-bad-episodes-{}", std::process::id()));
    let good = few_test_episodes(&dir, 2);
    let set: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&good).unwrap()).unwrap();
    let with_first = |key: &str, value: serde_json::Value| {
        let mut v = set.clone();
        v["episodes"][0][key] = value;
        v.to_string()
    };
    let mut no_episodes = set.clone();
    no_episodes["episodes"] = serde_json::json!([]);
    // (file contents, what the error must name)
    let cases: Vec<(&str, String, &str)> = vec![
        ("empty", no_episodes.to_string(), "holds no episodes"),
        ("blank", String::new(), "not a valid episode set"),
        (
            "scene",
            with_first("scene", "FloorPlan999".into()),
            "FloorPlan999",
        ),
        (
            "target",
            with_first("target", "Spaceship".into()),
            "Spaceship",
        ),
        (
            "start",
            with_first("start", "9.75|9.75|0|0".into()),
            "9.75|9.75|0|0",
        ),
        (
            "length",
            with_first("optimal_length", 99.into()),
            "optimal_length 99",
        ),
        (
            "types",
            with_first("optimal_length", "six".into()),
            "not a valid episode set",
        ),
    ];
    for (name, text, what) in &cases {
        let file = dir.join(format!("{name}.json"));
        std::fs::write(&file, text).unwrap();
        for agent in [
            "random",
            "oracle",
            "baseline",
            "memory",
            "planner",
            "pose-memory",
        ] {
            let out = navmem_in(test_cache())
                .args(["eval", "--agent", agent, "--alone", "--episodes"])
                .arg(&file)
                .output()
                .expect("navmem runs");
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{agent} on {name}: {err}");
            assert!(!err.contains("panicked"), "{agent} on {name}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{agent} on {name}: {err}");
            assert!(
                err.contains(&format!("{name}.json")) && err.contains(what),
                "{agent} on {name}: want the file and {what:?} in {err}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A reader that stops early (`navmem scenes | head -1`) ends the command quietly.
#[test]
fn a_closed_output_pipe_ends_the_command_without_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_navmem"))
        .args(["scenes"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("navmem runs");
    // Close the read end before the rows are written (building them takes milliseconds).
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}

/// Bad command-line values, zero, negative and huge numbers among them: each is a one-line
/// error (clap's, exit 2, or the command's, exit 1), never a panic or an abort.
#[test]
fn bad_values_are_named_errors_never_panics() {
    let out = std::env::temp_dir().join(format!("navmem-bad-values-{}.png", std::process::id()));
    let o = out.to_str().unwrap();
    let cases: &[&[&str]] = &[
        &["--motion-noise", "1.5", "eval", "--agent", "random"],
        &["--motion-noise", "-0.1", "eval", "--agent", "random"],
        &["render", "FloorPlan26", "--size", "0x0", "--out", o],
        &[
            "render",
            "FloorPlan26",
            "--size",
            "99999999x99999999",
            "--out",
            o,
        ],
        &["render", "FloorPlan26", "--size", "-5x3", "--out", o],
        &["render", "FloorPlan26", "--size", "5x3x", "--out", o],
        &["render", "FloorPlan26", "--size", "", "--out", o],
        &[
            "render",
            "FloorPlan26",
            "--state",
            "1.00|2.00|7|0",
            "--out",
            o,
        ],
        &[
            "render",
            "FloorPlan26",
            "--state",
            "99.00|99.00|0|0",
            "--out",
            o,
        ],
        &[
            "render",
            "FloorPlan26",
            "--state",
            "nan|nan|0|0",
            "--out",
            o,
        ],
        &["render", "FloorPlan26", "--fov", "0", "--out", o],
        &["render", "FloorPlan26", "--fov", "nan", "--out", o],
        &["render", "FloorPlan26", "--fov", "-1e300", "--out", o],
        &["render", "FloorPlan9999", "--out", o],
        &["explore", "FloorPlan26", "--steps", "0", "--out", o],
        &[
            "explore",
            "FloorPlan26",
            "--steps",
            "99999999999",
            "--out",
            o,
        ],
        &["explore", "FloorPlan26", "--steps", "-3", "--out", o],
        &["eval", "--agent", "random", "--sample", "0"],
        &["eval", "--agent", "random", "--sample", "-1"],
        &[
            "eval",
            "--agent",
            "random",
            "--sample",
            "99999999999999999999999",
        ],
        &["eval", "--agent", "random", "--seeds", "0"],
        &["eval", "--agent", "random", "--seeds", "-1"],
        &["eval", "--agent", "random", "--seeds", "1000000"],
        &[
            "eval",
            "--agent",
            "random",
            "--seed",
            "18446744073709551615",
            "--seeds",
            "2",
        ],
        &["eval", "--agent", "random", "--seed", "-5"],
        &["eval", "--agent", "nobody"],
        &["eval", "--agent", "random", "--split", "nope"],
        &["eval-explore", "--runs", "0"],
        &["eval-memory", "--episodes", "0"],
        &["report", "--seeds", "0"],
        &["scenes", "--split", "holdout"],
        &["train", "baseline", "--num-envs", "0", "--out", o],
        &["train", "baseline", "--lr", "nan", "--out", o],
        &["train", "baseline", "--lr", "0", "--out", o],
        &["train", "explorer", "--frames", "-5", "--out", o],
        &["--pose-confirm", "nan", "eval", "--agent", "pose-memory"],
        &["--pose-scout", "-1", "eval", "--agent", "pose-memory"],
        &[
            "train",
            "baseline",
            "--init-from",
            "/nonexistent/baseline.safetensors",
            "--out",
            o,
        ],
    ];
    for args in cases {
        let r = Command::new(env!("CARGO_BIN_EXE_navmem"))
            .args(*args)
            .env(
                "NAVMEM_CACHE",
                std::env::temp_dir().join("navmem-bad-values-cache"),
            )
            .output()
            .expect("navmem runs");
        let err = String::from_utf8_lossy(&r.stderr);
        let code = r.status.code();
        assert!(
            matches!(code, Some(1) | Some(2)),
            "{args:?}: exit {code:?}, stderr:\n{err}"
        );
        assert!(err.starts_with("error:"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    println!("{} bad command lines, each a named error", cases.len());
}

#[test]
fn bench_lstm_times_both_recurrences_and_they_agree() {
    let v = json_of(navmem_in(test_cache()).args(["bench", "lstm", "--json"]));
    let rows = v["rows"].as_array().unwrap();
    for unroll in ["a2c 20 x 16", "a3c 30 x 1"] {
        for part in [
            "input product",
            "recurrence, tensor ops",
            "recurrence, one op",
        ] {
            let r: Vec<_> = rows
                .iter()
                .filter(|r| r["unroll"] == unroll && r["part"] == part)
                .collect();
            assert_eq!(r.len(), 1, "{unroll} {part}");
            assert!(r[0]["forward_ms"].as_f64().unwrap() > 0.0, "{}", r[0]);
            assert!(r[0]["backward_ms"].as_f64().unwrap() > 0.0, "{}", r[0]);
        }
        let d = rows
            .iter()
            .find(|r| r["unroll"] == unroll && r["part"] == "difference")
            .unwrap();
        assert!(d["max_hidden_diff"].as_f64().unwrap() < 1e-5, "{d}");
        assert!(d["max_grad_diff"].as_f64().unwrap() < 1e-4, "{d}");
    }
}

#[test]
fn bench_acting_times_each_packing_where_it_applies_and_they_agree() {
    let v = json_of(navmem_in(test_cache()).args(["bench", "acting", "--json"]));
    let rows = v["forwards"].as_array().unwrap();
    for net in ["default", "savn"] {
        let of = |n: u64, w: &str| {
            rows.iter()
                .filter(|r| r["net"] == net && r["rows"] == n && r["weights"] == w)
                .count()
        };
        for n in [1, 4, 16, 32, 64, 128] {
            assert_eq!(of(n, "f32"), 1, "{net} {n}");
            assert_eq!(of(n, "f16 (frozen)"), usize::from(n == 1), "{net} {n}");
            assert_eq!(
                of(n, "f32 packed (rollout)"),
                usize::from((2..=32).contains(&n)),
                "{net} {n}"
            );
        }
    }
    for r in rows {
        assert!(r["ms"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["max_logit_diff"].as_f64().unwrap() < 1e-3, "{r}");
    }
}

/// What a user reads: the text output of the commands of docs/cli.md, run on small
/// inputs, has no Rust debug text (`SceneId { ..`, `Some(..)`) and no terminal escape
/// codes when it goes to a pipe, with the logs on; a missing file's error names its cause
/// once.
#[test]
fn text_output_has_no_debug_text_or_escape_codes() {
    let dir = tempdir_for("text-output");
    let d = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let runs: Vec<Vec<String>> = [
        vec!["scenes"],
        vec!["bench", "sim"],
        vec!["eval-memory", "--episodes", "2"],
        vec![
            "eval", "--agent", "random", "--split", "val", "--sample", "5",
        ],
        vec!["eval", "--agent", "baseline", "--sample", "3", "--alone"],
        vec!["render", "FloorPlan28", "-o", &d("view.png")],
        vec!["birdview", "FloorPlan426", "-o", &d("map.png")],
        vec![
            "explore",
            "FloorPlan426",
            "--agent",
            "random",
            "-o",
            &d("explore"),
        ],
        vec!["demo", "--out", &d("demo")],
    ]
    .into_iter()
    .map(|r| r.into_iter().map(str::to_string).collect())
    .collect();
    for args in &runs {
        let out = navmem_in(test_cache())
            .args(args)
            .env("NAVMEM_LOG", "info")
            .output()
            .expect("navmem runs");
        let (stdout, stderr) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        assert!(out.status.success(), "{args:?}: {stderr}");
        for (what, text) in [("stdout", &stdout), ("stderr", &stderr)] {
            for bad in ["{ ", "Some(", "None)", "\u{1b}["] {
                assert!(
                    !text.contains(bad),
                    "{args:?} {what} holds {bad:?}:\n{text}"
                );
            }
        }
    }
    // A missing file: the cause once, on one line.
    for args in [
        vec![
            "eval",
            "--agent",
            "random",
            "--episodes",
            "/no/such/episodes.json",
        ],
        vec![
            "eval",
            "--agent",
            "baseline",
            "--sample",
            "2",
            "--checkpoint",
            "/no/such.safetensors",
        ],
    ] {
        let out = navmem_in(test_cache()).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.matches("os error 2").count() <= 1, "{args:?}: {err}");
    }
    let out = navmem_in(test_cache())
        .args(["features", "--scenes", "FloorPlan26"])
        .env("NAVMEM_ENCODER_WEIGHTS", "/no/such/encoder.safetensors")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.matches("/no/such/encoder.safetensors").count(),
        1,
        "{err}"
    );
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fresh scratch folder of this test process.
fn tempdir_for(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("navmem-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The docs' `--checkpoint weights/NAME` runs outside the checkout: a relative name that
/// is not there is found in the weights folder; a name found nowhere is refused by name.
#[test]
fn shipped_checkpoint_names_resolve_against_the_weights_folder() {
    let elsewhere = tempdir_for("elsewhere");
    let run = |ck: &str| {
        navmem_in(test_cache())
            .current_dir(&elsewhere)
            .args([
                "eval",
                "--agent",
                "baseline",
                "--sample",
                "2",
                "--json",
                "--checkpoint",
                ck,
            ])
            .output()
            .unwrap()
    };
    for ck in [
        "weights/baseline_generated.safetensors",
        "baseline_generated.safetensors",
    ] {
        let out = run(ck);
        assert!(
            out.status.success(),
            "{ck}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = run("weights/no_such.safetensors");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("weights/no_such.safetensors"));
    let _ = std::fs::remove_dir_all(&elsewhere);
}

/// README's library example is the example program the tests build.
#[test]
fn the_readme_library_example_is_the_example_program() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let example = std::fs::read_to_string(root.join("crates/navmem/examples/table1.rs")).unwrap();
    let start = readme
        .find("// crates/navmem/examples/table1.rs")
        .expect("README shows the example");
    let shown = &readme[start..];
    let shown = &shown[shown.find('\n').unwrap() + 1..shown.find("```").unwrap()];
    let program = &example[example.find("fn main()").unwrap()..];
    assert_eq!(
        shown, program,
        "README.md's library example differs from examples/table1.rs"
    );
}
