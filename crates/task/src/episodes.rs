//! Fixed evaluation episodes: start state, target category and optimal length L.
//!
//! Every method is judged on the same episodes, so the val and test sets are generated
//! once (seeded) and shipped as JSON files under `episodes/` in the repository; a test
//! checks that the shipped files still match the generator and the simulator.

use std::path::Path;

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{Split, SplitScheme};
use navmem_sim::NavScene;
use navmem_sim::{RoomType, StateKey};

/// Episodes per room type in a shipped split (1,000 per split in all).
pub const EPISODES_PER_ROOM_TYPE: usize = 250;
/// Seed of the shipped episode sets.
pub const EPISODE_SEED: u64 = 2026;

/// One navigation episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Episode {
    /// The episode's index in its set (0-based).
    pub id: usize,
    /// The scene's name ("FloorPlan26").
    pub scene: String,
    /// The scene's room type.
    pub room_type: RoomType,
    /// The state the agent starts in.
    pub start: StateKey,
    /// The target category, one of the room type's targets.
    pub target: String,
    /// Shortest number of actions to see the target, Done included.
    pub optimal_length: u32,
}

impl Episode {
    /// Whether this episode can be played in `scene` (the one it names) as written: the
    /// room type is the scene's, the start is a state of it, the target is one of the room
    /// type's target categories and visible from the start, and the optimal length is the
    /// shortest path's (Done included). The error names the wrong value.
    pub fn check(&self, scene: &NavScene) -> Result<(), String> {
        let rt = scene.room_type();
        if self.room_type != rt {
            return Err(format!(
                "says room type {:?} but {} is a {:?}",
                self.room_type, self.scene, rt
            ));
        }
        let Some(start) = scene.state_id(&self.start) else {
            return Err(format!(
                "start {} is not a state of {}",
                self.start, self.scene
            ));
        };
        if !crate::targets(rt).contains(&self.target.as_str()) {
            return Err(format!(
                "target {:?} is not a target of {:?} rooms (targets: {})",
                self.target,
                rt,
                crate::targets(rt).join(", ")
            ));
        }
        let d = scene.distances_to_category(&self.target)[start as usize];
        if d == u32::MAX {
            return Err(format!(
                "target {} cannot be seen from the start {} in {}",
                self.target, self.start, self.scene
            ));
        }
        if self.optimal_length != d + 1 {
            return Err(format!(
                "optimal_length {} but the shortest path to see the {} takes {} actions (Done included)",
                self.optimal_length,
                self.target,
                d + 1
            ));
        }
        Ok(())
    }
}

/// A whole episode set with the parameters that made it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSet {
    /// The split whose scenes the episodes are in.
    pub split: Split,
    /// How scenes were divided into splits.
    pub scheme: SplitScheme,
    /// Seed the episodes were drawn with.
    pub seed: u64,
    /// Visibility distance in metres the scenes were built with.
    pub visibility_distance: f32,
    /// The episodes, in id order.
    pub episodes: Vec<Episode>,
}

/// Why an episode file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The file could not be read.
    #[error("cannot read episode file {path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error (in the message, so not also the error's source).
        cause: std::io::Error,
    },
    /// The file is not the JSON of an episode set.
    #[error("episode file {path} is not a valid episode set: {cause}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's error (in the message).
        cause: serde_json::Error,
    },
}

impl EpisodeSet {
    /// Read an episode set from its JSON file.
    pub fn load(path: &Path) -> Result<Self, EpisodeError> {
        let text = std::fs::read_to_string(path).map_err(|cause| EpisodeError::Io {
            path: path.display().to_string(),
            cause,
        })?;
        serde_json::from_str(&text).map_err(|cause| EpisodeError::Parse {
            path: path.display().to_string(),
            cause,
        })
    }

    /// Pretty JSON, one episode per line, so diffs of regenerated sets stay readable.
    pub fn to_json(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "{{\"split\":{},\"scheme\":{},\"seed\":{},\"visibility_distance\":{},\"episodes\":[\n",
            serde_json::to_string(&self.split).expect("serialisable"),
            serde_json::to_string(&self.scheme).expect("serialisable"),
            self.seed,
            self.visibility_distance
        ));
        for (i, e) in self.episodes.iter().enumerate() {
            s.push_str(&serde_json::to_string(e).expect("serialisable"));
            s.push_str(if i + 1 < self.episodes.len() {
                ",\n"
            } else {
                "\n"
            });
        }
        s.push_str("]}\n");
        s
    }
}

/// Generate `per_room_type` episodes for each room type over the given scenes (those of
/// one split). Scenes of a type share the type's episodes evenly. Starts are random
/// reachable states at horizon 0 from which the target is reachable but not yet visible
/// (L >= 2), targets are the type's categories visible somewhere in the scene.
pub fn generate_episodes(scenes: &[&NavScene], per_room_type: usize, seed: u64) -> Vec<Episode> {
    let mut out = Vec::new();
    for rt in RoomType::ALL {
        let mut of_type: Vec<&&NavScene> = scenes.iter().filter(|s| s.room_type() == rt).collect();
        of_type.sort_by_key(|s| s.id);
        if of_type.is_empty() {
            continue;
        }
        for (k, scene) in of_type.iter().enumerate() {
            // Spread the remainder over the first scenes.
            let n = per_room_type / of_type.len() + usize::from(k < per_room_type % of_type.len());
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (scene.id.seed_key() << 20));
            let Some(draw) = EpisodeDraw::new(scene) else {
                continue;
            };
            let mut made = 0;
            let mut attempts = 0;
            while made < n && attempts < 100_000 {
                attempts += 1;
                if let Some(e) = draw.attempt(scene, &mut rng) {
                    out.push(e);
                    made += 1;
                }
            }
        }
    }
    for (i, e) in out.iter_mut().enumerate() {
        e.id = i;
    }
    out
}

/// The episodes one scene can give, by the rules of the shipped sets: a target of the
/// room type visible from some state, a start at horizon 0 from which it can be reached
/// but is not yet visible (L >= 2). It holds each target's distances (one search per
/// target), so keep it to draw many episodes of the same scene.
pub struct EpisodeDraw {
    dists: Vec<(&'static str, Vec<u32>)>,
    starts: Vec<u32>,
}

impl EpisodeDraw {
    /// The draw of `scene`; `None` when none of its room type's targets can be seen.
    pub fn new(scene: &NavScene) -> Option<Self> {
        let targets = crate::reachable_targets(scene);
        if targets.is_empty() {
            return None;
        }
        let dists = targets
            .iter()
            .map(|t| (*t, scene.distances_to_category(t)))
            .collect();
        let starts: Vec<u32> = (0..scene.graph.len() as u32)
            .filter(|&s| scene.graph.key(s).horizon == 0)
            .collect();
        (!starts.is_empty()).then_some(EpisodeDraw { dists, starts })
    }

    /// One try in `scene` (the one the draw was made of): a random target and start,
    /// `None` when the target is already visible or cannot be reached from it. The
    /// episode's id is 0.
    pub fn attempt(&self, scene: &NavScene, rng: &mut impl Rng) -> Option<Episode> {
        let (target, dist) = &self.dists[rng.random_range(0..self.dists.len())];
        let s = *self.starts.choose(rng).expect("starts are not empty");
        let d = dist[s as usize];
        if d == 0 || d == u32::MAX {
            return None;
        }
        Some(Episode {
            id: 0,
            scene: scene.name.clone(),
            room_type: scene.room_type(),
            start: scene.graph.key(s),
            target: target.to_string(),
            optimal_length: d + 1,
        })
    }

    /// The first successful try of up to 10,000 (`None` only in a room where almost no
    /// start can reach a target).
    pub fn draw(&self, scene: &NavScene, rng: &mut impl Rng) -> Option<Episode> {
        (0..10_000).find_map(|_| self.attempt(scene, rng))
    }
}
