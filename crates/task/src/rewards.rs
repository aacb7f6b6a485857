//! Rewards of the two tasks on top of the simulator: target navigation (SAVN) and
//! object-discovery exploration (the paper's Eq. 1).

use navmem_sim::Action;
use navmem_sim::NavScene;
use navmem_sim::StateId;
use serde::{Deserialize, Serialize};

/// Reward of the navigation task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavigationReward {
    /// Given for a Done while an instance of the target is visible.
    pub success: f32,
    /// Given for every other action, including an unsuccessful Done.
    pub step: f32,
}

impl Default for NavigationReward {
    fn default() -> Self {
        NavigationReward {
            success: 5.0,
            step: -0.01,
        }
    }
}

/// What one navigation action earned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavigationOutcome {
    /// The reward of the action (`success` for a successful Done, else `step`).
    pub reward: f32,
    /// Any Done ends the episode.
    pub done: bool,
    /// Whether the episode succeeded: a Done with an instance of the target visible.
    pub success: bool,
}

impl NavigationReward {
    /// The reward of taking `action` in state `s` (before the action's move is applied).
    pub fn evaluate(
        &self,
        scene: &NavScene,
        s: StateId,
        action: Action,
        target: &str,
    ) -> NavigationOutcome {
        if action == Action::Done {
            let success = scene.sees_category(s, target);
            NavigationOutcome {
                reward: if success { self.success } else { self.step },
                done: true,
                success,
            }
        } else {
            NavigationOutcome {
                reward: self.step,
                done: false,
                success: false,
            }
        }
    }
}

/// Step limits of navigation episodes (SAVN: 30 in training, 100 at evaluation, 200 in
/// living rooms at evaluation).
pub const TRAIN_STEP_LIMIT: usize = 30;

/// The exploration reward of one run (Eq. 1): `bonus / N_obj` for each object seen for the
/// first time in this run, `step` when a step reveals nothing new. N_obj is the number of
/// objects in the room.
///
/// Optionally ([`ExplorationReward::with_position_bonus`]) also `B / N_pos` for each grid
/// position entered for the first time: the paper's stated aim of exploration is to "visit
/// as many new parts of the environment as quickly as possible", and a memory graph only
/// helps a navigation start it covers. Without it (B = 0) the reward is exactly Eq. 1.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExplorationReward {
    seen: Vec<bool>,
    per_object: f32,
    step: f32,
    found: usize,
    /// Visited flag per position index of the scene's graph (empty: no position bonus).
    visited: Vec<bool>,
    per_position: f32,
}

impl ExplorationReward {
    /// Reward shared out over the room's objects: each first sight earns BONUS / N_obj.
    pub const BONUS: f32 = 10.0;
    /// Reward of a step that reveals no new object.
    pub const STEP: f32 = -0.01;

    /// The reward of a new run in `scene`: no object seen yet, no position bonus.
    pub fn new(scene: &NavScene) -> Self {
        let n = scene.objects.len().max(1);
        ExplorationReward {
            seen: vec![false; scene.objects.len()],
            per_object: Self::BONUS / n as f32,
            step: Self::STEP,
            found: 0,
            visited: Vec::new(),
            per_position: 0.0,
        }
    }

    /// Add `total / N_pos` for each position entered for the first time (`total` = 0
    /// keeps Eq. 1). Call before the first [`observe`](Self::observe).
    pub fn with_position_bonus(mut self, scene: &NavScene, total: f32) -> Self {
        let n = scene.graph.positions().len();
        if total != 0.0 && n > 0 {
            self.visited = vec![false; n];
            self.per_position = total / n as f32;
        }
        self
    }

    /// Whether this reward's bookkeeping is sized for `scene` (a saved state read back).
    pub fn fits(&self, scene: &NavScene) -> bool {
        self.seen.len() == scene.objects.len()
            && (self.visited.is_empty() || self.visited.len() == scene.graph.positions().len())
    }

    /// Reward for arriving in state `s`; several new objects in one step each count.
    pub fn observe(&mut self, scene: &NavScene, s: StateId) -> f32 {
        let mut new = 0;
        for &o in scene.visibility.visible(s) {
            if !std::mem::replace(&mut self.seen[o as usize], true) {
                new += 1;
            }
        }
        self.found += new;
        let mut r = new as f32 * self.per_object;
        if !self.visited.is_empty() {
            let pos = scene.graph.key(s).pos;
            let i = scene
                .graph
                .positions()
                .binary_search(&pos)
                .expect("a state's position is one of its graph's positions");
            if !std::mem::replace(&mut self.visited[i], true) {
                r += self.per_position;
            }
        }
        if r > 0.0 {
            r
        } else {
            self.step
        }
    }

    /// Objects seen so far in this run.
    pub fn found(&self) -> usize {
        self.found
    }

    /// Fraction of the room's objects seen so far.
    pub fn fraction_found(&self) -> f32 {
        if self.seen.is_empty() {
            0.0
        } else {
            self.found as f32 / self.seen.len() as f32
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navmem_sim::scene::{SceneObject, VisibilityMap};
    use navmem_sim::{GridPos, SceneId, StateGraph};

    /// Four states in a line; state 1 sees objects 0 and 1, state 2 sees object 1, state 3 sees 2.
    fn scene() -> NavScene {
        let graph = StateGraph::from_positions(&[GridPos::new(0, 0)]);
        let n = graph.len();
        let mut per_state = vec![vec![]; n];
        per_state[1] = vec![0, 1];
        per_state[2] = vec![1];
        per_state[3] = vec![2];
        NavScene {
            id: SceneId::new(401).unwrap(),
            name: "t".into(),
            graph,
            objects: ["Sink", "SoapBottle", "Toilet", "Mirror"]
                .iter()
                .map(|c| SceneObject {
                    object_id: format!("{c}|+00.00|+00.00|+00.00"),
                    category: c.to_string(),
                })
                .collect(),
            visibility: VisibilityMap::from_per_state(per_state),
        }
    }

    #[test]
    fn exploration_reward_counts_each_object_once_over_the_rooms_object_count() {
        let s = scene();
        let mut r = ExplorationReward::new(&s);
        let per = 10.0 / 4.0; // N_obj = 4 objects in the room
        assert_eq!(r.observe(&s, 0), -0.01);
        assert!((r.observe(&s, 1) - 2.0 * per).abs() < 1e-6); // two new objects at once
        assert_eq!(r.observe(&s, 2), -0.01); // object 1 again: nothing new
        assert_eq!(r.observe(&s, 1), -0.01);
        assert!((r.observe(&s, 3) - per).abs() < 1e-6);
        assert_eq!(r.found(), 3);
        assert!((r.fraction_found() - 0.75).abs() < 1e-6);
    }

    #[test]
    fn the_position_bonus_pays_each_new_position_once_and_keeps_eq1_without_it() {
        let graph = StateGraph::from_positions(&[GridPos::new(0, 0), GridPos::new(0, 1)]);
        let n = graph.len();
        let s = NavScene {
            graph,
            visibility: VisibilityMap::from_per_state(vec![vec![]; n]),
            ..scene()
        };
        let other = |p: GridPos| {
            (0..n as StateId)
                .find(|&x| s.graph.key(x).pos == p)
                .unwrap()
        };
        let (a, b) = (other(GridPos::new(0, 0)), other(GridPos::new(0, 1)));
        let mut r = ExplorationReward::new(&s).with_position_bonus(&s, 4.0);
        assert!((r.observe(&s, a) - 2.0).abs() < 1e-6); // 4.0 / 2 positions
        assert_eq!(r.observe(&s, a), -0.01); // same position again
        assert!((r.observe(&s, b) - 2.0).abs() < 1e-6);
        assert_eq!(r.observe(&s, b), -0.01);
        let mut plain = ExplorationReward::new(&s).with_position_bonus(&s, 0.0);
        assert_eq!(plain.observe(&s, a), -0.01);
        assert_eq!(plain.observe(&s, b), -0.01);
    }

    #[test]
    fn navigation_reward_pays_only_a_done_that_sees_the_target() {
        let s = scene();
        let r = NavigationReward::default();
        let ok = r.evaluate(&s, 1, Action::Done, "Sink");
        assert_eq!((ok.reward, ok.done, ok.success), (5.0, true, true));
        let bad = r.evaluate(&s, 2, Action::Done, "Sink");
        assert_eq!((bad.reward, bad.done, bad.success), (-0.01, true, false));
        let step = r.evaluate(&s, 1, Action::MoveAhead, "Sink");
        assert_eq!((step.reward, step.done), (-0.01, false));
    }
}
