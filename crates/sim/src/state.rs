//! The discrete state graph: every (position, heading, horizon) state of a scene and the
//! outcome of each action in it, precomputed once so that stepping is a table look-up.

use std::collections::{HashMap, HashSet, VecDeque};

use crate::types::{Action, GridPos, StateKey, HORIZONS};

/// Index of a state in its [`StateGraph`].
pub type StateId = u32;

/// Marks a transition that fails (the agent stays where it is).
const BLOCKED: StateId = StateId::MAX;

/// All states of a scene and their action transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct StateGraph {
    keys: Vec<StateKey>,
    index: HashMap<StateKey, StateId>,
    /// `next[s][a]` for the five state-changing actions; `BLOCKED` when the action fails.
    next: Vec<[StateId; 5]>,
    positions: Vec<GridPos>,
}

/// The result of one action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The state after the action (unchanged when it failed).
    pub state: StateId,
    /// False when the action failed (blocked move, LookUp at 0, LookDown at 30).
    pub success: bool,
}

impl StateGraph {
    /// The full graph over a set of reachable positions: 8 headings x 2 horizons each.
    /// A MoveAhead succeeds when the target position is reachable; diagonal moves also need
    /// both orthogonal neighbours (the agent does not squeeze past a corner).
    pub fn from_positions(positions: &[GridPos]) -> Self {
        let mut positions: Vec<GridPos> = positions.to_vec();
        positions.sort();
        positions.dedup();
        let free: HashSet<GridPos> = positions.iter().copied().collect();
        let mut keys = Vec::with_capacity(positions.len() * 16);
        for &p in &positions {
            for r in (0..360).step_by(45) {
                for h in HORIZONS {
                    keys.push(StateKey::new(p, r as u16, h));
                }
            }
        }
        let index: HashMap<StateKey, StateId> = keys
            .iter()
            .enumerate()
            .map(|(i, k)| (*k, i as StateId))
            .collect();
        let next = keys
            .iter()
            .map(|&k| {
                let mut row = [BLOCKED; 5];
                for a in Action::MOVES {
                    let n = k.apply_unchecked(a);
                    let ok = match a {
                        Action::MoveAhead => {
                            let (dx, dz) = k.forward_step();
                            free.contains(&n.pos)
                                && (dx == 0
                                    || dz == 0
                                    || (free.contains(&GridPos::new(k.pos.ix + dx, k.pos.iz))
                                        && free.contains(&GridPos::new(k.pos.ix, k.pos.iz + dz))))
                        }
                        _ => n != k,
                    };
                    if ok {
                        row[a.index()] = index[&n];
                    }
                }
                row
            })
            .collect();
        StateGraph {
            keys,
            index,
            next,
            positions,
        }
    }

    /// A graph from explicit states and successful transitions (e.g. SAVN's graph.json).
    /// Transitions not listed fail.
    pub fn from_transitions(
        keys: Vec<StateKey>,
        transitions: impl IntoIterator<Item = (StateId, Action, StateId)>,
    ) -> Self {
        let index: HashMap<StateKey, StateId> = keys
            .iter()
            .enumerate()
            .map(|(i, k)| (*k, i as StateId))
            .collect();
        let mut next = vec![[BLOCKED; 5]; keys.len()];
        for (s, a, t) in transitions {
            if a != Action::Done {
                next[s as usize][a.index()] = t;
            }
        }
        let mut positions: Vec<GridPos> = keys.iter().map(|k| k.pos).collect();
        positions.sort();
        positions.dedup();
        StateGraph {
            keys,
            index,
            next,
            positions,
        }
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.keys.len()
    }
    /// Whether the graph has no states.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }
    /// The key (position, heading, horizon) of state `s`.
    pub fn key(&self, s: StateId) -> StateKey {
        self.keys[s as usize]
    }
    /// Every state's key, in id order.
    pub fn keys(&self) -> &[StateKey] {
        &self.keys
    }
    /// The id of the state with this key, if it is in the graph.
    pub fn id(&self, key: &StateKey) -> Option<StateId> {
        self.index.get(key).copied()
    }
    /// The distinct reachable positions, sorted.
    pub fn positions(&self) -> &[GridPos] {
        &self.positions
    }

    /// Apply an action. Done leaves the state unchanged and succeeds.
    #[inline]
    pub fn step(&self, s: StateId, a: Action) -> Step {
        if a == Action::Done {
            return Step {
                state: s,
                success: true,
            };
        }
        let t = self.next[s as usize][a.index()];
        if t == BLOCKED {
            Step {
                state: s,
                success: false,
            }
        } else {
            Step {
                state: t,
                success: true,
            }
        }
    }

    /// Successful transitions out of a state.
    pub fn successors(&self, s: StateId) -> impl Iterator<Item = (Action, StateId)> + '_ {
        Action::MOVES.into_iter().filter_map(move |a| {
            let t = self.next[s as usize][a.index()];
            (t != BLOCKED).then_some((a, t))
        })
    }

    /// Reverse adjacency: for each state, the states that reach it in one action.
    pub fn predecessors(&self) -> Vec<Vec<StateId>> {
        let mut pred = vec![Vec::new(); self.len()];
        for s in 0..self.len() as StateId {
            for (_, t) in self.successors(s) {
                pred[t as usize].push(s);
            }
        }
        pred
    }

    /// Number of actions from `s` to every state (BFS along the transitions);
    /// `u32::MAX` where unreachable.
    pub fn distances_from(&self, s: StateId) -> Vec<u32> {
        let mut dist = vec![u32::MAX; self.len()];
        let mut q = VecDeque::new();
        dist[s as usize] = 0;
        q.push_back(s);
        while let Some(u) = q.pop_front() {
            let d = dist[u as usize] + 1;
            for (_, v) in self.successors(u) {
                if dist[v as usize] == u32::MAX {
                    dist[v as usize] = d;
                    q.push_back(v);
                }
            }
        }
        dist
    }

    /// Actions between `s` and every state in the shorter direction, min(s -> t, t -> s):
    /// how far apart two views are, whichever of them one stands at (MoveAhead has no
    /// one-step inverse, so the two directions differ).
    pub fn distances_either_way(&self, s: StateId) -> Vec<u32> {
        let to = self.distances_to(&[s]);
        self.distances_from(s)
            .into_iter()
            .zip(to)
            .map(|(a, b)| a.min(b))
            .collect()
    }

    /// Number of actions from every state to the nearest goal state (BFS on the reversed
    /// graph); `u32::MAX` where no goal can be reached.
    pub fn distances_to(&self, goals: &[StateId]) -> Vec<u32> {
        let pred = self.predecessors();
        let mut dist = vec![u32::MAX; self.len()];
        let mut q = VecDeque::new();
        for &g in goals {
            if dist[g as usize] != 0 {
                dist[g as usize] = 0;
                q.push_back(g);
            }
        }
        while let Some(s) = q.pop_front() {
            let d = dist[s as usize] + 1;
            for &p in &pred[s as usize] {
                if dist[p as usize] == u32::MAX {
                    dist[p as usize] = d;
                    q.push_back(p);
                }
            }
        }
        dist
    }

    /// A shortest action sequence from `start` to the nearest goal (without the final Done),
    /// following the distance field.
    pub fn shortest_path(&self, start: StateId, dist: &[u32]) -> Option<Vec<Action>> {
        if dist[start as usize] == u32::MAX {
            return None;
        }
        let mut s = start;
        let mut out = Vec::new();
        while dist[s as usize] > 0 {
            let (a, t) = self
                .successors(s)
                .find(|&(_, t)| dist[t as usize] + 1 == dist[s as usize])
                .expect("a finite distance has a decreasing successor");
            out.push(a);
            s = t;
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> StateGraph {
        let cells: Vec<GridPos> = (0..5).map(|i| GridPos::new(i, 0)).collect();
        StateGraph::from_positions(&cells)
    }

    #[test]
    fn blocked_move_leaves_state_unchanged_and_fails() {
        let g = corridor();
        let s = g.id(&StateKey::new(GridPos::new(0, 0), 0, 0)).unwrap();
        let step = g.step(s, Action::MoveAhead);
        assert_eq!(
            step,
            Step {
                state: s,
                success: false
            }
        );
        let up = g.step(s, Action::LookUp);
        assert!(!up.success);
        let down = g.step(s, Action::LookDown);
        assert!(down.success);
        assert!(!g.step(down.state, Action::LookDown).success);
    }

    #[test]
    fn moves_east_along_the_corridor() {
        let g = corridor();
        let s = g.id(&StateKey::new(GridPos::new(0, 0), 90, 0)).unwrap();
        let t = g.step(s, Action::MoveAhead);
        assert!(t.success);
        assert_eq!(g.key(t.state).pos, GridPos::new(1, 0));
    }

    #[test]
    fn diagonal_move_needs_both_orthogonal_neighbours() {
        let g = StateGraph::from_positions(&[
            GridPos::new(0, 0),
            GridPos::new(1, 1),
            GridPos::new(1, 0),
        ]);
        let s = g.id(&StateKey::new(GridPos::new(0, 0), 45, 0)).unwrap();
        assert!(!g.step(s, Action::MoveAhead).success);
        let g = StateGraph::from_positions(&[
            GridPos::new(0, 0),
            GridPos::new(1, 1),
            GridPos::new(1, 0),
            GridPos::new(0, 1),
        ]);
        let s = g.id(&StateKey::new(GridPos::new(0, 0), 45, 0)).unwrap();
        assert_eq!(
            g.key(g.step(s, Action::MoveAhead).state).pos,
            GridPos::new(1, 1)
        );
    }

    #[test]
    fn forward_distances_are_the_reverse_bfs_read_the_other_way() {
        let g = corridor();
        for s in 0..g.len() as StateId {
            let from = g.distances_from(s);
            for t in (0..g.len() as StateId).step_by(7) {
                assert_eq!(
                    from[t as usize],
                    g.distances_to(&[t])[s as usize],
                    "{s} -> {t}"
                );
            }
        }
    }

    #[test]
    fn distances_either_way_take_the_shorter_direction() {
        let g = corridor();
        let a = g.id(&StateKey::new(GridPos::new(0, 0), 90, 0)).unwrap();
        let b = g.step(a, Action::MoveAhead).state;
        // a -> b is one MoveAhead; b -> a needs turning round first.
        assert_eq!(g.distances_from(a)[b as usize], 1);
        assert!(g.distances_from(b)[a as usize] > 1);
        assert_eq!(g.distances_either_way(b)[a as usize], 1);
        for s in (0..g.len() as StateId).step_by(5) {
            let e = g.distances_either_way(s);
            for t in (0..g.len() as StateId).step_by(3) {
                let want = g.distances_from(s)[t as usize].min(g.distances_from(t)[s as usize]);
                assert_eq!(e[t as usize], want, "{s} <-> {t}");
            }
        }
    }

    #[test]
    fn bfs_distance_counts_turns_and_moves() {
        let g = corridor();
        let start = g.id(&StateKey::new(GridPos::new(0, 0), 0, 0)).unwrap();
        let goal = g.id(&StateKey::new(GridPos::new(3, 0), 90, 0)).unwrap();
        let d = g.distances_to(&[goal]);
        // RotateRight twice, MoveAhead three times.
        assert_eq!(d[start as usize], 5);
        let path = g.shortest_path(start, &d).unwrap();
        assert_eq!(path.len(), 5);
    }
}
