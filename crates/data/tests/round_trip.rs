//! Export built-in scenes in SAVN's layout, load them back: the same scene.

use std::path::{Path, PathBuf};

use navmem_data::{export_scene, load_scene, scene_folder_name};
use navmem_sim::{generate, Action, NavScene, SceneId, StateId, VisibilityConfig};
use navmem_task::EpisodeSet;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("navmem-data-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn shipped_test_episodes() -> EpisodeSet {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../episodes/test.json");
    EpisodeSet::load(&p).unwrap()
}

fn assert_same_scene(a: &NavScene, b: &NavScene) {
    assert_eq!(a.id, b.id);
    assert_eq!(a.graph.keys(), b.graph.keys(), "{}: state keys", a.name);
    assert_eq!(a.graph.positions(), b.graph.positions());
    for s in 0..a.graph.len() as StateId {
        for act in Action::ALL {
            let (x, y) = (a.graph.step(s, act), b.graph.step(s, act));
            assert_eq!(x, y, "{}: step({}, {act})", a.name, a.graph.key(s));
        }
    }
    // The files list the objects seen from some state (SAVN's data lists no other).
    let seen: Vec<_> = a
        .objects
        .iter()
        .enumerate()
        .filter(|&(o, _)| {
            (0..a.graph.len() as StateId).any(|s| a.visibility.visible(s).contains(&(o as u32)))
        })
        .map(|(_, obj)| obj.clone())
        .collect();
    assert_eq!(seen, b.objects, "{}: objects", a.name);
    for s in 0..a.graph.len() as StateId {
        let ids = |n: &NavScene| -> Vec<String> {
            n.visibility
                .visible(s)
                .iter()
                .map(|&o| n.objects[o as usize].object_id.clone())
                .collect()
        };
        assert_eq!(ids(a), ids(b));
    }
}

#[test]
fn built_in_scenes_round_trip_through_savn_files() {
    let root = temp_dir("roundtrip");
    let episodes = shipped_test_episodes();
    let mut checked_episodes = 0;
    for n in [26, 426, 228] {
        let id = SceneId::new(n).unwrap();
        let layout = generate(id);
        let nav = NavScene::from_layout(&layout, &VisibilityConfig::default());
        let dir = root.join(scene_folder_name(id));
        export_scene(&nav, Some(&layout), &dir, None).unwrap();
        for f in ["graph.json", "grid.json", "visible_object_map.json"] {
            assert!(dir.join(f).is_file(), "{f} written");
        }
        let loaded = load_scene(&dir).unwrap();
        assert_eq!(loaded.nav.name, format!("FloorPlan{n}_physics"));
        assert_same_scene(&nav, &loaded.nav);
        let grid = loaded.grid.expect("grid.json read");
        assert_eq!(grid.len(), nav.graph.positions().len());

        // The shipped episodes of the scene have the same optimal lengths.
        for t in navmem_task::reachable_targets(&nav) {
            assert_eq!(
                nav.distances_to_category(t),
                loaded.nav.distances_to_category(t),
                "{}: distances to {t}",
                nav.name
            );
        }
        for ep in episodes.episodes.iter().filter(|e| e.scene == id.name()) {
            let s = loaded.nav.state_id(&ep.start).expect("start is a state");
            let d = loaded.nav.distances_to_category(&ep.target)[s as usize];
            assert_eq!(d + 1, ep.optimal_length, "episode {}", ep.id);
            checked_episodes += 1;
        }
        // A second export of the loaded scene gives byte-identical files.
        let again = root.join(format!("again{n}"));
        export_scene(&loaded.nav, None, &again, None).unwrap();
        for f in ["graph.json", "grid.json", "visible_object_map.json"] {
            assert_eq!(
                std::fs::read(dir.join(f)).unwrap(),
                std::fs::read(again.join(f)).unwrap(),
                "{f} of FloorPlan{n}"
            );
        }
    }
    assert!(
        checked_episodes > 20,
        "only {checked_episodes} episodes checked"
    );
    // No temporary files are left behind.
    for entry in std::fs::read_dir(root.join("FloorPlan26_physics")).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "left over {name}");
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// SAVN's episode set-up takes a shortest path to every object `visible_object_map.json`
/// lists and fails on one seen from no state: navmem writes only objects seen somewhere,
/// and still reads a file that lists one with no state.
#[test]
fn the_visible_object_map_lists_only_objects_seen_somewhere() {
    let root = temp_dir("visible-map");
    let mut unseen_in_rooms = 0;
    for n in navmem_task::SplitScheme::Paper.scenes(navmem_task::Split::Test) {
        let nav = NavScene::from_layout(&generate(n), &VisibilityConfig::default());
        let text = navmem_data::visible_object_map_json(&nav);
        let map: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&text).unwrap();
        for (oid, states) in &map {
            let states = states.as_array().unwrap();
            assert!(
                !states.is_empty(),
                "{}: {oid} listed with no state",
                nav.name
            );
        }
        unseen_in_rooms += nav.objects.len() - map.len();
    }
    assert!(
        unseen_in_rooms > 0,
        "the test rooms have objects seen from no state"
    );
    // A file in the older layout (an object with an empty list) still reads.
    let id = SceneId::new(26).unwrap();
    let nav = NavScene::from_layout(&generate(id), &VisibilityConfig::default());
    let dir = root.join(scene_folder_name(id));
    export_scene(&nav, None, &dir, None).unwrap();
    let path = dir.join("visible_object_map.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let with_empty = format!("{{\"Apple|+9.00|+0.90|+9.00\": [], {}", &text[1..]);
    std::fs::write(&path, with_empty).unwrap();
    let loaded = load_scene(&dir).unwrap();
    assert_eq!(loaded.nav.objects[0].category, "Apple");
    assert_eq!(loaded.nav.objects.len(), text.matches("\": [").count() + 1);
    let _ = std::fs::remove_dir_all(&root);
}

#[cfg(feature = "hdf5")]
#[test]
fn exported_images_are_the_rendered_views_and_features_round_trip() {
    use navmem_sim::{Camera, Outputs, RenderScene, Renderer, DEFAULT_FOV};
    let root = temp_dir("images");
    let id = SceneId::new(426).unwrap();
    let layout = generate(id);
    let nav = NavScene::from_layout(&layout, &VisibilityConfig::default());
    let dir = root.join(scene_folder_name(id));
    export_scene(&nav, Some(&layout), &dir, Some((40, 30))).unwrap();
    let loaded = load_scene(&dir).unwrap();
    let images = loaded.read_images().unwrap();
    assert_eq!(images.shape, vec![30, 40, 3]);
    assert_eq!(images.len(), nav.graph.len());
    let rs = RenderScene::new(&layout);
    let mut r = Renderer::new(40, 30);
    for s in [
        0,
        nav.graph.len() as StateId / 2,
        nav.graph.len() as StateId - 1,
    ] {
        let f = r.render(
            &rs,
            &Camera::at_state(nav.graph.key(s), DEFAULT_FOV),
            Outputs::RGB,
        );
        assert_eq!(images.get(s), &f.rgb[..], "image of {}", nav.graph.key(s));
    }

    let shape = [1usize, 8, 2, 2];
    let n: usize = shape.iter().product();
    let data: Vec<f32> = (0..n * nav.graph.len()).map(|i| i as f32 * 0.5).collect();
    let fpath = dir.join("resnet18_featuremap.hdf5");
    navmem_data::h5::write_features(&fpath, nav.graph.keys(), &shape, &data).unwrap();
    let feats = loaded
        .read_features("resnet18_featuremap.hdf5", Some(&shape))
        .unwrap();
    assert_eq!(feats.shape, shape.to_vec());
    assert_eq!(feats.data, data);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn images_without_a_layout_are_refused() {
    let id = SceneId::new(426).unwrap();
    let nav = NavScene::from_layout(&generate(id), &VisibilityConfig::default());
    let root = temp_dir("nolayout");
    let e = export_scene(&nav, None, &root.join("x"), Some((30, 30))).unwrap_err();
    assert!(e.to_string().contains("layout"), "{e}");
    let _ = std::fs::remove_dir_all(&root);
}
