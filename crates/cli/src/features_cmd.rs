//! `navmem features`: render and encode every state of the chosen scenes once, into the
//! feature cache (f16, keyed by the encoder's identity), reusing what is already there.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use rayon::prelude::*;
use serde_json::json;

use navmem::features::{load_encoder, scene_features, EncoderKind};
use navmem::task::{Split, SplitScheme};
use navmem::world::SceneId;
use navmem::world::{self, World};
use navmem::Settings;

pub fn run(
    settings: &Settings,
    kind: EncoderKind,
    weights: Option<&Path>,
    split: Option<Split>,
    scenes: &[SceneId],
    cache: Option<&Path>,
    json_out: bool,
) -> Result<()> {
    let enc = load_encoder(settings, kind, weights)?;
    let root = cache.map_or_else(|| settings.cache_dir.clone(), Path::to_path_buf);
    let ids: Vec<SceneId> = if scenes.is_empty() {
        world::builtin_scenes(settings, split, SplitScheme::Paper)?
    } else {
        scenes.to_vec()
    };
    let world = World::builtin();
    let bar = world::progress_bar(ids.len() as u64, "features", !json_out);
    let t = Instant::now();
    // Scenes in parallel as well as the states within one: a scene's encoding alone keeps
    // the cores only partly busy. Each worker has its own encoder (it holds the burn
    // module's buffers).
    let built: Vec<(usize, bool, usize)> = ids
        .par_iter()
        .map_init(
            || load_encoder(settings, kind, weights),
            |worker, &id| {
                let worker = worker.as_ref().map_err(|e| anyhow::anyhow!("{e:#}"))?;
                let (f, was_cached) = scene_features(&world, worker.as_ref(), &root, id)?;
                bar.inc(1);
                Ok((f.len(), was_cached, f.len() * f.bytes_per_state()))
            },
        )
        .collect::<Result<_>>()?;
    let states: usize = built.iter().map(|b| b.0).sum();
    let reused = built.iter().filter(|b| b.1).count();
    let bytes: usize = built.iter().map(|b| b.2).sum();
    let peak_scene = built.iter().map(|b| b.0).max().unwrap_or(0);
    bar.finish_and_clear();
    let secs = t.elapsed().as_secs_f64();
    let [c, h, w] = enc.output_shape();
    let (iw, ih) = enc.input_size();
    // Peak RAM of a build: per worker, one scene's images (u8) + f32 features + f16 copy.
    let peak_ram = rayon::current_num_threads() * peak_scene * (iw * ih * 3 + c * h * w * 6);
    let v = json!({
        "encoder": enc.id(), "shape": [c, h, w], "scenes": ids.len(), "scenes_reused": reused,
        "states": states, "seconds": secs, "bytes_per_state": c * h * w * 2, "bytes_total": bytes,
        "peak_build_ram_bytes": peak_ram, "cache": root.join(enc.id()).display().to_string(),
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} scenes ({} reused from the cache), {states} states, {c}x{h}x{w} f16 = {} bytes per state, {:.1} MB in all, {secs:.1} s",
            ids.len(),
            reused,
            c * h * w * 2,
            bytes as f64 / 1e6
        );
        println!("encoder {} -> {}", enc.id(), root.join(enc.id()).display());
    }
    Ok(())
}

/// `navmem features --dataset DIR`: a SAVN dataset's own feature files (e.g.
/// `resnet18_featuremap.hdf5`) are used as they are: read, checked against the scene's
/// graph (every state present, one shape) and reported, never re-encoded.
pub fn dataset(dir: &Path, file: &str, json_out: bool) -> Result<()> {
    let t = Instant::now();
    let mut rows = Vec::new();
    for (_, folder) in navmem::data::list_scene_dirs(dir)? {
        let sf = navmem::data::load_scene(&folder)?;
        let f = sf.read_features(file, None)?;
        rows.push(json!({
            "scene": sf.nav.name, "states": f.len(), "shape": f.shape,
            "bytes_per_state": f.per_state() * 4, "file": folder.join(file).display().to_string(),
        }));
    }
    let v = json!({"dataset": dir.display().to_string(), "file": file, "scenes": rows, "seconds": t.elapsed().as_secs_f64()});
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for r in &rows {
            println!(
                "{}: {} states x {} (float32, used as stored)",
                r["scene"].as_str().unwrap_or(""),
                r["states"],
                r["shape"]
            );
        }
        println!(
            "{} scenes read in {:.2} s",
            rows.len(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// `navmem --dataset DIR features --encode-images --features FILE`: every scene's
/// images.hdf5 encoded by the chosen encoder into FILE (SAVN's layout), so that the
/// networks can train and run on features of that encoder.
pub fn encode_dataset(
    settings: &Settings,
    dir: &Path,
    kind: EncoderKind,
    weights: Option<&Path>,
    file: &str,
    json_out: bool,
) -> Result<()> {
    let enc = load_encoder(settings, kind, weights)?;
    let scenes = navmem::data::list_scene_dirs(dir)?;
    let bar = world::progress_bar(scenes.len() as u64, "encoding images", !json_out);
    let t = Instant::now();
    let mut states = 0;
    for (id, folder) in &scenes {
        bar.set_message(id.name());
        states += navmem::features::encode_dataset_images(enc.as_ref(), folder, file)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let secs = t.elapsed().as_secs_f64();
    let [c, h, w] = enc.output_shape();
    let v = json!({
        "dataset": dir.display().to_string(), "encoder": enc.id(), "file": file,
        "shape": [c, h, w], "scenes": scenes.len(), "states": states, "seconds": secs,
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} scenes, {states} images encoded by {} into {c}x{h}x{w} features ({file} in each scene folder), {secs:.1} s",
            scenes.len(),
            enc.id()
        );
    }
    Ok(())
}
