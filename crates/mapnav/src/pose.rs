//! A pose-aware map memory: the exploration's own actions and whether each succeeded
//! (AI2-THOR's lastActionSuccess) give every node a pose relative to the start by dead
//! reckoning on the 0.25 m grid, and the same odometry tracks the agent during
//! navigation. No simulator state is read: the poses come from the action model (a
//! MoveAhead that succeeds moves one grid step along the heading, a rotation turns 45
//! degrees, a look tilts the camera one step) and the success flags alone.
//!
//! One fact odometry cannot give is how the start heading lies against the grid: along
//! an axis or on a diagonal (headings are multiples of 45 degrees, and a diagonal move
//! steps on both axes). The two [`GridFrame`]s give different poses to the same walk;
//! [`PoseMap::build`] keeps the one under which the views of nodes that share a pose
//! look like the same place to S_f.
//!
//! ```
//! use navmem_mapnav::pose::{GridFrame, Pose, PoseMap};
//! use navmem_sim::Action;
//!
//! // Ahead, a blocked ahead, turn right twice, ahead: the start's right-hand cell.
//! let acts = [Action::MoveAhead, Action::MoveAhead, Action::RotateRight, Action::RotateRight, Action::MoveAhead];
//! let ok = [true, false, true, true, true];
//! let map = PoseMap::with_frame(&acts, &ok, GridFrame::Axial);
//! assert_eq!(map.pose(5), Pose { x: 1, z: 1, heading: 2, horizon: 0 });
//! // From the start the way back to node 5's pose avoids the blocked cell ahead.
//! let plan = map.plan(Pose::START, map.pose(5)).unwrap();
//! assert_eq!(plan.len(), 4);
//! ```

use std::collections::{HashMap, HashSet, VecDeque};

use navmem_agent::map_explorer::step_of;
use navmem_sim::Action;

/// Headings on the grid: multiples of 45 degrees.
const HEADINGS: u8 = 8;

/// A pose relative to the start: grid cell, heading in 45-degree steps (right turns
/// count up) and camera horizon in look steps (down counts up), all relative to where
/// and how the agent started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Pose {
    /// Grid steps along the frame's first axis.
    pub x: i32,
    /// Grid steps along the frame's second axis.
    pub z: i32,
    /// Heading relative to the start, in 45-degree steps (0..8).
    pub heading: u8,
    /// Horizon relative to the start, in look steps.
    pub horizon: i8,
}

impl Pose {
    /// Where every walk starts.
    pub const START: Pose = Pose {
        x: 0,
        z: 0,
        heading: 0,
        horizon: 0,
    };

    fn cell(self) -> (i32, i32) {
        (self.x, self.z)
    }
}

/// How the start heading lies against the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GridFrame {
    /// The start heading is along a grid axis (0, 90, 180 or 270 degrees).
    Axial,
    /// The start heading is a diagonal (45, 135, 225 or 315 degrees).
    Diagonal,
}

impl GridFrame {
    /// The frame of a start heading on a diagonal of the grid or not (what the map
    /// explorer measures from its depth images).
    pub fn of_start(diagonal: bool) -> Self {
        if diagonal {
            GridFrame::Diagonal
        } else {
            GridFrame::Axial
        }
    }
    /// The grid direction (0..8, 0 along the second axis, odd ones diagonal) of a
    /// relative heading.
    fn direction(self, heading: u8) -> u8 {
        match self {
            GridFrame::Axial => heading % HEADINGS,
            GridFrame::Diagonal => (heading + 1) % HEADINGS,
        }
    }
}

/// The pose after action `a` from `p` in `frame`, given whether it succeeded.
pub fn dead_reckon(p: Pose, a: Action, success: bool, frame: GridFrame) -> Pose {
    if !success {
        return p;
    }
    let mut q = p;
    match a {
        Action::MoveAhead => {
            let (dx, dz) = step_of(frame.direction(p.heading));
            q.x += dx;
            q.z += dz;
        }
        Action::RotateLeft => q.heading = (p.heading + HEADINGS - 1) % HEADINGS,
        Action::RotateRight => q.heading = (p.heading + 1) % HEADINGS,
        Action::LookUp => q.horizon -= 1,
        Action::LookDown => q.horizon += 1,
        Action::Done => {}
    }
    q
}

/// The poses of a walk from the start: one more than there are actions.
pub fn walk_poses(actions: &[Action], success: &[bool], frame: GridFrame) -> Vec<Pose> {
    let mut poses = Vec::with_capacity(actions.len() + 1);
    let mut p = Pose::START;
    poses.push(p);
    for (&a, &ok) in actions.iter().zip(success) {
        p = dead_reckon(p, a, ok, frame);
        poses.push(p);
    }
    poses
}

/// The map an exploration's odometry gives: each node's pose, the cells the agent stood
/// in, the moves seen to succeed and to fail. Planning moves only through known cells; a
/// move between two known neighbouring cells that was never tried is assumed to succeed
/// (a diagonal needs both cells beside it known, as the agent cannot squeeze past a
/// corner) until it fails, then it is blocked.
#[derive(Debug, Clone)]
pub struct PoseMap {
    frame: GridFrame,
    poses: Vec<Pose>,
    cells: HashSet<(i32, i32)>,
    /// (cell, grid direction) of moves seen to succeed (and their reverses).
    open: HashSet<(i32, i32, u8)>,
    /// (cell, grid direction) of moves seen to fail.
    blocked: HashSet<(i32, i32, u8)>,
    horizons: (i8, i8),
    conflicts: usize,
}

impl PoseMap {
    /// The map of a walk (`actions[i]` taken at node i, `success[i]` its result) in the
    /// frame under which nodes at the same pose look most alike: `same_place(i, j)` is
    /// S_f's score in [0, 1] for nodes i and j. The axial frame wins ties (e.g. a walk
    /// that never comes back to a place).
    pub fn build(
        actions: &[Action],
        success: &[bool],
        same_place: &dyn Fn(usize, usize) -> f32,
    ) -> Self {
        let axial = Self::with_frame(actions, success, GridFrame::Axial);
        let diagonal = Self::with_frame(actions, success, GridFrame::Diagonal);
        // A move seen both to pass and to fail from one pose cannot happen in the true
        // frame: fewer such conflicts first, then the views' agreement.
        let key = |m: &PoseMap| (std::cmp::Reverse(m.conflicts()), m.agreement(same_place));
        let (a, d) = (key(&axial), key(&diagonal));
        if d.0 > a.0 || (d.0 == a.0 && d.1 > a.1) {
            diagonal
        } else {
            axial
        }
    }

    /// Moves of the walk recorded both as passing and as failing (none in the true
    /// frame).
    fn conflicts(&self) -> usize {
        self.conflicts
    }

    /// The map of a walk in a given frame.
    pub fn with_frame(actions: &[Action], success: &[bool], frame: GridFrame) -> Self {
        let poses = walk_poses(actions, success, frame);
        let mut map = PoseMap {
            frame,
            cells: poses.iter().map(|p| p.cell()).collect(),
            open: HashSet::new(),
            blocked: HashSet::new(),
            horizons: (0, 0),
            conflicts: 0,
            poses,
        };
        for p in &map.poses {
            map.horizons = (map.horizons.0.min(p.horizon), map.horizons.1.max(p.horizon));
        }
        for (i, (&a, &ok)) in actions.iter().zip(success).enumerate() {
            if a == Action::MoveAhead {
                map.insert_move(map.poses[i], ok);
            }
        }
        map.conflicts = map.blocked.intersection(&map.open).count();
        map
    }

    /// How much S_f agrees that nodes sharing a pose are one place: the sum over pairs
    /// (consecutive members of each pose's nodes, with a successful move between them, so
    /// that the frame matters) of score - 0.5.
    fn agreement(&self, same_place: &dyn Fn(usize, usize) -> f32) -> f32 {
        // Moves so far before each node: pairs with none between them agree in any frame.
        let mut moves_before = Vec::with_capacity(self.poses.len());
        let mut moved = 0usize;
        for (i, p) in self.poses.iter().enumerate() {
            if i > 0 && p.cell() != self.poses[i - 1].cell() {
                moved += 1;
            }
            moves_before.push(moved);
        }
        let mut last_at: HashMap<Pose, usize> = HashMap::new();
        let mut sum = 0.0;
        for (j, p) in self.poses.iter().enumerate() {
            if let Some(i) = last_at.insert(*p, j) {
                if moves_before[j] != moves_before[i] {
                    sum += same_place(i, j) - 0.5;
                }
            }
        }
        sum
    }

    /// The frame it chose.
    pub fn frame(&self) -> GridFrame {
        self.frame
    }

    /// The pose of node `i`.
    pub fn pose(&self, i: usize) -> Pose {
        self.poses[i]
    }

    /// Every node's pose (node i = step i of the exploration).
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Distinct cells the exploration stood in.
    pub fn cell_count(&self) -> usize {
        self.cells.len()
    }

    /// The pose after action `a` from `p`, given whether it succeeded.
    pub fn next_pose(&self, p: Pose, a: Action, success: bool) -> Pose {
        dead_reckon(p, a, success, self.frame)
    }

    /// Learn from a MoveAhead taken at `p`: it succeeded (that move and its reverse are
    /// open, the cell reached is known) or failed (that move is blocked).
    pub fn record_move(&mut self, p: Pose, success: bool) {
        let d = self.frame.direction(p.heading);
        let (x, z) = p.cell();
        // The latest result wins (they differ only where the frame is wrong).
        if success {
            self.blocked.remove(&(x, z, d));
        } else {
            self.open.remove(&(x, z, d));
        }
        self.insert_move(p, success);
    }

    fn insert_move(&mut self, p: Pose, success: bool) {
        let d = self.frame.direction(p.heading);
        let (x, z) = p.cell();
        if success {
            let (dx, dz) = step_of(d);
            self.cells.insert((x + dx, z + dz));
            self.open.insert((x, z, d));
            self.open.insert((x + dx, z + dz, (d + 4) % HEADINGS));
        } else {
            self.blocked.insert((x, z, d));
        }
    }

    /// The cell a MoveAhead from `p` reaches, if the map lets it through.
    fn move_from(&self, p: Pose) -> Option<(i32, i32)> {
        let d = self.frame.direction(p.heading);
        let (x, z) = p.cell();
        let (dx, dz) = step_of(d);
        let to = (x + dx, z + dz);
        if self.open.contains(&(x, z, d)) {
            return Some(to);
        }
        if self.blocked.contains(&(x, z, d)) {
            return None;
        }
        let known = |c: &(i32, i32)| self.cells.contains(c);
        let through =
            known(&to) && (d.is_multiple_of(2) || (known(&(x + dx, z)) && known(&(x, z + dz))));
        through.then_some(to)
    }

    /// The poses one action away from `p` in the map, with that action.
    fn successors(&self, p: Pose) -> impl Iterator<Item = (Action, Pose)> + '_ {
        let ahead = self.move_from(p).map(|(x, z)| Pose { x, z, ..p });
        let turn = |h: u8| Pose { heading: h, ..p };
        let look = |v: i8| {
            (self.horizons.0..=self.horizons.1)
                .contains(&v)
                .then_some(Pose { horizon: v, ..p })
        };
        [
            (Action::MoveAhead, ahead),
            (
                Action::RotateLeft,
                Some(turn((p.heading + HEADINGS - 1) % HEADINGS)),
            ),
            (Action::RotateRight, Some(turn((p.heading + 1) % HEADINGS))),
            (Action::LookUp, look(p.horizon - 1)),
            (Action::LookDown, look(p.horizon + 1)),
        ]
        .into_iter()
        .filter_map(|(a, q)| q.map(|q| (a, q)))
    }

    /// Actions from `p` to each pose the map reaches (breadth first).
    pub fn distances(&self, from: Pose) -> HashMap<Pose, u32> {
        let mut dist = HashMap::from([(from, 0u32)]);
        let mut queue = VecDeque::from([from]);
        while let Some(p) = queue.pop_front() {
            let d = dist[&p];
            for (_, q) in self.successors(p) {
                dist.entry(q).or_insert_with(|| {
                    queue.push_back(q);
                    d + 1
                });
            }
        }
        dist
    }

    /// A shortest action sequence from `from` to `to` through the map (empty when there;
    /// None when the map does not reach it).
    pub fn plan(&self, from: Pose, to: Pose) -> Option<Vec<Action>> {
        let mut parent: HashMap<Pose, (Pose, Action)> = HashMap::new();
        let mut queue = VecDeque::from([from]);
        let mut seen = HashSet::from([from]);
        while let Some(p) = queue.pop_front() {
            if p == to {
                let mut path = Vec::new();
                let mut q = p;
                while let Some(&(prev, a)) = parent.get(&q) {
                    path.push(a);
                    q = prev;
                }
                path.reverse();
                return Some(path);
            }
            for (a, q) in self.successors(p) {
                if seen.insert(q) {
                    parent.insert(q, (p, a));
                    queue.push_back(q);
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navmem_sim::{generate, NavScene, SceneId, VisibilityConfig};
    use rand::{Rng, SeedableRng};

    fn scene() -> NavScene {
        NavScene::from_layout(
            &generate(SceneId::new(3).unwrap()),
            &VisibilityConfig::default(),
        )
    }

    /// A random walk of the simulator from a start with the given heading.
    fn walk(sc: &NavScene, steps: usize, seed: u64) -> (Vec<u32>, Vec<Action>, Vec<bool>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut s = rng.random_range(0..sc.graph.len() as u32);
        let (mut states, mut acts, mut ok) = (vec![s], Vec::new(), Vec::new());
        for _ in 0..steps {
            let a = Action::MOVES[[0, 0, 0, 1, 2, 3, 4][rng.random_range(0..7)]];
            let st = sc.graph.step(s, a);
            s = st.state;
            acts.push(a);
            ok.push(st.success);
            states.push(s);
        }
        (states, acts, ok)
    }

    #[test]
    fn dead_reckoning_in_the_right_frame_names_each_true_state_by_one_pose() {
        let sc = scene();
        for seed in 0..20 {
            let (states, acts, ok) = walk(&sc, 300, seed);
            let start = sc.graph.key(states[0]);
            let frame = if start.rotation.is_multiple_of(90) {
                GridFrame::Axial
            } else {
                GridFrame::Diagonal
            };
            let poses = walk_poses(&acts, &ok, frame);
            let mut pose_of: HashMap<u32, Pose> = HashMap::new();
            let mut state_of: HashMap<Pose, u32> = HashMap::new();
            for (&s, &p) in states.iter().zip(&poses) {
                assert_eq!(
                    *pose_of.entry(s).or_insert(p),
                    p,
                    "seed {seed}: one state, two poses"
                );
                assert_eq!(
                    *state_of.entry(p).or_insert(s),
                    s,
                    "seed {seed}: one pose, two states"
                );
            }
            // The view-agreement rule picks that frame when told which nodes are one state.
            let same = |i: usize, j: usize| if states[i] == states[j] { 1.0 } else { 0.0 };
            let map = PoseMap::build(&acts, &ok, &same);
            let revisits = state_of.len() < states.len();
            if revisits && map.frame() != frame {
                // Both frames agree only when the walk never returned after moving.
                let other = PoseMap::with_frame(&acts, &ok, frame);
                assert_eq!(other.agreement(&same), map.agreement(&same), "seed {seed}");
            }
        }
    }

    #[test]
    fn plans_through_the_map_take_the_simulator_where_they_say() {
        let sc = scene();
        for seed in 0..10 {
            let (states, acts, ok) = walk(&sc, 200, seed);
            let frame = if sc.graph.key(states[0]).rotation.is_multiple_of(90) {
                GridFrame::Axial
            } else {
                GridFrame::Diagonal
            };
            let mut map = PoseMap::with_frame(&acts, &ok, frame);
            let goal = map.pose(states.len() / 2);
            // Follow the plan from the start, replanning when a move fails.
            let (mut s, mut p) = (states[0], Pose::START);
            for _ in 0..200 {
                if p == goal {
                    break;
                }
                let a = map.plan(p, goal).expect("every node is reachable")[0];
                let st = sc.graph.step(s, a);
                if a == Action::MoveAhead {
                    map.record_move(p, st.success);
                }
                p = map.next_pose(p, a, st.success);
                s = st.state;
            }
            assert_eq!(p, goal, "seed {seed}");
            assert_eq!(
                s,
                states[states.len() / 2],
                "seed {seed}: the pose is the true state"
            );
        }
    }
}
