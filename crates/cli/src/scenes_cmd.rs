//! `navmem scenes`: the built-in rooms (and generated training rooms) listed (the table or JSON list that `--dataset`
//! shares).

use anyhow::Result;

use navmem::task::{Split, SplitScheme};
use navmem::world::{RoomType, SceneId};

use navmem::world;

use crate::output::print_json;

pub(crate) fn cmd_scenes(
    settings: &navmem::Settings,
    split: Option<Split>,
    room_type: Option<RoomType>,
    scheme: SplitScheme,
    json: bool,
) -> Result<()> {
    let ids: Vec<SceneId> = world::builtin_scenes(settings, split, scheme)?
        .into_iter()
        .filter(|s| room_type.is_none_or(|t| s.room_type() == t))
        .collect();
    let rows = world::scene_summaries(&ids, scheme);
    print_scene_rows(&rows, json)
}

/// The `scenes` table or JSON list (shared by built-in rooms and dataset folders).
pub(crate) fn print_scene_rows(rows: &[world::SceneSummary], json: bool) -> Result<()> {
    if json {
        print_json(&serde_json::to_value(rows)?);
    } else {
        println!(
            "{:<20} {:<11} {:<6} {:>9} {:>7} {:>8}  targets present",
            "scene", "type", "split", "positions", "states", "objects"
        );
        for r in rows {
            println!(
                "{:<20} {:<11} {:<6} {:>9} {:>7} {:>8}  {}",
                r.name,
                r.room_type,
                r.split,
                r.positions,
                r.states,
                r.objects,
                r.targets_present.join(", ")
            );
        }
    }
    Ok(())
}
