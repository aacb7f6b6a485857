//! Tests of `similarity`.

use super::*;
use navmem_sim::scene::SceneObject;
use navmem_sim::{GridPos, SceneId, StateGraph, VisibilityMap};

/// A 4 x 4 room whose features encode position and heading (plus noise), with one
/// object seen from the x = 3 column looking east.
struct Toy {
    scene: NavScene,
    noise: Vec<f32>,
}

const D: usize = 24;

impl Toy {
    fn new(seed: u64) -> Self {
        let cells: Vec<GridPos> = (0..4)
            .flat_map(|x| (0..4).map(move |z| GridPos::new(x, z)))
            .collect();
        let graph = StateGraph::from_positions(&cells);
        let per_state = graph
            .keys()
            .iter()
            .map(|k| {
                if k.pos.ix == 3 && k.rotation == 90 {
                    vec![0]
                } else {
                    vec![]
                }
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = (0..graph.len() * D)
            .map(|_| rng.random::<f32>() * 0.2)
            .collect();
        Toy {
            scene: NavScene {
                id: SceneId::new(1).unwrap(),
                name: "toy".into(),
                graph,
                objects: vec![SceneObject {
                    object_id: "Fridge|+01.00|+00.00|+00.00".into(),
                    category: "Fridge".into(),
                }],
                visibility: VisibilityMap::from_per_state(per_state),
            },
            noise,
        }
    }
}

impl FeatureSource for Toy {
    fn dim(&self) -> usize {
        D
    }
    fn num_scenes(&self) -> usize {
        1
    }
    fn scene(&self, _: usize) -> &NavScene {
        &self.scene
    }
    fn features(&self, _: usize, s: StateId, out: &mut Vec<f32>) {
        let k = self.scene.graph.key(s);
        let mut f = vec![0.0; D];
        f[k.pos.ix as usize] = 1.0;
        f[4 + k.pos.iz as usize] = 1.0;
        f[8 + (k.rotation / 45) as usize] = 1.0;
        f[16 + (k.horizon as usize / 30) % 8] = 1.0;
        for (v, n) in f.iter_mut().zip(&self.noise[s as usize * D..]) {
            *v += n;
        }
        out.extend(f);
    }
}

fn cfg() -> SimilarityConfig {
    SimilarityConfig {
        steps: 400,
        batch: 64,
        lr: 3e-3,
        walks_per_scene: 8,
        walk_len: 60,
        val_pairs: 2000,
        progress: false,
        ..Default::default()
    }
}

#[test]
fn place_net_learns_nearby_states_and_round_trips() {
    let (train, val) = (Toy::new(1), Toy::new(2));
    let path = std::env::temp_dir().join(format!("navmem-sf-{}.safetensors", std::process::id()));
    let r = train_place(&train, &val, &cfg(), &path).unwrap();
    assert!(r.auc > 0.8, "{r:?}");
    assert!(r.auc_true_distance > 0.8, "{r:?}");
    let dev = crate::cpu_device();
    let net = PlaceNet::load(&path, &dev).unwrap();
    let mut f = Vec::new();
    val.features(0, 0, &mut f);
    val.features(0, 1, &mut f);
    let e = net.embed_all(&f, &dev);
    let s = net.score_one_to_many(&e[..PLACE_EMBED], &e, &dev);
    assert_eq!(s.len(), 2);
    assert!(s.iter().all(|v| (0.0..=1.0).contains(v)));
    // The wrong kind of file is refused with its name.
    let err = ObjectNet::load(&path, &dev).unwrap_err().to_string();
    assert!(err.contains("navmem-sf-"), "{err}");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn object_net_learns_visibility() {
    let (train, val) = (Toy::new(3), Toy::new(4));
    let words: BTreeMap<String, Vec<f32>> = navmem_task::targets(navmem_sim::RoomType::Kitchen)
        .iter()
        .map(|t| (t.to_string(), vec![1.0, 0.5, -0.5]))
        .collect();
    let path = std::env::temp_dir().join(format!("navmem-so-{}.safetensors", std::process::id()));
    let r = train_object(&train, &val, &words, &cfg(), &path).unwrap();
    assert!(r.auc > 0.9, "{r:?}");
    assert_eq!(r.top1_sees_target, 1.0, "{r:?}");
    let dev = crate::cpu_device();
    assert_eq!(ObjectNet::load(&path, &dev).unwrap().width(), OBJECT_HIDDEN);
    // A wider net trains and loads at its own width, scoring as it did in training.
    let wide = SimilarityConfig {
        object_width: 16,
        ..cfg()
    };
    let r = train_object(&train, &val, &words, &wide, &path).unwrap();
    assert!(r.auc > 0.9, "{r:?}");
    let net = ObjectNet::load(&path, &dev).unwrap();
    assert_eq!(net.width(), 16);
    let mut f = Vec::new();
    val.features(0, 0, &mut f);
    let p = net.score_states(&f, val.dim(), &[1.0, 0.5, -0.5], &dev);
    assert!(p.len() == 1 && (0.0..=1.0).contains(&p[0]), "{p:?}");
    let _ = std::fs::remove_file(&path);
}
