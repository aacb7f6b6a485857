//! Rewards of the two tasks on top of the simulator: target navigation (SAVN) and
//! object-discovery exploration (the paper's Eq. 1).

use crate::scene::NavScene;
use crate::state::StateId;
use crate::types::Action;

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
    pub reward: f32,
    /// Any Done ends the episode.
    pub done: bool,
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
#[derive(Debug, Clone)]
pub struct ExplorationReward {
    seen: Vec<bool>,
    per_object: f32,
    step: f32,
    found: usize,
}

impl ExplorationReward {
    pub const BONUS: f32 = 10.0;
    pub const STEP: f32 = -0.01;

    pub fn new(scene: &NavScene) -> Self {
        let n = scene.objects.len().max(1);
        ExplorationReward {
            seen: vec![false; scene.objects.len()],
            per_object: Self::BONUS / n as f32,
            step: Self::STEP,
            found: 0,
        }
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
        if new > 0 {
            new as f32 * self.per_object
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
    use crate::scene::{SceneObject, VisibilityMap};
    use crate::{GridPos, SceneId, StateGraph};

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
