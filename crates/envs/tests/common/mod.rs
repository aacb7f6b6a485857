//! The corridor world the trainer tests share.

use navmem_data::embeddings::TargetEmbeddings;
use navmem_data::features::SceneFeatures;
use navmem_envs::EnvScene;
use navmem_sim::{GridPos, NavScene, SceneId, SceneObject, StateGraph, VisibilityMap};
use rand::{Rng, SeedableRng};

/// A 1 x 6 corridor along +x; the Fridge at the +x end is visible only from the last
/// position looking along the corridor (heading 90). Random features of `shape` per state
/// (seeded, so every test sees the same corridor).
pub fn corridor(shape: [usize; 3]) -> EnvScene {
    let positions: Vec<GridPos> = (0..6).map(|i| GridPos::new(i, 0)).collect();
    let graph = StateGraph::from_positions(&positions);
    let per_state: Vec<Vec<u32>> = graph
        .keys()
        .iter()
        .map(|k| {
            if k.pos.ix == 5 && k.rotation == 90 {
                vec![0]
            } else {
                vec![]
            }
        })
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let per: usize = shape.iter().product();
    let values: Vec<f32> = (0..graph.len() * per)
        .map(|_| rng.random::<f32>())
        .collect();
    let feats =
        SceneFeatures::from_f32("random", "corridor", &shape, graph.keys(), &values).unwrap();
    let scene = NavScene {
        id: SceneId::new(1).unwrap(),
        name: "corridor".into(),
        graph,
        objects: vec![SceneObject {
            object_id: "Fridge|+01.25|+00.00|+00.00".into(),
            category: "Fridge".into(),
        }],
        visibility: VisibilityMap::from_per_state(per_state),
    };
    EnvScene::with_targets(scene, feats, &["Fridge"]).unwrap()
}

/// The corridor's one target word.
pub fn embeddings() -> TargetEmbeddings {
    TargetEmbeddings::from_table([("Fridge".to_string(), vec![1.0, -1.0, 0.5])].into())
}
