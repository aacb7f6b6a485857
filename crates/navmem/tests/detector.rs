//! The shipped target detector on rendered views of an unseen (val) room: it reads only
//! the RGB and range images; the renderer's labels here only judge it.

use std::path::PathBuf;

use navmem::detector::{labelled_views, load_detector, range_image, target_categories};
use navmem::world::World;
use navmem::Settings;

fn settings() -> Settings {
    Settings::from_home(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")).unwrap()
}

#[test]
fn the_detector_finds_the_fridge_of_an_unseen_kitchen() {
    let det = load_detector(&settings()).unwrap();
    assert_eq!(det.categories(), target_categories().as_slice());
    let id: navmem::SceneId = "FloorPlan21".parse().unwrap();
    let world = World::builtin();
    let data = labelled_views(&world, id, 0, Some(300), (det.input_size(), 8), 7);
    let mut figures = navmem::detector::DetectorFigures::new(det.categories().to_vec());
    figures.add(&det, &data);
    let report = figures.report();
    let fridge = report.per_category_auc["Fridge"];
    assert!(fridge > 0.9, "Fridge AUC {fridge:.3} in {id}");
    // One view that shows the fridge within reach, and one that shows none of it.
    let k = det.categories().iter().position(|c| c == "Fridge").unwrap();
    let (seeing, blind) = (
        (0..data.len)
            .find(|&i| data.sees(i, k))
            .expect("a view of the fridge"),
        (0..data.len)
            .find(|&i| !data.sees(i, k))
            .expect("a view without it"),
    );
    let s = data.size;
    let score = |i: usize| {
        let range: Vec<f32> = data.range[i * s * s..(i + 1) * s * s]
            .iter()
            .map(|v| v.to_f32())
            .collect();
        det.detect(&data.rgb[i * s * s * 3..(i + 1) * s * s * 3], &range, 1)[k]
    };
    assert!(
        score(seeing) > score(blind),
        "{} vs {}",
        score(seeing),
        score(blind)
    );
}

#[test]
fn range_is_depth_along_each_pixel_s_ray() {
    let f = navmem::world::Frame {
        width: 2,
        height: 2,
        depth: vec![1.0; 4],
        ..Default::default()
    };
    let r = range_image(&f, 90.0);
    // A 90-degree camera of 2 x 2 pixels: each pixel's ray is (+-0.5, +-0.5, 1).
    for v in r {
        assert!((v - 1.5f32.sqrt()).abs() < 1e-6, "{v}");
    }
}
