//! The task's targets exist in the world's rooms.

use navmem_sim::{generate, NavScene, RoomType, SceneId, VisibilityConfig};

#[test]
fn each_target_is_in_most_rooms_of_its_type() {
    for rt in RoomType::ALL {
        let targets = navmem_task::targets(rt);
        let mut with_target = vec![0; targets.len()];
        for i in 1..=30 {
            let layout = generate(SceneId::of(rt, i));
            for (k, t) in targets.iter().enumerate() {
                with_target[k] += layout.objects.iter().any(|o| o.category == *t) as usize;
            }
        }
        for (k, t) in targets.iter().enumerate() {
            assert!(
                with_target[k] >= 18,
                "{rt}: target {t} in only {} of 30 rooms",
                with_target[k]
            );
        }
    }
}

#[test]
fn reachable_targets_are_targets_seen_from_some_state() {
    let scene = NavScene::from_layout(
        &generate(SceneId::new(26).unwrap()),
        &VisibilityConfig::default(),
    );
    let reachable = navmem_task::reachable_targets(&scene);
    assert!(!reachable.is_empty());
    for t in navmem_task::targets(scene.room_type()) {
        let seen = scene.distances_to_category(t).contains(&0);
        assert_eq!(reachable.contains(t), seen, "{t}");
    }
}
