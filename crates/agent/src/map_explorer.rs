//! An explorer a robot could run: it builds an occupancy map of the room from its depth
//! images and its odometry (its own actions and whether each succeeded), and walks to the
//! pose whose view would show the most of the room's surfaces it has not yet seen from
//! close by (objects are visible within 1.5 m), per action it costs to get there.
//!
//! It reads no simulator state. Two things it works out for itself:
//! - **Its grid frame.** Headings are multiples of 45 degrees and a diagonal MoveAhead
//!   steps on both axes of the 0.25 m grid, so whether the start heading lies along an axis
//!   or on a diagonal decides where its moves take it. Its first successful MoveAhead
//!   tells: along the optical axis a static surface comes nearer by exactly the step, so the
//!   centre of the depth image shrinks by 0.25 m (axial) or 0.354 m (diagonal).
//! - **Where it can stand.** A cell is taken as free where nothing above the floor was
//!   seen in it, or where it stood; a MoveAhead that fails marks the move blocked.

use std::collections::{HashMap, HashSet, VecDeque};

use navmem_sim::layout::CAMERA_HEIGHT;
use navmem_sim::types::GRID_STEP;
use navmem_sim::{Action, DEFAULT_FOV};

use crate::{AgentError, Explorer, Observation};

/// Side of the depth image the explorer reads ([`crate::View::depth`]), in pixels.
pub const DEPTH_SIDE: usize = 32;
/// Look steps are 30 degrees.
const LOOK_STEP_DEGREES: f32 = 30.0;
/// Objects count as seen within this distance (the visibility rule's).
const REACH: f32 = 1.5;
/// Map half-size in cells: rooms are at most ~12 m across.
const HALF: i32 = 64;
const SIDE: usize = (2 * HALF + 1) as usize;
/// Heights (metres) of floor points and of obstacles the agent cannot pass.
const FLOOR_BELOW: f32 = 0.08;
const OBSTACLE_BELOW: f32 = 1.9;
/// The camera's tilt while it explores (look steps down): 30 degrees down keeps the floor
/// near the agent and low objects in view, and everything up to 20 degrees above level.
const EXPLORE_HORIZON: i8 = 1;
/// Actions the planner looks ahead.
const PLAN_DEPTH: u32 = 30;

/// Whether two depth images are the same view (a static room seen from the same pose):
/// equal to a millimetre everywhere; never for a missing image.
pub fn same_view(a: &[f32], b: &[f32]) -> bool {
    !a.is_empty() && a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3)
}

/// One grid step along grid direction `d` (0..8, 0 = +z, 2 = +x; odd ones diagonal):
/// the action model's MoveAhead, the explorer's and the pose map's.
pub fn step_of(d: u8) -> (i32, i32) {
    const STEPS: [(i32, i32); 8] = [
        (0, 1),
        (1, 1),
        (1, 0),
        (1, -1),
        (0, -1),
        (-1, -1),
        (-1, 0),
        (-1, 1),
    ];
    STEPS[(d % 8) as usize]
}

#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    floor: u16,
    obstacle: u16,
    /// Some surface of the cell was seen within [`REACH`], or a line of sight crossed it
    /// within reach.
    close: bool,
    /// A line of sight crossed the cell (nothing there taller than it at that point).
    crossed: bool,
    visited: bool,
}

/// A pose on the explorer's grid: cell and grid direction (0..8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct GridPose {
    x: i32,
    z: i32,
    dir: u8,
}

/// The occupancy-map explorer (see the module documentation).
#[derive(Debug, Clone)]
pub struct MapExplorer {
    cells: Vec<Cell>,
    /// Moves seen to fail: (from cell, grid direction).
    blocked: HashSet<(i32, i32, u8)>,
    /// Grid direction of relative heading 0: 0 (axial start) or 1 (diagonal start); None
    /// until its first successful MoveAhead told.
    offset: Option<u8>,
    /// Relative heading (45-degree steps, right turns count up) and horizon steps.
    heading: u8,
    horizon: i8,
    cell: (i32, i32),
    /// Views and actions before the frame is known, replayed into the map once it is.
    pending: Vec<(Vec<f32>, u8, i8)>,
    last: Option<Action>,
    /// The centre depth before the last MoveAhead (for the frame test).
    centre_before: Option<f32>,
    /// The last depth image (a move that changes nothing did not happen).
    last_depth: Vec<f32>,
    plan: VecDeque<Action>,
}

impl Default for MapExplorer {
    fn default() -> Self {
        MapExplorer {
            cells: vec![Cell::default(); SIDE * SIDE],
            blocked: HashSet::new(),
            offset: None,
            heading: 0,
            horizon: 0,
            cell: (0, 0),
            pending: Vec::new(),
            last: None,
            centre_before: None,
            last_depth: Vec::new(),
            plan: VecDeque::new(),
        }
    }
}

impl MapExplorer {
    /// Whether this exploration's start heading lies on a diagonal of the grid (Some
    /// once its first successful MoveAhead told, from the depth images).
    pub fn start_is_diagonal(&self) -> Option<bool> {
        // Relative heading 0 is grid direction `offset`: odd on a diagonal.
        self.offset.map(|o| o == 1)
    }

    fn index(x: i32, z: i32) -> Option<usize> {
        let (i, j) = (x + HALF, z + HALF);
        (0..SIDE as i32)
            .contains(&i)
            .then_some(())
            .filter(|_| (0..SIDE as i32).contains(&j))
            .map(|_| j as usize * SIDE + i as usize)
    }
    fn at(&self, x: i32, z: i32) -> Cell {
        Self::index(x, z).map_or(
            Cell {
                obstacle: u16::MAX,
                ..Cell::default()
            },
            |i| self.cells[i],
        )
    }

    /// Whether the explorer takes cell (x, z) as one it can stand in: where it stood, or
    /// where fewer than `bar` points above the floor were seen (optimistic about unseen
    /// cells; a failed move counts as 8 points).
    fn free(&self, x: i32, z: i32, bar: u16) -> bool {
        let c = self.at(x, z);
        c.visited || c.obstacle < bar
    }

    /// The planar depth on the optical axis, from the 2 x 2 pixels around it: on a plane
    /// the inverse depth is linear in the image, so its mean over the four is the axis'
    /// (None where nothing is hit or the four do not lie on one plane).
    fn centre(depth: &[f32]) -> Option<f32> {
        let h = DEPTH_SIDE / 2;
        let z = [
            depth[(h - 1) * DEPTH_SIDE + h - 1],
            depth[(h - 1) * DEPTH_SIDE + h],
            depth[h * DEPTH_SIDE + h - 1],
            depth[h * DEPTH_SIDE + h],
        ];
        if z.iter().any(|&d| d <= 0.0) {
            return None;
        }
        let inv = z.map(|d| 1.0 / d);
        let mean = inv.iter().sum::<f32>() / 4.0;
        let planar = ((inv[0] + inv[3]) - (inv[1] + inv[2])).abs() < 0.02 * mean;
        planar.then(|| 1.0 / mean)
    }

    /// Mark what a depth image taken at `cell`, grid direction `dir` and horizon `horizon`
    /// shows: floor, obstacles, and what was seen within reach.
    fn integrate(&mut self, depth: &[f32], cell: (i32, i32), dir: u8, horizon: i8) {
        let f = (DEPTH_SIDE as f32 * 0.5) / (DEFAULT_FOV.to_radians() * 0.5).tan();
        let c = DEPTH_SIDE as f32 * 0.5;
        let pitch = (horizon as f32 * LOOK_STEP_DEGREES).to_radians();
        let (sp, cp) = pitch.sin_cos();
        let yaw = (dir as f32 * 45.0).to_radians();
        let (sy, cy) = yaw.sin_cos();
        let (ox, oz) = (cell.0 as f32 * GRID_STEP, cell.1 as f32 * GRID_STEP);
        for v in 0..DEPTH_SIDE {
            let ry = (c - v as f32 - 0.5) / f;
            for u in 0..DEPTH_SIDE {
                let z = depth[v * DEPTH_SIDE + u];
                if z <= 0.0 {
                    continue;
                }
                let rx = (u as f32 + 0.5 - c) / f;
                let (x_cam, y_cam) = (z * rx, z * ry);
                let up = y_cam * cp - z * sp;
                let ahead = y_cam * sp + z * cp;
                let height = CAMERA_HEIGHT + up;
                let px = ox + x_cam * cy + ahead * sy;
                let pz = oz - x_cam * sy + ahead * cy;
                let (gx, gz) = (
                    (px / GRID_STEP).round() as i32,
                    (pz / GRID_STEP).round() as i32,
                );
                let Some(i) = Self::index(gx, gz) else {
                    continue;
                };
                let cell = &mut self.cells[i];
                if height < FLOOR_BELOW {
                    cell.floor = cell.floor.saturating_add(1);
                } else if height < OBSTACLE_BELOW {
                    cell.obstacle = cell.obstacle.saturating_add(1);
                }
                let range = z * (1.0 + rx * rx + ry * ry).sqrt();
                if range <= REACH {
                    cell.close = true;
                }
                // Carve the line of sight on a sparser set of rays: the cells it crosses
                // before the surface are seen (and close where within reach).
                if u % 2 == 0 && v % 2 == 0 {
                    let (hx, hz) = (px - ox, pz - oz);
                    let flat = (hx * hx + hz * hz).sqrt();
                    let n = (flat / (GRID_STEP * 0.5)) as usize;
                    for k in 1..n {
                        let t = k as f32 / n as f32;
                        let (cx, cz) = (
                            ((ox + hx * t) / GRID_STEP).round() as i32,
                            ((oz + hz * t) / GRID_STEP).round() as i32,
                        );
                        if let Some(j) = Self::index(cx, cz) {
                            let c = &mut self.cells[j];
                            c.crossed = true;
                            if range * t <= REACH {
                                c.close = true;
                            }
                        }
                    }
                }
            }
        }
    }

    fn pose(&self) -> GridPose {
        GridPose {
            x: self.cell.0,
            z: self.cell.1,
            dir: (self.heading + self.offset.unwrap_or(0)) % 8,
        }
    }

    /// Odometry and the frame test from the last action's outcome and this view's depth.
    fn update(&mut self, obs: &Observation) {
        let depth = &obs.view.depth;
        // A MoveAhead reported to succeed whose depth image did not change did not move
        // (the wheels slipped): visual odometry overrules the success flag.
        let slipped = self.last == Some(Action::MoveAhead)
            && obs.last_action_success
            && same_view(&self.last_depth, depth);
        let ok = obs.last_action_success && !slipped;
        self.last_depth.clone_from(depth);
        if self.last == Some(Action::MoveAhead) && slipped {
            // Not moved, not blocked: try again.
            self.last = None;
            self.plan.push_front(Action::MoveAhead);
        }
        if let Some(a) = self.last.take() {
            match a {
                Action::MoveAhead if ok => {
                    if self.offset.is_none() {
                        // Where the centre hits no surface or an edge, or the camera is
                        // tilted, the test cannot tell: take the heading as axial.
                        let moved = match (self.centre_before, Self::centre(depth)) {
                            (Some(b), Some(a))
                                if self.horizon == 0 && depth.len() == DEPTH_SIDE * DEPTH_SIDE =>
                            {
                                b - a
                            }
                            _ => GRID_STEP,
                        };
                        let diagonal =
                            (moved - GRID_STEP * 2f32.sqrt()).abs() < (moved - GRID_STEP).abs();
                        // Along an axis, relative heading h plus the offset is even.
                        let axial = self.heading % 2;
                        self.offset = Some(if diagonal { 1 - axial } else { axial });
                        self.replay();
                    }
                    let p = self.pose();
                    let (dx, dz) = step_of(p.dir);
                    self.cell = (self.cell.0 + dx, self.cell.1 + dz);
                }
                Action::MoveAhead => {
                    let p = self.pose();
                    self.blocked.insert((p.x, p.z, p.dir));
                    let (dx, dz) = step_of(p.dir);
                    if p.dir.is_multiple_of(2) {
                        if let Some(i) = Self::index(p.x + dx, p.z + dz) {
                            self.cells[i].obstacle = self.cells[i].obstacle.saturating_add(8);
                        }
                    }
                    self.plan.clear();
                }
                Action::RotateLeft if ok => self.heading = (self.heading + 7) % 8,
                Action::RotateRight if ok => self.heading = (self.heading + 1) % 8,
                Action::LookUp if ok => self.horizon -= 1,
                Action::LookDown if ok => self.horizon += 1,
                _ => {}
            }
        }
        if depth.len() != DEPTH_SIDE * DEPTH_SIDE {
            return;
        }
        if let Some(i) = Self::index(self.cell.0, self.cell.1) {
            self.cells[i].visited = true;
        }
        if self.offset.is_some() {
            let p = self.pose();
            self.integrate(depth, (p.x, p.z), p.dir, self.horizon);
        } else {
            self.pending
                .push((depth.clone(), self.heading, self.horizon));
        }
        self.centre_before = Self::centre(depth);
    }

    /// Views taken before the frame was known: all at the start cell (no move had
    /// succeeded), now placed.
    fn replay(&mut self) {
        let off = self.offset.unwrap_or(0);
        for (depth, heading, horizon) in std::mem::take(&mut self.pending) {
            self.integrate(&depth, self.cell, (heading + off) % 8, horizon);
        }
    }

    /// How much of the unseen room a view from `p` would show: cells with obstacles not
    /// yet seen from close by, and unknown cells (half as much), within reach in the
    /// 100-degree cone ahead, stopping at the first obstacle along each line of sight.
    fn gain(&self, p: GridPose, cones: &[Vec<Vec<(i32, i32)>>]) -> f32 {
        let mut g = 0.0;
        for line in &cones[p.dir as usize] {
            for &(dx, dz) in line {
                let c = self.at(p.x + dx, p.z + dz);
                let known = c.floor > 0 || c.obstacle > 0 || c.crossed;
                if !c.close {
                    g += if c.obstacle > 0 {
                        1.0
                    } else if !known {
                        0.5
                    } else {
                        0.0
                    };
                }
                if c.obstacle >= 2 {
                    break;
                }
            }
        }
        g
    }

    /// Breadth-first over poses from the current one through cells taken as free (at
    /// most [`PLAN_DEPTH`] actions away): the best pose by gain per action, and the
    /// actions to it.
    fn plan_next(&self, bar: u16, wander: bool) -> Option<VecDeque<Action>> {
        let cones = cone_lines();
        let start = self.pose();
        let mut prev: HashMap<GridPose, Option<(GridPose, Action)>> = HashMap::new();
        prev.insert(start, None);
        let mut q = VecDeque::from([(start, 0u32)]);
        let mut best: Option<(f32, GridPose)> = None;
        while let Some((p, d)) = q.pop_front() {
            // The current pose is not a goal: what it shows, it has shown.
            let gain = if wander {
                // Where no view shows anything new, a cell not yet stood in (views from
                // new places show objects the map cannot tell apart, e.g. low in a bathtub).
                f32::from(!self.at(p.x, p.z).visited)
            } else {
                self.gain(p, &cones)
            };
            let score = if d == 0 { 0.0 } else { gain / (d as f32 + 2.0) };
            if score > 0.0 && best.is_none_or(|(s, _)| score > s) {
                best = Some((score, p));
            }
            if d == PLAN_DEPTH {
                continue;
            }
            let (dx, dz) = step_of(p.dir);
            let turns = [
                (
                    Action::RotateLeft,
                    GridPose {
                        dir: (p.dir + 7) % 8,
                        ..p
                    },
                ),
                (
                    Action::RotateRight,
                    GridPose {
                        dir: (p.dir + 1) % 8,
                        ..p
                    },
                ),
            ];
            let ahead = (!self.blocked.contains(&(p.x, p.z, p.dir))
                && self.free(p.x + dx, p.z + dz, bar))
            .then_some((
                Action::MoveAhead,
                GridPose {
                    x: p.x + dx,
                    z: p.z + dz,
                    ..p
                },
            ));
            for (a, n) in turns.into_iter().chain(ahead) {
                if let std::collections::hash_map::Entry::Vacant(e) = prev.entry(n) {
                    e.insert(Some((p, a)));
                    q.push_back((n, d + 1));
                }
            }
        }
        let (_, goal) = best?;
        let mut path = VecDeque::new();
        let mut cur = goal;
        while let Some(Some((p, a))) = prev.get(&cur).copied() {
            path.push_front(a);
            cur = p;
        }
        Some(path)
    }
}

/// Per grid direction (0..8), the lines of sight of the 100-degree cone ahead within
/// reach: per ray, the cells it passes, nearest first.
fn cone_lines() -> Vec<Vec<Vec<(i32, i32)>>> {
    let max = REACH / GRID_STEP;
    (0..8u8)
        .map(|dir| {
            (-10..=10)
                .map(|k| {
                    let ang = (dir as f32 * 45.0 + k as f32 * 5.0).to_radians();
                    let (s, c) = ang.sin_cos();
                    let mut line: Vec<(i32, i32)> = Vec::new();
                    for step in 1..=(2.0 * max) as i32 {
                        let t = step as f32 * 0.5;
                        let cell = ((s * t).round() as i32, (c * t).round() as i32);
                        if cell != (0, 0) && line.last() != Some(&cell) {
                            line.push(cell);
                        }
                    }
                    line
                })
                .collect()
        })
        .collect()
}

impl Explorer for MapExplorer {
    fn name(&self) -> &str {
        "map"
    }
    fn begin(&mut self, _seed: u64) -> Result<(), AgentError> {
        *self = MapExplorer::default();
        Ok(())
    }
    fn act(&mut self, obs: &Observation) -> Action {
        let prev = self.last;
        if obs.view.depth.len() != DEPTH_SIDE * DEPTH_SIDE {
            // No depth camera: it cannot map; turn and walk.
            self.update(obs);
            let a = if obs.last_action_success || obs.step == 0 {
                Action::MoveAhead
            } else {
                Action::RotateRight
            };
            self.last = Some(a);
            return a;
        }
        self.update(obs);
        let a = if self.offset.is_none() {
            // Find the frame first: walk ahead, turning where blocked.
            if obs.step == 0 || obs.last_action_success || prev == Some(Action::RotateRight) {
                Action::MoveAhead
            } else {
                Action::RotateRight
            }
        } else {
            if self.horizon < EXPLORE_HORIZON {
                Action::LookDown
            } else {
                if self.plan.is_empty() {
                    // Cells with a few obstacle points (a door frame's edge rounded into
                    // a passage) block the first plan only: where it finds nothing, a
                    // plan through them, then through anything but failed moves.
                    self.plan = [(2, false), (6, false), (8, false), (2, true), (8, true)]
                        .into_iter()
                        .find_map(|(bar, wander)| self.plan_next(bar, wander))
                        .unwrap_or_default();
                }
                self.plan.pop_front().unwrap_or(Action::RotateRight)
            }
        };
        self.last = Some(a);
        a
    }
}

#[cfg(test)]
mod tests_support {
    pub use super::*;
    pub use crate::{run_exploration, Sensor, View, Viewpoint};
    pub use navmem_sim::{
        generate, Camera, Frame, NavScene, Outputs, RenderScene, Renderer, SceneId,
        VisibilityConfig,
    };

    /// A depth camera over one room (rendered on the fly).
    pub struct DepthCamera {
        render: RenderScene,
        pub scene: NavScene,
    }
    impl DepthCamera {
        pub fn new(id: u32) -> Self {
            let layout = generate(SceneId::new(id).unwrap());
            DepthCamera {
                render: RenderScene::new(&layout),
                scene: NavScene::from_layout(&layout, &VisibilityConfig::default()),
            }
        }
    }
    impl Sensor for DepthCamera {
        fn check(&self, _: &str) -> Result<(), AgentError> {
            Ok(())
        }
        fn observe(&self, at: Viewpoint, view: &mut View) {
            let mut r = Renderer::new(DEPTH_SIDE, DEPTH_SIDE);
            let mut f = Frame::default();
            let what = Outputs {
                rgb: false,
                depth: true,
                instance: false,
            };
            r.render_into(
                &self.render,
                &Camera::at_state(self.scene.graph.key(at.state), DEFAULT_FOV),
                what,
                &mut f,
            );
            view.depth = f.depth;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::*;

    #[test]
    fn the_map_explorer_walks_the_room_and_finds_most_objects() {
        let cam = DepthCamera::new(26);
        let start = (0..cam.scene.graph.len() as u32)
            .find(|&s| cam.scene.graph.key(s).horizon == 0)
            .unwrap();
        let mut ex = MapExplorer::default();
        let (rec, _) = run_exploration(&mut ex, &cam.scene, &cam, start, 200, 0).unwrap();
        assert!(
            rec.fraction_found() >= 0.8 && rec.positions_visited >= 10,
            "{}/{} objects, {} positions",
            rec.objects_found,
            rec.objects_total,
            rec.positions_visited
        );
    }

    /// The room's free cells (the truth, read by the tests only).
    fn free_cells(cam: &DepthCamera) -> HashSet<(i32, i32)> {
        let cells = cam.scene.graph.positions().iter();
        cells.map(|p| (p.ix, p.iz)).collect()
    }

    /// The explorer's cell (x, z) in the room's grid, given where and how it started
    /// (the truth, read by the test only).
    fn world_cell(
        cam: &DepthCamera,
        start: u32,
        ex: &MapExplorer,
        (x, z): (i32, i32),
    ) -> (i32, i32) {
        let key = cam.scene.graph.key(start);
        let r0 = (key.rotation as i32 - 45 * ex.offset.unwrap() as i32).rem_euclid(360);
        let (s, c) = match r0 {
            0 => (0, 1),
            90 => (1, 0),
            180 => (0, -1),
            _ => (-1, 0),
        };
        (key.pos.ix + x * c + z * s, key.pos.iz - x * s + z * c)
    }

    #[test]
    fn slipping_wheels_make_odometry_drift_and_the_depth_images_repair_it() {
        let cam = DepthCamera::new(26);
        let start = (0..cam.scene.graph.len() as u32)
            .find(|&s| cam.scene.graph.key(s).horizon == 0)
            .unwrap();
        let spec = crate::ExplorationSpec {
            scene: &cam.scene,
            start,
            seed: 3,
            motion_noise: 0.2,
        };
        let mut ex = MapExplorer::default();
        let (rec, exp) = crate::run_exploration_of(&mut ex, &spec, &cam, 200).unwrap();
        // Odometry from the reported flags alone drifts: some reported moves did not happen.
        let reported = exp
            .actions
            .iter()
            .zip(&exp.success)
            .filter(|(a, ok)| **a == Action::MoveAhead && **ok)
            .count();
        let true_moves = rec
            .states
            .windows(2)
            .filter(|w| cam.scene.graph.key(w[0]).pos != cam.scene.graph.key(w[1]).pos)
            .count();
        assert!(
            reported > true_moves + 5,
            "{reported} reported moves, {true_moves} real ones"
        );
        // The explorer's own map does not: every cell it believes it stood in is one of
        // the room's free cells, and it still finds most objects.
        let free = free_cells(&cam);
        for x in -HALF..=HALF {
            for z in -HALF..=HALF {
                if ex.at(x, z).visited {
                    assert!(
                        free.contains(&world_cell(&cam, start, &ex, (x, z))),
                        "cell {x}, {z}"
                    );
                }
            }
        }
        assert!(
            rec.fraction_found() >= 0.8,
            "{}/{}",
            rec.objects_found,
            rec.objects_total
        );
    }

    #[test]
    fn the_map_explorer_finds_its_frame_and_its_map_matches_the_room() {
        for (id, rotation) in [(26u32, 45u16), (26, 90), (224, 135), (424, 180)] {
            let cam = DepthCamera::new(id);
            let start = (0..cam.scene.graph.len() as u32)
                .find(|&s| {
                    let k = cam.scene.graph.key(s);
                    k.horizon == 0 && k.rotation == rotation
                })
                .unwrap();
            let mut ex = MapExplorer::default();
            run_exploration(&mut ex, &cam.scene, &cam, start, 200, 0).unwrap();
            // The frame test on depth alone: a diagonal start heading is told apart.
            assert_eq!(
                ex.offset,
                Some((rotation % 90 != 0) as u8),
                "room {id} at {rotation}"
            );
            let free = free_cells(&cam);
            let (mut visited, mut visited_free, mut walls, mut walls_free) = (0, 0, 0, 0);
            for x in -HALF..=HALF {
                for z in -HALF..=HALF {
                    let c = ex.at(x, z);
                    let w = world_cell(&cam, start, &ex, (x, z));
                    if c.visited {
                        visited += 1;
                        visited_free += free.contains(&w) as usize;
                    } else if c.obstacle >= 8 && c.floor == 0 {
                        walls += 1;
                        walls_free += free.contains(&w) as usize;
                    }
                }
            }
            // Odometry: every cell it stood in is a free cell of the room.
            assert_eq!(visited_free, visited, "room {id} at {rotation}");
            // Cells it saw only obstacles in are (nearly all) cells the agent cannot stand in.
            assert!(
                walls > 20 && walls_free * 10 <= walls,
                "room {id}: {walls_free} of {walls} obstacle cells are free"
            );
        }
    }
}
