//! The exploration stage: an agent walks a new room for a fixed budget of steps (200 in
//! the paper) to see as many objects as it can. Exploration has no target and no Done:
//! explorers choose among the five moving actions only, and a Done from a policy that has
//! one is treated as a no-op step (it still costs a step of the budget).

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use navmem_sim::task::ExplorationReward;
use navmem_sim::{Action, NavScene, StateId};

/// Default exploration budget (paper Sec. 3.1).
pub const EXPLORATION_STEPS: usize = 200;

pub trait Explorer {
    fn name(&self) -> &str;
    fn begin(&mut self, scene: &NavScene, start: StateId, seed: u64);
    fn act(
        &mut self,
        scene: &NavScene,
        state: StateId,
        step: usize,
        last_action_success: bool,
    ) -> Action;
}

/// What one exploration run did.
#[derive(Debug, Clone, PartialEq)]
pub struct ExplorationRecord {
    /// Visited states, the start first, one per step after it (the memory graph's nodes).
    pub states: Vec<StateId>,
    pub actions: Vec<Action>,
    /// Distinct objects seen (with the scene's visibility map).
    pub objects_found: usize,
    pub objects_total: usize,
    pub positions_visited: usize,
    pub total_reward: f32,
}

impl ExplorationRecord {
    pub fn fraction_found(&self) -> f64 {
        if self.objects_total == 0 {
            0.0
        } else {
            self.objects_found as f64 / self.objects_total as f64
        }
    }
}

/// Run an explorer for `steps` steps with the exploration reward of Eq. 1.
pub fn run_exploration(
    explorer: &mut dyn Explorer,
    scene: &NavScene,
    start: StateId,
    steps: usize,
    seed: u64,
) -> ExplorationRecord {
    explorer.begin(scene, start, seed);
    let mut reward = ExplorationReward::new(scene);
    let mut total = reward.observe(scene, start).max(0.0);
    let mut s = start;
    let mut states = vec![s];
    let mut actions = Vec::with_capacity(steps);
    let mut ok = true;
    for step in 0..steps {
        let a = explorer.act(scene, s, step, ok);
        let st = scene.graph.step(s, a);
        s = st.state;
        ok = st.success && a != Action::Done;
        total += reward.observe(scene, s);
        states.push(s);
        actions.push(a);
    }
    let mut positions: Vec<_> = states.iter().map(|&x| scene.graph.key(x).pos).collect();
    positions.sort();
    positions.dedup();
    ExplorationRecord {
        states,
        actions,
        objects_found: reward.found(),
        objects_total: scene.objects.len(),
        positions_visited: positions.len(),
        total_reward: total,
    }
}

/// Uniformly random moving actions.
#[derive(Debug, Clone)]
pub struct RandomExplorer {
    rng: ChaCha8Rng,
}

impl Default for RandomExplorer {
    fn default() -> Self {
        RandomExplorer {
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Explorer for RandomExplorer {
    fn name(&self) -> &str {
        "random"
    }
    fn begin(&mut self, _scene: &NavScene, _start: StateId, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }
    fn act(&mut self, _scene: &NavScene, _s: StateId, _step: usize, _ok: bool) -> Action {
        Action::MOVES[self.rng.random_range(0..Action::MOVES.len())]
    }
}

/// A classical frontier explorer with the true map (privileged: an upper reference, not
/// a fair competitor). It keeps the set of objects already seen and walks a shortest
/// path to the nearest state that would show an unseen object; when none is left it
/// heads for the nearest unvisited position.
#[derive(Debug, Clone, Default)]
pub struct FrontierExplorer {
    seen: Vec<bool>,
    visited_pos: std::collections::HashSet<navmem_sim::GridPos>,
    plan: VecDeque<Action>,
}

impl FrontierExplorer {
    fn observe(&mut self, scene: &NavScene, s: StateId) {
        for &o in scene.visibility.visible(s) {
            self.seen[o as usize] = true;
        }
        self.visited_pos.insert(scene.graph.key(s).pos);
    }

    /// BFS from `s` to the nearest state satisfying `goal`; the actions to get there.
    fn plan_to(
        scene: &NavScene,
        s: StateId,
        goal: impl Fn(StateId) -> bool,
    ) -> Option<VecDeque<Action>> {
        let n = scene.graph.len();
        let mut prev: Vec<Option<(StateId, Action)>> = vec![None; n];
        let mut seen = vec![false; n];
        let mut q = VecDeque::from([s]);
        seen[s as usize] = true;
        while let Some(u) = q.pop_front() {
            if u != s && goal(u) {
                let mut path = VecDeque::new();
                let mut cur = u;
                while let Some((p, a)) = prev[cur as usize] {
                    path.push_front(a);
                    cur = p;
                }
                return Some(path);
            }
            for (a, v) in scene.graph.successors(u) {
                if !seen[v as usize] {
                    seen[v as usize] = true;
                    prev[v as usize] = Some((u, a));
                    q.push_back(v);
                }
            }
        }
        None
    }
}

impl Explorer for FrontierExplorer {
    fn name(&self) -> &str {
        "frontier"
    }
    fn begin(&mut self, scene: &NavScene, start: StateId, _seed: u64) {
        self.seen = vec![false; scene.objects.len()];
        self.visited_pos.clear();
        self.plan.clear();
        self.observe(scene, start);
    }
    fn act(&mut self, scene: &NavScene, s: StateId, _step: usize, _ok: bool) -> Action {
        self.observe(scene, s);
        if self.plan.is_empty() {
            let seen = &self.seen;
            let reveals = |u: StateId| {
                scene
                    .visibility
                    .visible(u)
                    .iter()
                    .any(|&o| !seen[o as usize])
            };
            self.plan = Self::plan_to(scene, s, reveals)
                .or_else(|| {
                    Self::plan_to(scene, s, |u| {
                        !self.visited_pos.contains(&scene.graph.key(u).pos)
                    })
                })
                .unwrap_or_else(|| VecDeque::from([Action::RotateRight]));
        }
        self.plan.pop_front().unwrap_or(Action::RotateRight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navmem_sim::{generate, SceneId, VisibilityConfig};

    fn scene() -> NavScene {
        NavScene::from_layout(
            &generate(SceneId::new(327).unwrap()),
            &VisibilityConfig::default(),
        )
    }

    #[test]
    fn a_run_respects_the_step_budget_and_counts_objects_once() {
        let s = scene();
        let rec = run_exploration(&mut RandomExplorer::default(), &s, 0, 50, 3);
        assert_eq!(rec.actions.len(), 50);
        assert_eq!(rec.states.len(), 51);
        let mut seen: Vec<u32> = rec
            .states
            .iter()
            .flat_map(|&x| s.visibility.visible(x).to_vec())
            .collect();
        seen.sort();
        seen.dedup();
        assert_eq!(rec.objects_found, seen.len());
        assert_eq!(rec.objects_total, s.objects.len());
        assert!(rec.actions.iter().all(|&a| a != Action::Done));
    }

    #[test]
    fn the_privileged_frontier_explorer_beats_random() {
        let s = scene();
        let mut f = 0.0;
        let mut r = 0.0;
        for seed in 0..5u64 {
            let start = (seed as u32 * 131) % s.graph.len() as u32;
            f += run_exploration(
                &mut FrontierExplorer::default(),
                &s,
                start,
                EXPLORATION_STEPS,
                seed,
            )
            .fraction_found();
            r += run_exploration(
                &mut RandomExplorer::default(),
                &s,
                start,
                EXPLORATION_STEPS,
                seed,
            )
            .fraction_found();
        }
        assert!(f > r + 0.5, "frontier {f} vs random {r} (sums over 5 runs)");
    }
}
