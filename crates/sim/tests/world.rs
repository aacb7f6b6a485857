//! Properties of the built-in world: determinism, room sizes, movement, BFS, visibility.

use std::collections::BTreeSet;
use std::sync::OnceLock;

use navmem_sim::layout::largest_connected_region;
use navmem_sim::render::Outputs;
use navmem_sim::{
    generate, Action, Camera, NavScene, RenderScene, Renderer, RoomType, SceneId, StateKey,
    VisibilityConfig,
};
use proptest::prelude::*;

/// A few scenes of each type, built once for all tests.
fn scenes() -> &'static Vec<NavScene> {
    static S: OnceLock<Vec<NavScene>> = OnceLock::new();
    S.get_or_init(|| {
        [3, 27, 204, 229, 310, 326, 402, 430]
            .iter()
            .map(|&n| {
                NavScene::from_layout(
                    &generate(SceneId::new(n).unwrap()),
                    &VisibilityConfig::default(),
                )
            })
            .collect()
    })
}

#[test]
fn scene_generation_is_deterministic_byte_for_byte() {
    for id in SceneId::all() {
        let a = serde_json::to_vec(&generate(id)).unwrap();
        let b = serde_json::to_vec(&generate(id)).unwrap();
        assert_eq!(a, b, "{id} differs between two generations");
    }
    // Different scenes are different rooms.
    assert_ne!(
        serde_json::to_vec(&generate(SceneId::new(1).unwrap()).footprint).unwrap(),
        serde_json::to_vec(&generate(SceneId::new(2).unwrap()).footprint).unwrap()
    );
}

#[test]
fn rooms_have_ai2thor_like_sizes() {
    for rt in RoomType::ALL {
        let mut sizes = Vec::new();
        for i in 1..=30 {
            let layout = generate(SceneId::of(rt, i));
            let n = largest_connected_region(&layout.free_positions()).len();
            assert!(n >= 15, "{} has only {n} reachable positions", layout.scene);
            sizes.push(n);
        }
        sizes.sort();
        let median = sizes[15];
        let expected = match rt {
            RoomType::Bathroom => 20..=80,
            RoomType::Kitchen | RoomType::Bedroom => 60..=160,
            RoomType::LivingRoom => 90..=220,
        };
        assert!(
            expected.contains(&median),
            "{rt}: median {median} positions, sizes {sizes:?}"
        );
    }
    // Bathrooms are small, living rooms large.
    let median = |rt: RoomType| {
        let mut v: Vec<usize> = (1..=30)
            .map(|i| largest_connected_region(&generate(SceneId::of(rt, i)).free_positions()).len())
            .collect();
        v.sort();
        v[15]
    };
    assert!(median(RoomType::Bathroom) < median(RoomType::Bedroom));
    assert!(median(RoomType::Bedroom) < median(RoomType::LivingRoom));
}

#[test]
fn some_rooms_are_not_rectangles_and_have_obstacles_in_the_middle() {
    let non_rect = SceneId::all()
        .filter(|&id| generate(id).footprint.rects.len() > 1)
        .count();
    assert!(non_rect >= 20, "only {non_rect} non-rectangular rooms");
    // A blocking object away from every wall.
    let with_middle = SceneId::all()
        .filter(|&id| {
            let l = generate(id);
            l.objects.iter().filter(|o| o.blocks).any(|o| {
                let b = o.bounds().floor_rect();
                let (cx, cz) = b.centre();
                l.walls.iter().all(|(w, _)| {
                    let wr = navmem_sim::layout::Rect::new(w.a[0], w.a[1], w.b[0], w.b[1]);
                    wr.distance(cx, cz) > 0.8
                })
            })
        })
        .count();
    assert!(
        with_middle >= 60,
        "only {with_middle} rooms with furniture in the middle"
    );
}

#[test]
fn rotations_are_reversible_in_every_state() {
    for s in scenes() {
        for id in 0..s.graph.len() as u32 {
            let l = s.graph.step(id, Action::RotateLeft);
            assert!(l.success);
            assert_eq!(s.graph.step(l.state, Action::RotateRight).state, id);
            let d = s.graph.step(id, Action::LookDown);
            if d.success {
                assert_eq!(s.graph.step(d.state, Action::LookUp).state, id);
            }
        }
    }
}

#[test]
fn moves_succeed_exactly_where_the_body_fits() {
    for n in [3, 229, 430] {
        let layout = generate(SceneId::new(n).unwrap());
        let scene = NavScene::from_layout(
            &layout,
            &VisibilityConfig {
                resolution: 16,
                ..Default::default()
            },
        );
        let reachable: BTreeSet<_> = scene.graph.positions().iter().copied().collect();
        for id in 0..scene.graph.len() as u32 {
            let k = scene.graph.key(id);
            let ahead = k.apply_unchecked(Action::MoveAhead);
            let (dx, dz) = k.forward_step();
            let fits = |p| reachable.contains(&p) && layout.position_is_free(p);
            let expected = fits(ahead.pos)
                && (dx == 0
                    || dz == 0
                    || (fits(navmem_sim::GridPos::new(k.pos.ix + dx, k.pos.iz))
                        && fits(navmem_sim::GridPos::new(k.pos.ix, k.pos.iz + dz))));
            let st = scene.graph.step(id, Action::MoveAhead);
            assert_eq!(st.success, expected, "{} MoveAhead from {k}", layout.scene);
            assert_eq!(st.state == id, !expected);
        }
    }
}

/// Categories of the objects visible from some state of `scene`.
fn visible_categories(scene: &NavScene) -> Vec<&str> {
    let mut seen = BTreeSet::new();
    for st in 0..scene.graph.len() as u32 {
        seen.extend(scene.visibility.visible(st).iter().copied());
    }
    let mut cats: Vec<&str> = seen
        .into_iter()
        .map(|o| scene.objects[o as usize].category.as_str())
        .collect();
    cats.sort_unstable();
    cats.dedup();
    cats
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    #[test]
    fn bfs_distance_agrees_with_executing_the_path(scene_i in 0usize..8, start_seed in 0u32..100_000, target_i in 0usize..7) {
        let s = &scenes()[scene_i];
        let targets = visible_categories(s);
        prop_assume!(!targets.is_empty());
        let target = targets[target_i % targets.len()];
        let start = start_seed % s.graph.len() as u32;
        let dist = s.distances_to_category(target);
        prop_assume!(dist[start as usize] != u32::MAX);
        let path = s.graph.shortest_path(start, &dist).unwrap();
        prop_assert_eq!(path.len() as u32, dist[start as usize]);
        let mut cur = start;
        for a in path {
            let st = s.graph.step(cur, a);
            prop_assert!(st.success);
            cur = st.state;
        }
        prop_assert!(s.sees_category(cur, target));
        // No shorter path: every state one step closer has a successor one step closer still.
        for (_, t) in s.graph.successors(start) {
            prop_assert!(dist[t as usize] + 1 >= dist[start as usize]);
        }
    }

    #[test]
    fn visibility_agrees_with_the_instance_buffer(scene_i in 0usize..8, state_seed in 0u32..100_000) {
        let n = [3, 27, 204, 229, 310, 326, 402, 430][scene_i];
        let layout = generate(SceneId::new(n).unwrap());
        let s = &scenes()[scene_i];
        let vis = VisibilityConfig::default();
        let id = state_seed % s.graph.len() as u32;
        let key: StateKey = s.graph.key(id);
        let frame = Renderer::new(vis.resolution, vis.resolution)
            .render(&RenderScene::new(&layout), &Camera::at_state(key, vis.fov), Outputs::ALL);
        // Independent computation: Euclidean distance from planar depth and the pixel's ray.
        let f = (vis.resolution as f32 * 0.5) / (vis.fov.to_radians() * 0.5).tan();
        let c = vis.resolution as f32 * 0.5;
        let mut seen = BTreeSet::new();
        for py in 0..frame.height {
            for px in 0..frame.width {
                let i = py * frame.width + px;
                let inst = frame.instance[i];
                if inst == 0 { continue; }
                let rx = (px as f32 + 0.5 - c) / f;
                let ry = (c - py as f32 - 0.5) / f;
                let d = frame.depth[i] * (1.0 + rx * rx + ry * ry).sqrt();
                if d <= vis.max_distance { seen.insert(inst - 1); }
            }
        }
        let mapped: BTreeSet<u32> = s.visibility.visible(id).iter().copied().collect();
        prop_assert_eq!(mapped, seen, "state {}", key);
    }
}

#[test]
fn nothing_is_visible_beyond_the_visibility_distance() {
    let s = &scenes()[2];
    let near = NavScene::from_layout(
        &generate(SceneId::new(204).unwrap()),
        &VisibilityConfig {
            max_distance: 1.0,
            ..Default::default()
        },
    );
    let total = |sc: &NavScene| {
        (0..sc.graph.len() as u32)
            .map(|i| sc.visibility.visible(i).len())
            .sum::<usize>()
    };
    assert!(total(&near) < total(s), "1.0 m should see less than 1.5 m");
    for i in 0..near.graph.len() as u32 {
        for o in near.visibility.visible(i) {
            assert!(s.visibility.visible(i).contains(o));
        }
    }
}

#[test]
fn renders_are_deterministic_and_any_size_works() {
    let layout = generate(SceneId::new(27).unwrap());
    let rs = RenderScene::new(&layout);
    let key = scenes()[1].graph.key(100);
    let cam = Camera::at_state(key, navmem_sim::DEFAULT_FOV);
    let a = Renderer::new(300, 300).render(&rs, &cam, Outputs::ALL);
    let b = Renderer::new(300, 300).render(&rs, &cam, Outputs::ALL);
    assert_eq!(a, b);
    assert_eq!(a.rgb.len(), 300 * 300 * 3);
    let wide = Renderer::new(160, 90).render(&rs, &cam, Outputs::ALL);
    assert_eq!(wide.depth.len(), 160 * 90);
    // A closed room: every pixel hits a surface at a positive depth.
    assert!(a.depth.iter().all(|&d| d > 0.0));
}

#[test]
fn nearby_states_look_alike_and_distant_ones_differ() {
    // Mean absolute pixel difference: a single rotation step changes the view less than
    // going to a far corner of the room.
    let layout = generate(SceneId::new(229).unwrap());
    let rs = RenderScene::new(&layout);
    let s = &scenes()[3];
    let mut r = Renderer::new(64, 64);
    let img = |r: &mut Renderer, k: StateKey| {
        r.render(&rs, &Camera::at_state(k, 100.0), Outputs::RGB).rgb
    };
    let diff = |a: &[u8], b: &[u8]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (*x as i32 - *y as i32).abs() as f64)
            .sum::<f64>()
            / a.len() as f64
    };
    let mut near_sum = 0.0;
    let mut far_sum = 0.0;
    let mut n = 0;
    for id in (0..s.graph.len() as u32).step_by(97) {
        let k = s.graph.key(id);
        let ahead = s.graph.step(id, Action::MoveAhead);
        if !ahead.success {
            continue;
        }
        let far = s
            .graph
            .key((id + s.graph.len() as u32 / 2) % s.graph.len() as u32);
        let base = img(&mut r, k);
        near_sum += diff(&base, &img(&mut r, s.graph.key(ahead.state)));
        far_sum += diff(&base, &img(&mut r, far));
        n += 1;
    }
    assert!(n > 5);
    assert!(
        near_sum < far_sum * 0.8,
        "near {} vs far {}",
        near_sum / n as f64,
        far_sum / n as f64
    );
}
