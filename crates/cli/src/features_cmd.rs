//! `navmem features`: render and encode every state of the chosen scenes once, into the
//! feature cache (f16, keyed by the encoder's identity), reusing what is already there.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::ValueEnum;
use rayon::prelude::*;
use serde_json::json;

use navmem_data::features::{cache_path, SceneFeatures};
use navmem_nn::{CompactEncoder, ImageEncoder, ResNetEncoder};
use navmem_sim::{
    Camera, Outputs, RenderScene, Renderer, SceneId, Split, SplitScheme, DEFAULT_FOV,
};

use crate::world::{self, World};

#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
pub enum EncoderKind {
    /// The compact CNN trained in-project (weights/encoder_default.safetensors).
    Default,
    /// torchvision ResNet-18 layer4 from a user-given weights file (--weights), 224x224.
    Resnet18,
}

/// The feature cache folder: `$NAVMEM_CACHE`, else `$XDG_CACHE_HOME/navmem`, else `~/.cache/navmem`.
pub fn default_cache_root() -> PathBuf {
    if let Some(p) = std::env::var_os("NAVMEM_CACHE") {
        return PathBuf::from(p);
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(|| PathBuf::from(".cache"));
    base.join("navmem").join("features")
}

pub fn load_encoder(kind: EncoderKind, weights: Option<&Path>) -> Result<Box<dyn ImageEncoder>> {
    let device = navmem_nn::device_from_env()?;
    Ok(match kind {
        EncoderKind::Default => Box::new(match weights {
            Some(w) => CompactEncoder::load(w, &device)?,
            None => CompactEncoder::load_default(&device)?,
        }),
        EncoderKind::Resnet18 => {
            let w = weights.context("--encoder resnet18 needs --weights FILE (torchvision ResNet-18, .pth or .safetensors)")?;
            Box::new(ResNetEncoder::load(w, (224, 224), &device)?)
        }
    })
}

/// Features of one scene from the cache, built first if missing or stale.
/// Returns the features and whether they were reused.
pub fn scene_features(
    world: &World,
    enc: &dyn ImageEncoder,
    root: &Path,
    id: SceneId,
) -> Result<(SceneFeatures, bool)> {
    // The state graph alone gives the keys (no visibility needed to check the cache).
    let layout = world.layout(id);
    let graph = navmem_sim::StateGraph::from_positions(&world::reachable_positions(&layout));
    let path = cache_path(root, &enc.id(), &id.name());
    if path.exists() {
        match SceneFeatures::read(&path) {
            Ok(f) if f.matches(&enc.id(), graph.keys()) => return Ok((f, true)),
            Ok(_) => tracing::info!(
                "{}: stale (other encoder or states), rebuilding",
                path.display()
            ),
            Err(e) => tracing::warn!("{e}; rebuilding"),
        }
    }
    let (w, h) = enc.input_size();
    let rs = RenderScene::new(&layout);
    let keys = graph.keys();
    // Render all states in parallel, then encode in one call (the encoder batches).
    let mut rgb = vec![0u8; keys.len() * w * h * 3];
    rgb.par_chunks_mut(w * h * 3)
        .zip(keys.par_iter())
        .for_each_init(
            || (Renderer::new(w, h), navmem_sim::Frame::default()),
            |(r, f), (out, key)| {
                r.render_into(&rs, &Camera::at_state(*key, DEFAULT_FOV), Outputs::RGB, f);
                out.copy_from_slice(&f.rgb);
            },
        );
    let values = enc.encode(&rgb, keys.len());
    let feats = SceneFeatures::from_f32(&enc.id(), &id.name(), &enc.output_shape(), keys, &values);
    feats.write(&path)?;
    Ok((feats, false))
}

pub fn run(
    kind: EncoderKind,
    weights: Option<&Path>,
    split: Option<Split>,
    scenes: &[SceneId],
    cache: Option<&Path>,
    json_out: bool,
) -> Result<()> {
    let enc = load_encoder(kind, weights)?;
    let root = cache
        .map(Path::to_path_buf)
        .unwrap_or_else(default_cache_root);
    let ids: Vec<SceneId> = if scenes.is_empty() {
        SceneId::all()
            .filter(|s| split.is_none_or(|sp| s.split(SplitScheme::Paper) == sp))
            .collect()
    } else {
        scenes.to_vec()
    };
    let world = World::builtin();
    let bar = world::progress_bar(ids.len() as u64, "features", !json_out);
    let t = Instant::now();
    let (mut states, mut reused, mut bytes, mut peak_scene) = (0usize, 0usize, 0usize, 0usize);
    for &id in &ids {
        bar.set_message(id.name());
        let (f, was_cached) = scene_features(&world, enc.as_ref(), &root, id)?;
        states += f.len();
        reused += was_cached as usize;
        bytes += f.len() * f.bytes_per_state();
        peak_scene = peak_scene.max(f.len());
        bar.inc(1);
    }
    bar.finish_and_clear();
    let secs = t.elapsed().as_secs_f64();
    let [c, h, w] = enc.output_shape();
    let (iw, ih) = enc.input_size();
    // Peak RAM of a build: one scene's images (u8) + f32 features + f16 copy.
    let peak_ram = peak_scene * (iw * ih * 3 + c * h * w * 6);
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
    for (_, folder) in navmem_data::list_scene_dirs(dir)? {
        let sf = navmem_data::load_scene(&folder)?;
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

static PLACE_ENCODER: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// The global `--place-encoder`: weights of a compact encoder whose features S_f and the
/// map memory graph see instead of the default encoder's. Once per process.
pub fn set_place_encoder(weights: &Path) {
    let _ = PLACE_ENCODER.set(weights.to_path_buf());
}

/// Scenes with their default-encoder features from the cache (built where missing or
/// stale), for the trainers and the learned agents; with `--place-encoder`, also that
/// encoder's features for S_f (cached the same way).
pub fn env_scenes(
    ids: &[SceneId],
    cache: Option<&Path>,
    progress: bool,
) -> Result<Vec<navmem_train::EnvScene>> {
    let enc = load_encoder(EncoderKind::Default, None)?;
    let place = match PLACE_ENCODER.get() {
        Some(w) => Some(
            load_encoder(EncoderKind::Default, Some(w))
                .with_context(|| format!("--place-encoder {}", w.display()))?,
        ),
        None => None,
    };
    let root = cache
        .map(Path::to_path_buf)
        .unwrap_or_else(default_cache_root);
    let world = World::builtin();
    let bar = world::progress_bar(ids.len() as u64, "loading scenes + features", progress);
    let mut out = Vec::with_capacity(ids.len());
    for &id in ids {
        bar.set_message(id.name());
        let (f, _) = scene_features(&world, enc.as_ref(), &root, id)?;
        let nav = world.nav_scene(id);
        let mut es = navmem_train::EnvScene::new(nav, f).with_context(|| id.name())?;
        if let Some(p) = &place {
            let (pf, _) = scene_features(&world, p.as_ref(), &root, id)?;
            es = es.with_place_features(pf).with_context(|| id.name())?;
        }
        out.push(es);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// The ids of a split's scenes (paper split).
pub fn split_ids(split: Split) -> Vec<SceneId> {
    SceneId::all()
        .filter(|s| s.split(SplitScheme::Paper) == split)
        .collect()
}
