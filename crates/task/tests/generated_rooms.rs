//! Generated training rooms: never one of the named AI2-THOR rooms (names, seeds, rooms),
//! in the training split's proportions, and nested (a larger set holds a smaller one).

use std::collections::{BTreeSet, HashSet};

use navmem_sim::types::MAX_GENERATED_INDEX;
use navmem_sim::{generate, RoomType, SceneId};
use navmem_task::{generated_training_rooms, Split, SplitScheme, MAX_TRAINING_ROOMS};

#[test]
fn generated_rooms_never_collide_with_the_named_rooms() {
    let named: Vec<SceneId> = SceneId::all().collect();
    let named_names: HashSet<String> = named.iter().map(|s| s.name()).collect();
    let named_seeds: HashSet<u64> = named.iter().map(|s| s.seed_key()).collect();
    // Every generated room there can be, not only the first few: distinct names and seed
    // keys, none of them a named room's, and every name parses back to its room.
    let mut seeds = HashSet::new();
    let mut names = HashSet::new();
    for t in RoomType::ALL {
        for i in 1..=MAX_GENERATED_INDEX {
            let g = SceneId::generated(t, i).unwrap();
            assert!(g.is_generated() && g.floorplan().is_none());
            assert!(seeds.insert(g.seed_key()), "{g}: seed key repeated");
            assert!(
                !named_seeds.contains(&g.seed_key()),
                "{g}: a named room's seed"
            );
            let name = g.name();
            assert!(
                name.starts_with("Gen-") && !name.contains("FloorPlan"),
                "{name}"
            );
            assert!(!named_names.contains(&name));
            if i <= 300 {
                assert_eq!(name.parse::<SceneId>().unwrap(), g);
                assert!(names.insert(name));
            }
        }
    }
    assert_eq!(SceneId::generated(RoomType::Kitchen, 0), None);
    assert_eq!(
        SceneId::generated(RoomType::Kitchen, MAX_GENERATED_INDEX + 1),
        None
    );
    // The rooms themselves differ from every named room of their type.
    let named_rooms: BTreeSet<Vec<u8>> = named
        .iter()
        .map(|&s| serde_json::to_vec(&generate(s).objects).unwrap())
        .collect();
    for g in generated_training_rooms(80).unwrap() {
        let layout = generate(g);
        assert_eq!(layout.scene, g);
        assert!(
            !named_rooms.contains(&serde_json::to_vec(&layout.objects).unwrap()),
            "{g}"
        );
    }
}

#[test]
fn training_sets_keep_the_proportions_and_nest() {
    let count = |v: &[SceneId], t: RoomType| v.iter().filter(|s| s.room_type() == t).count();
    let v320 = generated_training_rooms(320).unwrap();
    assert_eq!(v320.len(), 320);
    for t in RoomType::ALL {
        assert_eq!(count(&v320, t), 80);
    }
    let v1000 = generated_training_rooms(1000).unwrap();
    assert!(v320.iter().all(|s| v1000.contains(s)));
    let v81 = generated_training_rooms(81).unwrap();
    assert_eq!(count(&v81, RoomType::Kitchen), 21);
    assert_eq!(count(&v81, RoomType::Bathroom), 20);
    for s in &v1000 {
        assert_eq!(SplitScheme::Paper.split_of(*s), Split::Train);
        assert_eq!(SplitScheme::Savn.split_of(*s), Split::Train);
    }
    // The same call gives the same rooms.
    assert_eq!(v320, generated_training_rooms(320).unwrap());
    for bad in [0, 3, MAX_TRAINING_ROOMS + 1] {
        let e = generated_training_rooms(bad).unwrap_err();
        assert!(e.contains(&bad.to_string()), "{e}");
    }
    // The validation and test splits are the named rooms, whatever the training set.
    assert_eq!(SplitScheme::Paper.scenes(Split::Val).len(), 20);
    assert!(SplitScheme::Paper
        .scenes(Split::Test)
        .iter()
        .all(|s| !s.is_generated()));
}
