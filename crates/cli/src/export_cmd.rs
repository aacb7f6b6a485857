//! `navmem export`: built-in scenes written in SAVN's offline format.

use std::path::Path;

use anyhow::{Context, Result};
use serde_json::json;

use navmem::task::{Split, SplitScheme};
use navmem::world::SceneId;

use navmem::world::{self, World};

use crate::output::print_json;
use crate::pictures::parse_size;

#[allow(clippy::too_many_arguments)]
pub(crate) fn cmd_export(
    settings: &navmem::Settings,
    out: &Path,
    scenes: Vec<SceneId>,
    split: Option<Split>,
    scheme: SplitScheme,
    images: Option<&str>,
    features: Option<&str>,
    json: bool,
) -> Result<()> {
    let size = images.map(parse_size).transpose()?;
    let ids: Vec<SceneId> = match split {
        Some(sp) => world::scheme_split_scenes(settings, sp, scheme)?,
        None => scenes,
    };
    let world = World::builtin();
    let bar = world::progress_bar(ids.len() as u64, "exporting scenes", !json);
    let mut rows = Vec::new();
    for id in ids {
        bar.set_message(id.name());
        let layout = world.layout(id);
        let nav = world.nav_scene(id);
        let dir = out.join(navmem::data::scene_folder_name(id));
        navmem::data::export_scene(&nav, Some(&layout), &dir, size)
            .with_context(|| format!("exporting {id}"))?;
        if let Some(file) = features {
            navmem::features::export_features(settings, id, &dir, file)
                .with_context(|| format!("exporting the features of {id}"))?;
        }
        rows.push(json!({"scene": id.name(), "dir": dir.display().to_string(), "states": nav.graph.len(), "objects": nav.objects.len(), "images": size.is_some(), "features": features}));
        bar.inc(1);
    }
    bar.finish_and_clear();
    if json {
        print_json(&json!(rows));
    } else {
        for r in &rows {
            println!(
                "{} -> {} ({} states, {} objects)",
                r["scene"].as_str().unwrap_or(""),
                r["dir"].as_str().unwrap_or(""),
                r["states"],
                r["objects"]
            );
        }
    }
    Ok(())
}
