//! The target detector's data: labelled renders of rooms to train it (the renderer's
//! instance ids and depth are the labels, on training and generated rooms only), and every
//! state's detection scores, cached beside the features (the detector reads only the
//! camera's RGB and range images, so its scores of a state never change).

use std::path::Path;

use anyhow::{Context, Result};
use rayon::prelude::*;

use navmem_data::features::SceneFeatures;
pub use navmem_nn::{
    train_detector, Detector, DetectorData, DetectorFigures, DetectorReport, DetectorTrainConfig,
};
use navmem_sim::{Camera, Frame, Layout, Outputs, RenderScene, Renderer, SceneId, DEFAULT_FOV};
use navmem_task::Split;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::world::{self, World};
use crate::Settings;

/// The categories the shipped detector detects: every room type's targets, once.
pub fn target_categories() -> Vec<String> {
    let mut cats: Vec<String> = navmem_sim::RoomType::ALL
        .iter()
        .flat_map(|&t| navmem_task::targets(t).iter().map(|c| c.to_string()))
        .collect();
    cats.sort();
    cats.dedup();
    cats
}

/// Range (metres from the camera to each pixel's surface) from a frame's planar depth
/// and the camera's field of view: what a robot computes from its depth image and
/// intrinsics. 0 stays 0 (nothing hit).
pub fn range_image(frame: &Frame, fov: f32) -> Vec<f32> {
    let (w, h) = (frame.width, frame.height);
    let f = (h as f32 * 0.5) / (fov.to_radians() * 0.5).tan();
    let (cx, cy) = (w as f32 * 0.5, h as f32 * 0.5);
    let mut out = Vec::with_capacity(w * h);
    for py in 0..h {
        let ry = (cy - py as f32 - 0.5) / f;
        for px in 0..w {
            let rx = (px as f32 + 0.5 - cx) / f;
            out.push(frame.depth[py * w + px] * (1.0 + rx * rx + ry * ry).sqrt());
        }
    }
    out
}

/// Labelled views of `states` of one room (`room` tags them): per category and cell of
/// a `grid` x `grid` grid, 1 where a pixel of an object of that category is within
/// `reach` metres (the visibility rule's distance).
fn label_views(
    layout: &Layout,
    states: &[navmem_sim::StateKey],
    size: usize,
    grid: usize,
    categories: &[String],
    reach: f32,
    room: u32,
) -> DetectorData {
    let rs = RenderScene::new(layout);
    // Instance id (1-based) -> category index, None for non-target objects.
    let cat_of: Vec<Option<usize>> = std::iter::once(None)
        .chain(
            layout
                .objects
                .iter()
                .map(|o| categories.iter().position(|c| *c == o.category)),
        )
        .collect();
    let k = categories.len();
    let parts: Vec<DetectorData> = states
        .par_chunks(32)
        .map_init(
            || (Renderer::new(size, size), Frame::default()),
            |(r, f), keys| {
                let mut d = DetectorData::new(size, grid, categories.to_vec());
                for key in keys {
                    r.render_into(&rs, &Camera::at_state(*key, DEFAULT_FOV), Outputs::ALL, f);
                    let range = range_image(f, DEFAULT_FOV);
                    let mut cells = vec![0u8; k * grid * grid];
                    for py in 0..size {
                        for px in 0..size {
                            let i = py * size + px;
                            let inst = f.instance[i] as usize;
                            let Some(Some(c)) = cat_of.get(inst) else {
                                continue;
                            };
                            if range[i] > 0.0 && range[i] <= reach {
                                let cell = (py * grid / size) * grid + px * grid / size;
                                cells[c * grid * grid + cell] = 1;
                            }
                        }
                    }
                    d.rgb.extend_from_slice(&f.rgb);
                    d.range
                        .extend(range.iter().map(|&v| half::f16::from_f32(v)));
                    d.cells.extend(cells);
                    d.room.push(room);
                    d.len += 1;
                }
                d
            },
        )
        .collect();
    let mut out = DetectorData::new(size, grid, categories.to_vec());
    for p in parts {
        out.extend(p);
    }
    out
}

/// Labelled views of room `id` for the detector, tagged `room`: `per_room` random states
/// (every state where None), rendered at `size` pixels, labelled on a `grid` grid.
pub fn labelled_views(
    world: &World,
    id: SceneId,
    room: u32,
    per_room: Option<usize>,
    (size, grid): (usize, usize),
    seed: u64,
) -> DetectorData {
    let layout = world.layout(id);
    let graph = navmem_sim::StateGraph::from_positions(&world::reachable_positions(&layout));
    let mut keys = graph.keys().to_vec();
    if let Some(n) = per_room {
        keys.shuffle(&mut ChaCha8Rng::seed_from_u64(
            seed ^ navmem_nn::weights::fnv1a64(id.name().as_bytes()),
        ));
        keys.truncate(n);
    }
    let reach = navmem_sim::VisibilityConfig::default().max_distance;
    label_views(
        &layout,
        &keys,
        size,
        grid,
        &target_categories(),
        reach,
        room,
    )
}

/// What `navmem train detector` trains on.
#[derive(Debug, Clone)]
pub struct DetectorTraining {
    /// Random views per training room.
    pub views_per_room: usize,
    /// Generated training rooms added to the settings' training rooms.
    pub generated_rooms: usize,
    /// Views per val room it is validated on (None: every state).
    pub val_views_per_room: Option<usize>,
    /// The optimiser's settings.
    pub train: DetectorTrainConfig,
    /// Where the weights go.
    pub out: std::path::PathBuf,
    /// Show progress bars.
    pub progress: bool,
}

/// Train the detector on labelled views of the training rooms (plus generated ones),
/// validate it on every state of the val rooms, write it with its report.
pub fn train(settings: &Settings, t: &DetectorTraining) -> Result<DetectorReport> {
    if settings.dataset().is_some() {
        anyhow::bail!("the detector trains on the built-in rooms' renders; a dataset has no instance labels to train it on");
    }
    let t0 = std::time::Instant::now();
    let world = World::builtin();
    let cfg = navmem_nn::detector::DetectorConfig::new(target_categories());
    let layout = (cfg.trunk.input, cfg.grid());
    let mut ids = world::split_scenes(settings, Split::Train)?;
    if t.generated_rooms > 0 {
        ids.extend(
            navmem_task::generated_training_rooms(t.generated_rooms).map_err(anyhow::Error::msg)?,
        );
        ids.sort();
        ids.dedup();
    }
    let bar = world::progress_bar(ids.len() as u64, "render training views", t.progress);
    let mut data = DetectorData::new(layout.0, layout.1, target_categories());
    for (r, &id) in ids.iter().enumerate() {
        data.extend(labelled_views(
            &world,
            id,
            r as u32,
            Some(t.views_per_room),
            layout,
            t.train.seed,
        ));
        bar.inc(1);
    }
    bar.finish();
    let trained = train_detector(&data, &t.train)?;
    let train_views = data.len;
    drop(data);
    let val = world::split_scenes(settings, Split::Val)?;
    let bar = world::progress_bar(val.len() as u64, "validate on val rooms", t.progress);
    let mut figures = DetectorFigures::new(target_categories());
    for (r, &id) in val.iter().enumerate() {
        let views = labelled_views(&world, id, r as u32, t.val_views_per_room, layout, 0);
        figures.add(&trained.detector, &views);
        bar.inc(1);
    }
    bar.finish();
    let mut report = figures.report();
    report.train_views = train_views;
    report.parameters = trained.parameters;
    report.epoch_loss = trained.epoch_loss;
    report.weights_file = t.out.display().to_string();
    report.seconds = t0.elapsed().as_secs_f64();
    trained.detector.save(&report, &t.out)?;
    Ok(report)
}

/// Load the settings' detector; an error naming the file.
pub fn load_detector(settings: &Settings) -> Result<Detector> {
    let path = &settings.detector_weights;
    Detector::load(path, &navmem_nn::cpu_device())
        .with_context(|| format!("target detector {}", path.display()))
}

/// Every state's detection scores of room `id` (states x categories) from the cache,
/// computed first if missing or stale. Returns the scores and whether they were reused.
pub fn scene_detections(
    world: &World,
    det: &Detector,
    root: &Path,
    id: SceneId,
) -> Result<(SceneFeatures, bool)> {
    let shape = [det.categories().len()];
    crate::features::cached_per_state(world, root, id, det.id(), &shape, |rs, keys| {
        let s = det.input_size();
        // Render in parallel, then detect in one call (the detector batches).
        let mut rgb = vec![0u8; keys.len() * s * s * 3];
        let mut range = vec![0f32; keys.len() * s * s];
        rgb.par_chunks_mut(s * s * 3)
            .zip(range.par_chunks_mut(s * s))
            .zip(keys.par_iter())
            .for_each_init(
                || (Renderer::new(s, s), Frame::default()),
                |(r, f), ((rgb, range), key)| {
                    r.render_into(rs, &Camera::at_state(*key, DEFAULT_FOV), Outputs::ALL, f);
                    rgb.copy_from_slice(&f.rgb);
                    range.copy_from_slice(&range_image(f, DEFAULT_FOV));
                },
            );
        det.detect(&rgb, &range, keys.len())
    })
}

/// `scenes` with every state's detection scores of the settings' detector attached (from
/// the cache, computed where missing), so the views carry them.
pub fn with_detections(
    settings: &Settings,
    scenes: Vec<navmem_envs::EnvScene>,
    progress: bool,
) -> Result<Vec<navmem_envs::EnvScene>> {
    let det = load_detector(settings)?;
    let world = World::builtin();
    crate::features::attach_to_scenes(scenes, "loading detections", progress, |es| {
        let (d, _) = scene_detections(&world, &det, &settings.cache_dir, es.scene.id)?;
        Ok(es.with_detections(d)?)
    })
}
