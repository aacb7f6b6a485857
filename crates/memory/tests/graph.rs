//! Graph building, shortcut rules, routes against brute force, relocalisation.

use navmem_memory::{
    hints, top_k, CosineSimilarity, EdgeKind, MemoryGraph, ShortcutRule, Similarity,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};

/// Similarity from an explicit table: node embeddings are [id], score = table[a][b].
struct Table(Vec<Vec<f32>>);
impl Similarity for Table {
    fn score(&self, a: &[f32], b: &[f32]) -> f32 {
        self.0[a[0] as usize][b[0] as usize]
    }
}

fn ids(n: usize) -> Vec<Vec<f32>> {
    (0..n).map(|i| vec![i as f32]).collect()
}

#[test]
fn consecutive_states_are_joined_and_shortcuts_respect_gap_threshold_and_degree() {
    let n = 10;
    let mut t = vec![vec![0.0; n]; n];
    let mut set = |a: usize, b: usize, s: f32| {
        t[a][b] = s;
        t[b][a] = s;
    };
    set(0, 9, 0.99); // far apart, strong: kept
    set(2, 4, 0.99); // only 2 apart: below min_gap
    set(1, 8, 0.5); // below threshold
    set(0, 6, 0.95); // second shortcut of node 0: dropped by per_node = 1
    set(3, 9, 0.97); // node 9 already has its one shortcut
    let rule = ShortcutRule {
        threshold: 0.9,
        min_gap: 3,
        per_node: Some(1),
        ..Default::default()
    };
    let g = MemoryGraph::build(ids(n), &Table(t.clone()), &rule);
    let edges = g.edges();
    assert_eq!(
        edges.iter().filter(|e| e.2 == EdgeKind::Temporal).count(),
        n - 1
    );
    let shortcuts: Vec<(usize, usize)> = edges
        .iter()
        .filter(|e| e.2 == EdgeKind::Shortcut)
        .map(|e| (e.0, e.1))
        .collect();
    assert_eq!(shortcuts, vec![(0, 9)]);
    // Without the degree limit the other strong far pairs come in too.
    let g = MemoryGraph::build(
        ids(n),
        &Table(t),
        &ShortcutRule {
            per_node: None,
            ..rule
        },
    );
    assert_eq!(g.shortcut_count(), 3);
}

#[test]
fn relocalisation_on_a_hand_built_graph_ranks_the_nearest_views_first() {
    let emb = vec![
        vec![1.0, 0.0, 0.0],
        vec![0.9, 0.1, 0.0],
        vec![0.0, 1.0, 0.0],
        vec![0.0, 0.9, 0.3],
        vec![0.0, 0.0, 1.0],
    ];
    let g = MemoryGraph::build(emb, &CosineSimilarity, &ShortcutRule::default());
    let top = g.relocalize(&CosineSimilarity, &[0.0, 1.0, 0.12], 3);
    let nodes: Vec<usize> = top.iter().map(|t| t.0).collect();
    assert_eq!(nodes, vec![2, 3, 4]);
    assert!(top[0].1 >= top[1].1 && top[1].1 >= top[2].1);
    // Hints: the next node towards target 0 from each candidate.
    let routes = g.routes_to(0);
    let h = hints(&g, &routes, &CosineSimilarity, &[0.0, 1.0, 0.12], 3);
    assert_eq!(h.iter().map(|x| x.next).collect::<Vec<_>>(), vec![1, 2, 3]);
    // The target's own hint is itself.
    assert_eq!(routes.next_hop(0), 0);
    assert_eq!(MemoryGraph::best_node(&[0.1, 0.7, 0.7, 0.2]), Some(1));
}

#[test]
fn top_k_is_sorted_and_stable() {
    assert_eq!(
        top_k(&[0.3, 0.9, 0.9, 0.1], 3),
        vec![(1, 0.9), (2, 0.9), (0, 0.3)]
    );
    assert_eq!(top_k(&[0.5], 3), vec![(0, 0.5)]);
}

/// Brute force: Floyd-Warshall over the edge list.
fn all_pairs(n: usize, edges: &[(usize, usize, EdgeKind)], rule: &ShortcutRule) -> Vec<Vec<f32>> {
    let mut d = vec![vec![f32::INFINITY; n]; n];
    for (i, row) in d.iter_mut().enumerate() {
        row[i] = 0.0;
    }
    for &(a, b, k) in edges {
        let w = if k == EdgeKind::Temporal {
            rule.temporal_weight
        } else {
            rule.shortcut_weight
        };
        d[a][b] = d[a][b].min(w);
        d[b][a] = d[b][a].min(w);
    }
    for k in 0..n {
        for i in 0..n {
            for j in 0..n {
                let v = d[i][k] + d[k][j];
                if v < d[i][j] {
                    d[i][j] = v;
                }
            }
        }
    }
    d
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 120, .. ProptestConfig::default() })]

    #[test]
    fn reverse_dijkstra_next_hops_agree_with_brute_force(seed in 0u64..10_000, n in 2usize..40, sw in 0.5f32..3.0) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let emb: Vec<Vec<f32>> = (0..n).map(|_| (0..4).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
        let rule = ShortcutRule { threshold: 0.8, min_gap: 2, per_node: Some(2), temporal_weight: 1.0, shortcut_weight: sw };
        let g = MemoryGraph::build(emb, &CosineSimilarity, &rule);
        let target = rng.random_range(0..n);
        let routes = g.routes_to(target);
        let d = all_pairs(n, &g.edges(), &rule);
        for c in 0..n {
            prop_assert!((routes.distance(c) - d[c][target]).abs() < 1e-4);
            let nx = routes.next_hop(c);
            if c == target {
                prop_assert_eq!(nx, c);
            } else {
                // The next hop is a neighbour on a shortest route.
                let w = g.edges().iter().filter(|e| (e.0 == c && e.1 == nx) || (e.1 == c && e.0 == nx))
                    .map(|e| if e.2 == EdgeKind::Temporal { rule.temporal_weight } else { rule.shortcut_weight })
                    .fold(f32::INFINITY, f32::min);
                prop_assert!(w.is_finite(), "next hop {} of {} is not a neighbour", nx, c);
                prop_assert!((w + d[nx][target] - d[c][target]).abs() < 1e-4);
            }
        }
    }
}

/// Counts the pairs it is asked to score.
struct Counting(std::sync::atomic::AtomicUsize);
impl Similarity for Counting {
    fn score(&self, _: &[f32], _: &[f32]) -> f32 {
        self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        1.0
    }
}

#[test]
fn the_path_alone_has_the_temporal_edges_and_scores_no_pair() {
    let n = 12;
    let g = MemoryGraph::path(ids(n), 2.0);
    let mut want: Vec<(usize, usize, EdgeKind)> =
        (1..n).map(|i| (i - 1, i, EdgeKind::Temporal)).collect();
    let mut got = g.edges();
    got.sort_by_key(|e| (e.0, e.1));
    want.sort_by_key(|e| (e.0, e.1));
    assert_eq!(got, want);
    assert_eq!(g.shortcut_count(), 0);
    assert_eq!(g.embeddings(), ids(n).as_slice());
    // Routes follow the walk with the temporal weight.
    let r = g.routes_to(n - 1);
    assert_eq!(r.next_hop(0), 1);
    assert!((r.distance(0) - 2.0 * (n - 1) as f32).abs() < 1e-6);
    // build() adds to the same path: every pair far enough apart is scored once.
    let sim = Counting(std::sync::atomic::AtomicUsize::new(0));
    let rule = ShortcutRule {
        threshold: 2.0,
        ..Default::default()
    };
    let built = MemoryGraph::build(ids(n), &sim, &rule);
    let gap = rule.min_gap;
    let scored = sim.0.load(std::sync::atomic::Ordering::Relaxed);
    assert_eq!(scored, (n - gap) * (n - gap + 1) / 2);
    assert_eq!(built.edges().len(), n - 1);
}
