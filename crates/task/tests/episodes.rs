//! The shipped episode sets: they match the generator, and every target is reachable.

use std::collections::BTreeMap;
use std::path::Path;

use navmem_sim::{generate, NavScene, RoomType, SceneId, VisibilityConfig};
use navmem_task::episodes::{EPISODES_PER_ROOM_TYPE, EPISODE_SEED};
use navmem_task::{generate_episodes, EpisodeSet};
use navmem_task::{Split, SplitScheme};

fn shipped(split: &str) -> EpisodeSet {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../episodes")
        .join(format!("{split}.json"));
    EpisodeSet::load(&p).unwrap()
}

fn check_split(split: Split) {
    let set = shipped(split.name());
    let ids: Vec<SceneId> = SplitScheme::Paper.scenes(split);
    let scenes: BTreeMap<String, NavScene> = ids
        .iter()
        .map(|&id| {
            (
                id.name(),
                NavScene::from_layout(&generate(id), &VisibilityConfig::default()),
            )
        })
        .collect();
    assert_eq!(set.episodes.len(), 4 * EPISODES_PER_ROOM_TYPE);
    for rt in RoomType::ALL {
        assert_eq!(
            set.episodes.iter().filter(|e| e.room_type == rt).count(),
            EPISODES_PER_ROOM_TYPE
        );
    }
    for e in &set.episodes {
        let s = &scenes[&e.scene];
        let start = s
            .state_id(&e.start)
            .unwrap_or_else(|| panic!("episode {}: start {} not a state", e.id, e.start));
        assert_eq!(e.start.horizon, 0);
        assert!(navmem_task::targets(e.room_type).contains(&e.target.as_str()));
        let d = s.distances_to_category(&e.target)[start as usize];
        assert!(d != u32::MAX, "episode {}: target unreachable", e.id);
        assert_eq!(e.optimal_length, d + 1, "episode {}", e.id);
        assert!(e.optimal_length >= 2);
    }
    // And the file is exactly what the generator makes today.
    let refs: Vec<&NavScene> = scenes.values().collect();
    let regenerated = generate_episodes(&refs, EPISODES_PER_ROOM_TYPE, EPISODE_SEED);
    assert_eq!(set.episodes, regenerated, "episodes/{split}.json is stale: rerun `navmem gen-episodes --split {split} -o episodes/{split}.json`");
}

#[test]
fn shipped_test_episodes_are_valid_and_current() {
    check_split(Split::Test);
}

#[test]
fn shipped_val_episodes_are_valid_and_current() {
    check_split(Split::Val);
}
