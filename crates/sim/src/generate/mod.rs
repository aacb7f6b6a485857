//! Procedural, deterministic generation of the 120 built-in rooms.
//!
//! Every room is drawn from a ChaCha8 stream seeded by its FloorPlan number, so the same
//! number always gives the same room, byte for byte. A room is built the way a person
//! furnishes one: pick a floor shape (rectangle, L shape, notch, pillar), put doors and
//! windows in the walls, stand the large furniture of its type along the walls and in the
//! middle, then put small objects on the furniture's surfaces. A placement that would
//! collide with earlier ones, block a door, or cut the walkable floor in two is refused
//! and retried elsewhere.
//!
//! This module holds the entry points and what every room type shares: the room shell
//! (floor shape, walls, lights, doors), the item and frame types, the placement
//! primitives, the palettes and the furnishings several room types use (windows,
//! paintings, tables, chairs, shelves, lamps, small objects). Each room type's own
//! furniture and objects are in `kitchen.rs`, `living_room.rs`, `bedroom.rs` and
//! `bathroom.rs`.

mod bathroom;
mod bedroom;
mod kitchen;
mod living_room;

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::layout::*;
use crate::types::{RoomType, SceneId, GRID_STEP};

/// Generate the built-in room of a scene.
pub fn generate(scene: SceneId) -> Layout {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6e61_766d_656d_0000 ^ scene.seed_key());
    let mut b = Builder::new(scene, &mut rng);
    match scene.room_type() {
        RoomType::Kitchen => b.furnish_kitchen(),
        RoomType::LivingRoom => b.furnish_living_room(),
        RoomType::Bedroom => b.furnish_bedroom(),
        RoomType::Bathroom => b.furnish_bathroom(),
    }
    b.finish()
}

// ----------------------------------------------------------------------------------------
// Local item description: parts in a frame where u runs along the item's width, v from its
// back (v = 0, against a wall) to its front, y up from its base.

#[derive(Clone, Copy)]
enum LocalShape {
    Box {
        u0: f32,
        u1: f32,
        v0: f32,
        v1: f32,
        y0: f32,
        y1: f32,
    },
    Cyl {
        u: f32,
        v: f32,
        r: f32,
        y0: f32,
        y1: f32,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum SurfaceKind {
    Counter,
    Table,
    Low,
    Shelf,
    Bed,
    Seat,
    Desk,
    Tank,
}

#[derive(Clone, Copy)]
struct LocalSurface {
    u0: f32,
    u1: f32,
    v0: f32,
    v1: f32,
    y: f32,
    kind: SurfaceKind,
}

struct Item {
    category: &'static str,
    w: f32,
    d: f32,
    parts: Vec<(LocalShape, Material)>,
    surfaces: Vec<LocalSurface>,
    blocks: bool,
}

impl Item {
    fn new(category: &'static str, w: f32, d: f32) -> Self {
        Item {
            category,
            w,
            d,
            parts: Vec::new(),
            surfaces: Vec::new(),
            blocks: true,
        }
    }
    #[allow(clippy::too_many_arguments)]
    fn boxed(mut self, u0: f32, u1: f32, v0: f32, v1: f32, y0: f32, y1: f32, m: Material) -> Self {
        self.parts.push((
            LocalShape::Box {
                u0,
                u1,
                v0,
                v1,
                y0,
                y1,
            },
            m,
        ));
        self
    }
    /// A box over the whole footprint.
    fn slab(self, y0: f32, y1: f32, m: Material) -> Self {
        let (w, d) = (self.w, self.d);
        self.boxed(0.0, w, 0.0, d, y0, y1, m)
    }
    fn cyl(mut self, u: f32, v: f32, r: f32, y0: f32, y1: f32, m: Material) -> Self {
        self.parts.push((LocalShape::Cyl { u, v, r, y0, y1 }, m));
        self
    }
    fn surface(mut self, inset: f32, y: f32, kind: SurfaceKind) -> Self {
        let (w, d) = (self.w, self.d);
        self.surfaces.push(LocalSurface {
            u0: inset,
            u1: w - inset,
            v0: inset,
            v1: d - inset,
            y,
            kind,
        });
        self
    }
    fn surface_at(mut self, u0: f32, u1: f32, v0: f32, v1: f32, y: f32, kind: SurfaceKind) -> Self {
        self.surfaces.push(LocalSurface {
            u0,
            u1,
            v0,
            v1,
            y,
            kind,
        });
        self
    }
    fn non_blocking(mut self) -> Self {
        self.blocks = false;
        self
    }
    fn height(&self) -> f32 {
        self.parts
            .iter()
            .map(|(s, _)| match *s {
                LocalShape::Box { y1, .. } | LocalShape::Cyl { y1, .. } => y1,
            })
            .fold(0.0, f32::max)
    }
}

/// Where an item stands: world origin of its local (u, v) = (0, 0), the world directions
/// of u and v, and the height of its base.
#[derive(Clone, Copy, Debug)]
struct Frame {
    origin: [f32; 2],
    t: [f32; 2],
    n: [f32; 2],
    y: f32,
}

impl Frame {
    fn point(&self, u: f32, v: f32) -> [f32; 2] {
        [
            self.origin[0] + self.t[0] * u + self.n[0] * v,
            self.origin[1] + self.t[1] * u + self.n[1] * v,
        ]
    }
    fn rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Rect {
        let a = self.point(u0, v0);
        let b = self.point(u1, v1);
        Rect::new(a[0], a[1], b[0], b[1])
    }
    fn shape(&self, s: LocalShape) -> Shape {
        match s {
            LocalShape::Box {
                u0,
                u1,
                v0,
                v1,
                y0,
                y1,
            } => {
                let r = self.rect(u0, u1, v0, v1);
                Shape::Box(Aabb {
                    min: [r.x0, self.y + y0, r.z0],
                    max: [r.x1, self.y + y1, r.z1],
                })
            }
            LocalShape::Cyl { u, v, r, y0, y1 } => {
                let c = self.point(u, v);
                Shape::Cylinder {
                    cx: c[0],
                    cz: c[1],
                    radius: r,
                    y0: self.y + y0,
                    y1: self.y + y1,
                }
            }
        }
    }
    /// The frame of an item whose local footprint is centred on (cu, cv) of this frame.
    fn sub(&self, cu: f32, cv: f32, w: f32, d: f32, y: f32) -> Frame {
        Frame {
            origin: self.point(cu - w * 0.5, cv - d * 0.5),
            t: self.t,
            n: self.n,
            y,
        }
    }
}

/// The four axis frames: the item's front faces +z, -z, +x or -x.
fn axis_frame(origin: [f32; 2], facing: usize, y: f32) -> Frame {
    let n = [[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]][facing % 4];
    // u runs to the item's right when looking at its front, as on a wall.
    let t = [n[1], -n[0]];
    Frame { origin, t, n, y }
}

struct PlacedSurface {
    frame: Frame,
    local: LocalSurface,
    taken: Vec<Rect>,
}

struct Builder<'r> {
    rng: &'r mut ChaCha8Rng,
    layout: Layout,
    walls: Vec<Wall>,
    /// Floor areas kept clear for doors.
    reserved: Vec<Rect>,
    surfaces: Vec<PlacedSurface>,
    /// World bounds of every part placed so far, for overlap tests.
    occupied: Vec<Aabb>,
    free_before: usize,
}

// ----------------------------------------------------------------------------------------
// Palettes.

fn jitter(rng: &mut ChaCha8Rng, c: [f32; 3], amount: f32) -> [f32; 3] {
    let k = 1.0 + rng.random_range(-amount..amount);
    [
        (c[0] * k + rng.random_range(-amount..amount) * 0.3).clamp(0.02, 1.0),
        (c[1] * k + rng.random_range(-amount..amount) * 0.3).clamp(0.02, 1.0),
        (c[2] * k + rng.random_range(-amount..amount) * 0.3).clamp(0.02, 1.0),
    ]
}

fn pick(rng: &mut ChaCha8Rng, colors: &[[f32; 3]]) -> [f32; 3] {
    let c = *colors.choose(rng).expect("palette is not empty");
    jitter(rng, c, 0.08)
}

const WALL_PAINTS: &[[f32; 3]] = &[
    [0.93, 0.90, 0.82],
    [0.85, 0.87, 0.88],
    [0.70, 0.80, 0.88],
    [0.76, 0.84, 0.72],
    [0.92, 0.84, 0.70],
    [0.95, 0.95, 0.93],
    [0.93, 0.88, 0.60],
    [0.90, 0.72, 0.65],
    [0.78, 0.74, 0.86],
];
const WOODS: &[[f32; 3]] = &[
    [0.55, 0.36, 0.20],
    [0.70, 0.52, 0.32],
    [0.40, 0.25, 0.14],
    [0.82, 0.66, 0.45],
    [0.30, 0.20, 0.13],
];
const FABRICS: &[[f32; 3]] = &[
    [0.30, 0.35, 0.55],
    [0.55, 0.25, 0.22],
    [0.45, 0.45, 0.42],
    [0.25, 0.42, 0.30],
    [0.70, 0.62, 0.48],
    [0.20, 0.20, 0.22],
    [0.60, 0.45, 0.60],
];
const BRIGHT: &[[f32; 3]] = &[
    [0.85, 0.15, 0.12],
    [0.15, 0.45, 0.80],
    [0.95, 0.75, 0.10],
    [0.20, 0.65, 0.25],
    [0.90, 0.45, 0.10],
    [0.55, 0.20, 0.65],
    [0.10, 0.70, 0.70],
    [0.95, 0.95, 0.95],
    [0.10, 0.10, 0.12],
];
const CERAMIC: [f32; 3] = [0.93, 0.93, 0.95];
const STEEL: [f32; 3] = [0.70, 0.72, 0.74];
const BLACK: [f32; 3] = [0.06, 0.06, 0.07];

impl<'r> Builder<'r> {
    fn new(scene: SceneId, rng: &'r mut ChaCha8Rng) -> Self {
        let rt = scene.room_type();
        // A random multiple of the grid step in [lo, hi]: room corners stay on the lattice.
        let q = |rng: &mut ChaCha8Rng, lo: f32, hi: f32| -> f32 {
            let a = (lo / GRID_STEP - 1e-3).ceil() as i32;
            let b = ((hi / GRID_STEP + 1e-3).floor() as i32).max(a);
            rng.random_range(a..=b) as f32 * GRID_STEP
        };
        let (w, d) = match rt {
            RoomType::Bathroom => (q(rng, 1.75, 2.75), q(rng, 2.0, 3.25)),
            RoomType::Kitchen => (q(rng, 3.0, 4.25), q(rng, 3.25, 4.5)),
            RoomType::Bedroom => (q(rng, 3.0, 4.25), q(rng, 3.25, 4.5)),
            RoomType::LivingRoom => (q(rng, 3.5, 4.75), q(rng, 4.0, 5.25)),
        };
        // AI2-THOR rooms sit around the origin with odd offsets; keep corners on the lattice.
        let x0 = q(rng, -3.0, -0.5);
        let z0 = q(rng, -3.0, -0.5);
        let main = Rect::new(x0, z0, x0 + w, z0 + d);
        let mut rects = vec![main];
        let shape_roll: f32 = rng.random();
        if shape_roll < 0.35 && rt != RoomType::Bathroom || shape_roll < 0.15 {
            // L shape: remove a corner block by keeping two rectangles.
            let cw = q(rng, w * 0.3, w * 0.45);
            let cd = q(rng, d * 0.3, d * 0.45);
            let corner = rng.random_range(0..4);
            let (ax, az) = [(false, false), (true, false), (false, true), (true, true)][corner];
            // Full-depth strip without the cut column, plus the remaining column part.
            let (sx0, sx1) = if ax {
                (x0, x0 + w - cw)
            } else {
                (x0 + cw, x0 + w)
            };
            let (cx0, cx1) = if ax {
                (x0 + w - cw, x0 + w)
            } else {
                (x0, x0 + cw)
            };
            let (cz0, cz1) = if az {
                (z0, z0 + d - cd)
            } else {
                (z0 + cd, z0 + d)
            };
            rects = vec![
                Rect::new(sx0, z0, sx1, z0 + d),
                Rect::new(cx0, cz0, cx1, cz1),
            ];
        } else if shape_roll < 0.5 && rt != RoomType::Bathroom {
            // A notch: a shallow alcove added on one side.
            let nw = q(rng, 1.0, w * 0.6);
            let nd = q(rng, 0.75, 1.25);
            let off = q(rng, 0.0, w - nw);
            let notch = if rng.random_bool(0.5) {
                Rect::new(x0 + off, z0 + d, x0 + off + nw, z0 + d + nd)
            } else {
                Rect::new(x0 + off, z0 - nd, x0 + off + nw, z0)
            };
            rects.push(notch);
        }
        let footprint = Footprint { rects };
        let walls = footprint.walls();
        let wall_height = q(rng, 2.5, 3.0);
        let paint = Material::new(pick(rng, WALL_PAINTS), Pattern::Paint);
        let accent = rng
            .random_bool(0.35)
            .then(|| rng.random_range(0..walls.len()));
        let accent_paint = Material::new(pick(rng, WALL_PAINTS), Pattern::Paint);
        let wall_list: Vec<(Wall, Material)> = walls
            .iter()
            .enumerate()
            .map(|(i, w)| {
                (
                    *w,
                    if Some(i) == accent {
                        accent_paint
                    } else {
                        paint
                    },
                )
            })
            .collect();
        let floor_material = match rt {
            RoomType::Bathroom => Material::new(
                pick(
                    rng,
                    &[[0.85, 0.85, 0.82], [0.55, 0.6, 0.65], [0.75, 0.68, 0.58]],
                ),
                Pattern::Tiles,
            )
            .scaled(2.5),
            RoomType::Kitchen if rng.random_bool(0.6) => Material::new(
                pick(
                    rng,
                    &[[0.8, 0.78, 0.72], [0.45, 0.45, 0.47], [0.7, 0.55, 0.42]],
                ),
                Pattern::Tiles,
            )
            .scaled(2.0),
            RoomType::Bedroom if rng.random_bool(0.4) => {
                Material::new(pick(rng, FABRICS), Pattern::Fabric).scaled(3.0)
            }
            _ => Material::new(pick(rng, WOODS), Pattern::Planks).scaled(1.0),
        };
        let ceiling_material = Material::new([0.5, 0.5, 0.49], Pattern::Plain);
        let layout = Layout {
            scene,
            footprint,
            wall_height,
            walls: wall_list,
            floor_material,
            ceiling_material,
            structure: Vec::new(),
            objects: Vec::new(),
            lights: Vec::new(),
            ambient: rng.random_range(0.36..0.48),
        };
        let mut b = Builder {
            rng,
            layout,
            walls,
            reserved: Vec::new(),
            surfaces: Vec::new(),
            occupied: Vec::new(),
            free_before: 0,
        };
        b.free_before = b.layout.free_positions().len();
        b.add_lights();
        b.add_doors();
        b
    }

    fn finish(self) -> Layout {
        self.layout
    }

    fn add_lights(&mut self) {
        let fb = self.layout.footprint.bounds();
        let n = if (fb.x1 - fb.x0) * (fb.z1 - fb.z0) > 18.0 {
            2
        } else {
            1
        };
        for k in 0..n {
            let (cx, cz) = fb.centre();
            let (dx, dz) = if n == 2 {
                let horiz = fb.x1 - fb.x0 > fb.z1 - fb.z0;
                let s = if k == 0 { -0.25 } else { 0.25 };
                if horiz {
                    ((fb.x1 - fb.x0) * s, 0.0)
                } else {
                    (0.0, (fb.z1 - fb.z0) * s)
                }
            } else {
                (
                    self.rng.random_range(-0.5..0.5),
                    self.rng.random_range(-0.5..0.5),
                )
            };
            let warm = self.rng.random_range(0.0..0.12);
            self.layout.lights.push(Light {
                position: [cx + dx, self.layout.wall_height - 0.45, cz + dz],
                intensity: self.rng.random_range(1.6..2.3),
                color: [1.0, 1.0 - warm * 0.5, 1.0 - warm],
            });
        }
    }

    /// Doors are structure (not objects): a panel flush with a wall and a clear floor area
    /// in front of it that no furniture may take.
    fn add_doors(&mut self) {
        let n =
            if self.layout.scene.room_type() == RoomType::LivingRoom && self.rng.random_bool(0.5) {
                2
            } else {
                1
            };
        let door_mat = Material::new(
            pick(
                self.rng,
                &[[0.92, 0.92, 0.9], [0.5, 0.33, 0.2], [0.35, 0.3, 0.28]],
            ),
            Pattern::Panels,
        )
        .scaled(1.0);
        for _ in 0..n {
            for _try in 0..20 {
                let wi = self.rng.random_range(0..self.walls.len());
                let wall = self.walls[wi];
                if wall.length() < 1.2 {
                    continue;
                }
                let s = self.rng.random_range(0.1..wall.length() - 1.0);
                let f = wall_frame(&wall, s, 0.0);
                let clear = f.rect(-0.05, 0.95, 0.0, 0.9);
                if self.reserved.iter().any(|r| r.overlaps(&clear, 0.0)) {
                    continue;
                }
                self.reserved.push(clear);
                let panel = f.shape(LocalShape::Box {
                    u0: 0.0,
                    u1: 0.9,
                    v0: 0.0,
                    v1: 0.03,
                    y0: 0.0,
                    y1: 2.05,
                });
                let bounds = panel.bounds();
                self.occupied.push(bounds);
                self.layout.structure.push(Part {
                    shape: panel,
                    material: door_mat,
                });
                // Frame around the door, slightly darker.
                let frame_mat =
                    Material::new(jitter(self.rng, [0.85, 0.85, 0.82], 0.05), Pattern::Plain);
                for (u0, u1, y0, y1) in [
                    (-0.06, 0.0, 0.0, 2.1),
                    (0.9, 0.96, 0.0, 2.1),
                    (-0.06, 0.96, 2.05, 2.1),
                ] {
                    let p = f.shape(LocalShape::Box {
                        u0,
                        u1,
                        v0: 0.0,
                        v1: 0.04,
                        y0,
                        y1,
                    });
                    self.layout.structure.push(Part {
                        shape: p,
                        material: frame_mat,
                    });
                }
                // A light switch next to the door, at AI2-THOR's usual height.
                let side = if self.rng.random_bool(0.5) {
                    -0.25
                } else {
                    1.1
                };
                if side > 0.0 && s + 1.2 > wall.length() || side < 0.0 && s < 0.3 {
                    break;
                }
                let sw = Item::new("LightSwitch", 0.08, 0.02)
                    .slab(0.0, 0.12, Material::new([0.96, 0.96, 0.94], Pattern::Plain))
                    .boxed(
                        0.025,
                        0.055,
                        0.02,
                        0.03,
                        0.04,
                        0.08,
                        Material::new([0.8, 0.8, 0.78], Pattern::Plain),
                    )
                    .non_blocking();
                let sf = wall_frame(&wall, s + side + 0.0, 1.2);
                self.commit(sw, sf);
                break;
            }
        }
    }

    // ------------------------------------------------------------------------------------
    // Placement primitives.

    fn overlaps_existing(&self, parts: &[Part], margin: f32) -> bool {
        parts.iter().any(|p| {
            let b = p.shape.bounds();
            self.occupied.iter().any(|o| {
                (0..3).all(|k| {
                    b.min[k] < o.max[k] + margin - 1e-4 && o.min[k] < b.max[k] + margin - 1e-4
                })
            })
        })
    }

    fn world_parts(item: &Item, f: &Frame) -> Vec<Part> {
        item.parts
            .iter()
            .map(|&(s, m)| Part {
                shape: f.shape(s),
                material: m,
            })
            .collect()
    }

    /// Try to place an item at a frame; on success it becomes an object (or several).
    fn try_place(&mut self, item: &Item, f: Frame, margin: f32) -> bool {
        let parts = Self::world_parts(item, &f);
        let fp = &self.layout.footprint;
        // The item must stand inside the room.
        let r = f.rect(0.0, item.w, 0.0, item.d);
        let inset = 0.01;
        if !(fp.contains(r.x0 + inset, r.z0 + inset)
            && fp.contains(r.x1 - inset, r.z0 + inset)
            && fp.contains(r.x0 + inset, r.z1 - inset)
            && fp.contains(r.x1 - inset, r.z1 - inset)
            && fp.contains((r.x0 + r.x1) * 0.5, (r.z0 + r.z1) * 0.5))
        {
            return false;
        }
        // Rectilinear footprints: also check the item's edges do not cross a wall notch.
        let steps = 6;
        for i in 0..=steps {
            let a = i as f32 / steps as f32;
            let x = r.x0 + inset + (r.x1 - r.x0 - 2.0 * inset) * a;
            let z = r.z0 + inset + (r.z1 - r.z0 - 2.0 * inset) * a;
            if !fp.contains(x, r.z0 + inset)
                || !fp.contains(x, r.z1 - inset)
                || !fp.contains(r.x0 + inset, z)
                || !fp.contains(r.x1 - inset, z)
            {
                return false;
            }
        }
        if self.overlaps_existing(&parts, margin) {
            return false;
        }
        if item.blocks && item.height() > 0.0 && self.reserved.iter().any(|c| c.overlaps(&r, 0.0)) {
            return false;
        }
        if item.blocks && !self.keeps_floor_connected(&parts) {
            return false;
        }
        self.commit_parts(item, f, parts);
        true
    }

    /// A blocking item may not cut the walkable floor: after it, the largest connected
    /// region must still hold most of the free positions.
    fn keeps_floor_connected(&mut self, parts: &[Part]) -> bool {
        let probe = ObjectInstance {
            id: u32::MAX,
            category: String::new(),
            position: [0.0; 3],
            parts: parts.to_vec(),
            blocks: true,
        };
        self.layout.objects.push(probe);
        let free = self.layout.free_positions();
        self.layout.objects.pop();
        let largest = largest_connected_region(&free).len();
        largest as f32 >= 0.9 * free.len() as f32
            && largest as f32 >= 0.35 * self.free_before as f32
    }

    fn commit(&mut self, item: Item, f: Frame) {
        let parts = Self::world_parts(&item, &f);
        self.commit_parts(&item, f, parts);
    }

    fn commit_parts(&mut self, item: &Item, f: Frame, parts: Vec<Part>) {
        for p in &parts {
            self.occupied.push(p.shape.bounds());
        }
        let id = self.layout.objects.len() as u32 + 1;
        let mut obj = ObjectInstance {
            id,
            category: item.category.to_string(),
            position: [0.0; 3],
            parts,
            blocks: item.blocks,
        };
        let b = obj.bounds();
        obj.position = [
            (b.min[0] + b.max[0]) * 0.5,
            (b.min[1] + b.max[1]) * 0.5,
            (b.min[2] + b.max[2]) * 0.5,
        ];
        self.layout.objects.push(obj);
        for s in &item.surfaces {
            self.surfaces.push(PlacedSurface {
                frame: f,
                local: *s,
                taken: Vec::new(),
            });
        }
    }

    /// Stand an item with its back against a random wall.
    fn against_wall(&mut self, item: &Item, tries: usize) -> Option<Frame> {
        for _ in 0..tries {
            let wall = *self.walls.choose(self.rng)?;
            if wall.length() < item.w + 0.02 {
                continue;
            }
            let s = self.rng.random_range(0.0..=(wall.length() - item.w));
            let s = (s / 0.05).round() * 0.05;
            let f = wall_frame(&wall, s, 0.0);
            if self.try_place(item, f, 0.02) {
                return Some(f);
            }
        }
        None
    }

    /// Stand an item in a corner-free spot in the middle of the room, facing any axis.
    fn in_middle(&mut self, item: &Item, tries: usize, wall_gap: f32) -> Option<Frame> {
        let fb = self.layout.footprint.bounds();
        for _ in 0..tries {
            let facing = self.rng.random_range(0..4);
            let x = self
                .rng
                .random_range(fb.x0 + wall_gap..(fb.x1 - wall_gap).max(fb.x0 + wall_gap + 0.01));
            let z = self
                .rng
                .random_range(fb.z0 + wall_gap..(fb.z1 - wall_gap).max(fb.z0 + wall_gap + 0.01));
            let probe = axis_frame([0.0, 0.0], facing, 0.0);
            let c = probe.point(item.w * 0.5, item.d * 0.5);
            let f = axis_frame([(x - c[0]), (z - c[1])], facing, 0.0);
            let r = f.rect(0.0, item.w, 0.0, item.d);
            let clear = Rect::new(
                r.x0 - wall_gap,
                r.z0 - wall_gap,
                r.x1 + wall_gap,
                r.z1 + wall_gap,
            );
            let fp = &self.layout.footprint;
            if !(fp.contains(clear.x0, clear.z0)
                && fp.contains(clear.x1, clear.z1)
                && fp.contains(clear.x0, clear.z1)
                && fp.contains(clear.x1, clear.z0))
            {
                continue;
            }
            if self.try_place(item, f, 0.02) {
                return Some(f);
            }
        }
        None
    }

    /// Put a small item on a random surface of the given kinds.
    fn on_surface(&mut self, item: &Item, kinds: &[SurfaceKind], tries: usize) -> bool {
        let candidates: Vec<usize> = (0..self.surfaces.len())
            .filter(|&i| kinds.contains(&self.surfaces[i].local.kind))
            .collect();
        if candidates.is_empty() {
            return false;
        }
        for _ in 0..tries {
            let si = *candidates.choose(self.rng).expect("non-empty");
            let s = &self.surfaces[si];
            let l = s.local;
            if l.u1 - l.u0 < item.w || l.v1 - l.v0 < item.d {
                continue;
            }
            let cu = self
                .rng
                .random_range(l.u0 + item.w * 0.5..=l.u1 - item.w * 0.5);
            let cv = self
                .rng
                .random_range(l.v0 + item.d * 0.5..=l.v1 - item.d * 0.5);
            let f = s.frame.sub(cu, cv, item.w, item.d, s.frame.y + l.y);
            let r = f.rect(0.0, item.w, 0.0, item.d);
            if s.taken.iter().any(|t| t.overlaps(&r, 0.03)) {
                continue;
            }
            let parts = Self::world_parts(item, &f);
            if self.overlaps_existing(&parts, 0.0) {
                continue;
            }
            self.surfaces[si].taken.push(r);
            self.commit_parts(item, f, parts);
            return true;
        }
        false
    }

    /// Hang a flat item on a wall at height y.
    fn on_wall(&mut self, item: &Item, y: f32, tries: usize) -> bool {
        for _ in 0..tries {
            let wall = *self.walls.choose(self.rng).expect("a room has walls");
            if wall.length() < item.w + 0.2 {
                continue;
            }
            let s = self.rng.random_range(0.1..=(wall.length() - item.w - 0.1));
            let f = wall_frame(&wall, s, y);
            let parts = Self::world_parts(item, &f);
            if self.overlaps_existing(&parts, 0.05) {
                continue;
            }
            self.commit_parts(item, f, parts);
            return true;
        }
        false
    }

    fn maybe(&mut self, p: f64) -> bool {
        self.rng.random_bool(p)
    }

    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        self.rng.random_range(lo..hi)
    }

    // ------------------------------------------------------------------------------------
    // Shared furnishings.

    fn add_windows(&mut self, n: usize) {
        for _ in 0..n {
            let w = self.range(0.8, 1.6);
            let glass = Material::new([0.75, 0.85, 0.95], Pattern::Glass).glowing(0.8);
            let frame = Material::new(jitter(self.rng, [0.9, 0.9, 0.88], 0.05), Pattern::Plain);
            let h = self.range(1.0, 1.3);
            let item = Item::new("Window", w, 0.05)
                .boxed(0.05, w - 0.05, 0.0, 0.02, 0.05, h - 0.05, glass)
                .boxed(0.0, w, 0.0, 0.05, 0.0, 0.05, frame)
                .boxed(0.0, w, 0.0, 0.05, h - 0.05, h, frame)
                .boxed(0.0, 0.05, 0.0, 0.05, 0.0, h, frame)
                .boxed(w - 0.05, w, 0.0, 0.05, 0.0, h, frame)
                .boxed(w * 0.5 - 0.02, w * 0.5 + 0.02, 0.0, 0.04, 0.0, h, frame)
                .non_blocking();
            let y = self.range(0.9, 1.1);
            let before = self.layout.objects.len();
            if self.on_wall(&item, y, 20) {
                // Daylight from the window.
                let o = &self.layout.objects[before];
                let b = o.bounds();
                let c = [
                    (b.min[0] + b.max[0]) * 0.5,
                    (b.min[1] + b.max[1]) * 0.5,
                    (b.min[2] + b.max[2]) * 0.5,
                ];
                let wall = self.walls.iter().find(|wl| {
                    let r = Rect::new(wl.a[0], wl.a[1], wl.b[0], wl.b[1]);
                    r.distance(c[0], c[2]) < 0.06
                });
                // One daylight source per room keeps per-pixel lighting cheap.
                let has_daylight = self.layout.lights.iter().any(|l| l.color[2] > l.color[0]);
                if let Some(wl) = wall.filter(|_| !has_daylight) {
                    self.layout.lights.push(Light {
                        position: [c[0] + wl.normal[0] * 0.6, c[1], c[2] + wl.normal[1] * 0.6],
                        intensity: 1.2,
                        color: [0.9, 0.95, 1.0],
                    });
                }
            }
        }
    }

    fn add_paintings(&mut self, n: usize) {
        for _ in 0..n {
            let w = self.range(0.4, 1.1);
            let h = self.range(0.35, 0.8);
            let canvas =
                Material::new(pick(self.rng, BRIGHT), Pattern::Canvas).scaled(self.range(1.5, 4.0));
            let frame = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.75, 0.6, 0.2],
                        [0.1, 0.1, 0.1],
                        [0.5, 0.33, 0.2],
                        [0.95, 0.95, 0.95],
                    ],
                ),
                Pattern::Plain,
            );
            let item = Item::new("Painting", w, 0.04)
                .boxed(0.0, w, 0.0, 0.04, 0.0, h, frame)
                .boxed(0.04, w - 0.04, 0.0, 0.045, 0.04, h - 0.04, canvas)
                .non_blocking();
            let y = self.range(1.2, 1.6);
            self.on_wall(&item, y, 20);
        }
    }

    fn add_garbage_cans(&mut self, p_first: f64, p_second: f64) {
        for p in [p_first, p_second] {
            if !self.maybe(p) {
                continue;
            }
            let r = self.range(0.13, 0.2);
            let h = self.range(0.35, 0.65);
            let mat = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.2, 0.2, 0.22],
                        [0.75, 0.75, 0.78],
                        [0.2, 0.45, 0.3],
                        [0.85, 0.85, 0.8],
                        [0.25, 0.35, 0.6],
                    ],
                ),
                Pattern::Metal,
            );
            let item = Item::new("GarbageCan", 2.0 * r, 2.0 * r)
                .cyl(r, r, r, 0.0, h, mat)
                .cyl(
                    r,
                    r,
                    r * 1.04,
                    h - 0.03,
                    h,
                    Material::new(BLACK, Pattern::Plain),
                );
            if self.against_wall(&item, 30).is_none() {
                self.in_middle(&item, 20, 0.3);
            }
        }
    }

    fn add_box(&mut self, p: f64, on: &[SurfaceKind]) {
        if !self.maybe(p) {
            return;
        }
        let (w, d, h) = (
            self.range(0.3, 0.55),
            self.range(0.25, 0.45),
            self.range(0.2, 0.4),
        );
        let mat = Material::new(
            jitter(self.rng, [0.66, 0.5, 0.32], 0.06),
            Pattern::Cardboard,
        )
        .scaled(2.0);
        let tape = Material::new([0.8, 0.72, 0.5], Pattern::Plain);
        let item = Item::new("Box", w, d).slab(0.0, h, mat).boxed(
            w * 0.45,
            w * 0.55,
            0.0,
            d,
            h,
            h + 0.005,
            tape,
        );
        if self.maybe(0.6)
            && (self.against_wall(&item, 30).is_some() || self.in_middle(&item, 20, 0.3).is_some())
        {
            return;
        }
        let small = Item::new("Box", w * 0.6, d * 0.6).slab(0.0, h * 0.6, mat);
        if !self.on_surface(&small, on, 30) {
            self.against_wall(&item, 30);
        }
    }

    fn add_bowls(&mut self, n: usize, on: &[SurfaceKind]) {
        for _ in 0..n {
            let r = self.range(0.07, 0.12);
            let h = self.range(0.05, 0.09);
            let mat = Material::new(
                pick(
                    self.rng,
                    &[
                        CERAMIC,
                        [0.85, 0.3, 0.2],
                        [0.2, 0.4, 0.75],
                        [0.9, 0.8, 0.4],
                        [0.3, 0.6, 0.35],
                    ],
                ),
                Pattern::Plain,
            );
            let inner = Material::new(jitter(self.rng, [0.95, 0.95, 0.92], 0.03), Pattern::Plain);
            let item = Item::new("Bowl", 2.0 * r, 2.0 * r)
                .cyl(r, r, r * 0.6, 0.0, h * 0.4, mat)
                .cyl(r, r, r, h * 0.4, h, mat)
                .cyl(r, r, r * 0.85, h - 0.005, h + 0.001, inner);
            self.on_surface(&item, on, 30);
        }
    }

    fn add_small_clutter(&mut self, names: &[&'static str], n: usize, on: &[SurfaceKind]) {
        for _ in 0..n {
            let name = *names.choose(self.rng).expect("names");
            let color = pick(self.rng, BRIGHT);
            let (w, d, h, pattern) = match name {
                "Mug" | "Cup" => (0.09, 0.09, 0.1, Pattern::Plain),
                "Apple" => (0.08, 0.08, 0.08, Pattern::Plain),
                "Plate" => (0.24, 0.24, 0.02, Pattern::Plain),
                "Pot" => (0.26, 0.26, 0.16, Pattern::Metal),
                "Pan" => (0.3, 0.3, 0.05, Pattern::Metal),
                "Bread" => (0.25, 0.12, 0.1, Pattern::Cardboard),
                "Kettle" => (0.18, 0.18, 0.22, Pattern::Metal),
                "Vase" => (0.12, 0.12, 0.3, Pattern::Plain),
                "Statue" => (0.12, 0.12, 0.3, Pattern::Marble),
                "RemoteControl" => (0.05, 0.17, 0.02, Pattern::Plain),
                "Newspaper" => (0.3, 0.22, 0.01, Pattern::Canvas),
                "CellPhone" => (0.07, 0.14, 0.01, Pattern::Screen),
                "Pen" | "Pencil" => (0.015, 0.14, 0.015, Pattern::Plain),
                "KeyChain" => (0.05, 0.06, 0.01, Pattern::Metal),
                "Candle" => (0.07, 0.07, 0.12, Pattern::Plain),
                "SprayBottle" => (0.08, 0.08, 0.24, Pattern::Plain),
                "TissueBox" => (0.22, 0.12, 0.1, Pattern::Cardboard),
                "Cloth" => (0.25, 0.25, 0.015, Pattern::Fabric),
                "HandTowel" => (0.3, 0.2, 0.03, Pattern::Fabric),
                "ScrubBrush" => (0.08, 0.18, 0.06, Pattern::Plain),
                "CreditCard" => (0.05, 0.08, 0.005, Pattern::Plain),
                "Watch" => (0.05, 0.05, 0.02, Pattern::Metal),
                _ => (0.1, 0.1, 0.1, Pattern::Plain),
            };
            let color = match name {
                "Pot" | "Pan" | "Kettle" => jitter(self.rng, [0.3, 0.3, 0.32], 0.2),
                "Apple" => jitter(self.rng, [0.8, 0.1, 0.08], 0.1),
                "Plate" => CERAMIC,
                "Bread" => [0.75, 0.55, 0.3],
                "Newspaper" => [0.85, 0.85, 0.8],
                "CellPhone" => BLACK,
                _ => color,
            };
            let m = Material::new(color, pattern).scaled(4.0);
            let round = matches!(
                name,
                "Mug"
                    | "Cup"
                    | "Apple"
                    | "Plate"
                    | "Pot"
                    | "Pan"
                    | "Kettle"
                    | "Vase"
                    | "Candle"
                    | "SprayBottle"
            );
            let item = if round {
                Item::new(name, w, d).cyl(w * 0.5, d * 0.5, w * 0.5, 0.0, h, m)
            } else {
                Item::new(name, w, d).slab(0.0, h, m)
            }
            .non_blocking();
            self.on_surface(&item, on, 20);
        }
    }

    fn make_table(&mut self, category: &'static str, w: f32, d: f32, h: f32) -> Item {
        let wood = Material::new(pick(self.rng, WOODS), Pattern::Wood).scaled(2.0);
        let leg = 0.05;
        Item::new(category, w, d)
            .boxed(0.0, w, 0.0, d, h - 0.04, h, wood)
            .boxed(0.03, 0.03 + leg, 0.03, 0.03 + leg, 0.0, h - 0.04, wood)
            .boxed(
                w - 0.03 - leg,
                w - 0.03,
                0.03,
                0.03 + leg,
                0.0,
                h - 0.04,
                wood,
            )
            .boxed(
                0.03,
                0.03 + leg,
                d - 0.03 - leg,
                d - 0.03,
                0.0,
                h - 0.04,
                wood,
            )
            .boxed(
                w - 0.03 - leg,
                w - 0.03,
                d - 0.03 - leg,
                d - 0.03,
                0.0,
                h - 0.04,
                wood,
            )
            .surface(0.04, h, SurfaceKind::Table)
    }

    fn make_chair(&mut self, mat: Material) -> Item {
        let s = 0.44;
        Item::new("Chair", s, s)
            .boxed(0.0, s, 0.0, s, 0.42, 0.46, mat)
            .boxed(0.0, s, 0.0, 0.05, 0.46, 0.92, mat)
            .boxed(0.02, 0.06, 0.02, 0.06, 0.0, 0.42, mat)
            .boxed(s - 0.06, s - 0.02, 0.02, 0.06, 0.0, 0.42, mat)
            .boxed(0.02, 0.06, s - 0.06, s - 0.02, 0.0, 0.42, mat)
            .boxed(s - 0.06, s - 0.02, s - 0.06, s - 0.02, 0.0, 0.42, mat)
    }

    /// Chairs pulled up to the sides of a placed table.
    fn chairs_around(&mut self, table: Frame, w: f32, d: f32, n: usize) {
        let mat = Material::new(pick(self.rng, WOODS), Pattern::Wood).scaled(2.0);
        let chair = self.make_chair(mat);
        let mut slots = vec![
            // Chair centres in the table's frame.
            (w * 0.3, -0.3),
            (w * 0.7, -0.3),
            (w * 0.3, d + 0.3),
            (w * 0.7, d + 0.3),
            (-0.3, d * 0.5),
            (w + 0.3, d * 0.5),
        ];
        slots.shuffle(self.rng);
        let mut placed = 0;
        for (cu, cv) in slots {
            if placed >= n {
                break;
            }
            // Facing: the chair's front (its +v) looks towards the table centre.
            let c = table.point(cu, cv);
            let target = table.point(w * 0.5, d * 0.5);
            let (dx, dz) = (target[0] - c[0], target[1] - c[1]);
            let facing = if dx.abs() > dz.abs() {
                if dx > 0.0 {
                    1
                } else {
                    3
                }
            } else if dz > 0.0 {
                0
            } else {
                2
            };
            let probe = axis_frame([0.0, 0.0], facing, 0.0);
            let pc = probe.point(chair.w * 0.5, chair.d * 0.5);
            // The chair's front (+v) looks at the table, its back (v = 0) away from it.
            let f = axis_frame([c[0] - pc[0], c[1] - pc[1]], facing, 0.0);
            if self.try_place(&chair, f, 0.02) {
                placed += 1;
            }
        }
    }

    fn add_house_plant(&mut self, on_floor: bool, on: &[SurfaceKind]) -> bool {
        let pot_mat = Material::new(
            pick(
                self.rng,
                &[
                    [0.72, 0.38, 0.22],
                    [0.9, 0.9, 0.88],
                    [0.25, 0.25, 0.28],
                    [0.4, 0.5, 0.6],
                ],
            ),
            Pattern::Plain,
        );
        let leaves =
            Material::new(jitter(self.rng, [0.2, 0.5, 0.18], 0.15), Pattern::Leaves).scaled(6.0);
        let scale = if on_floor {
            self.range(1.0, 1.6)
        } else {
            self.range(0.5, 0.8)
        };
        let (pr, ph, lr, lh) = (0.13 * scale, 0.25 * scale, 0.22 * scale, 0.45 * scale);
        let w = 2.0 * lr;
        let item = Item::new("HousePlant", w, w)
            .cyl(lr, lr, pr, 0.0, ph, pot_mat)
            .cyl(lr, lr, lr * 0.7, ph, ph + lh * 0.3, leaves)
            .cyl(lr, lr, lr, ph + lh * 0.3, ph + lh * 0.8, leaves)
            .cyl(lr, lr, lr * 0.6, ph + lh * 0.8, ph + lh, leaves);
        if on_floor {
            self.against_wall(&item, 30).is_some() || self.in_middle(&item, 20, 0.3).is_some()
        } else {
            self.on_surface(&item, on, 30)
        }
    }

    fn make_lamp(&mut self, floor: bool) -> Item {
        let base = Material::new(
            pick(
                self.rng,
                &[
                    [0.2, 0.2, 0.2],
                    [0.75, 0.6, 0.3],
                    [0.85, 0.85, 0.85],
                    [0.5, 0.35, 0.2],
                ],
            ),
            Pattern::Metal,
        );
        let shade = Material::new(
            pick(
                self.rng,
                &[
                    [0.98, 0.93, 0.8],
                    [0.95, 0.95, 0.95],
                    [0.9, 0.8, 0.6],
                    [0.7, 0.8, 0.75],
                ],
            ),
            Pattern::Fabric,
        )
        .scaled(6.0)
        .glowing(0.6);
        let (h, r) = if floor {
            (self.range(1.4, 1.7), 0.2)
        } else {
            (self.range(0.35, 0.5), 0.12)
        };
        let w = 2.0 * r;
        let cat = if floor { "FloorLamp" } else { "Lamp" };
        Item::new(cat, w, w)
            .cyl(r, r, r * 0.55, 0.0, 0.03, base)
            .cyl(r, r, 0.015, 0.03, h * 0.7, base)
            .cyl(r, r, r, h * 0.62, h, shade)
    }

    fn add_pillows(&mut self, n: usize, on: &[SurfaceKind]) {
        for _ in 0..n {
            let w = self.range(0.35, 0.5);
            let mat = Material::new(
                pick(self.rng, FABRICS).map(|c| (c * 1.3).min(1.0)),
                Pattern::Fabric,
            )
            .scaled(5.0);
            let item = Item::new("Pillow", w, 0.14)
                .slab(0.0, w * 0.85, mat)
                .non_blocking();
            self.on_surface(&item, on, 30);
        }
    }

    fn make_laptop(&mut self) -> Item {
        let body = Material::new(
            pick(
                self.rng,
                &[[0.75, 0.76, 0.78], [0.12, 0.12, 0.13], [0.4, 0.42, 0.45]],
            ),
            Pattern::Metal,
        );
        let screen =
            Material::new(jitter(self.rng, [0.25, 0.45, 0.75], 0.2), Pattern::Screen).glowing(0.5);
        Item::new("Laptop", 0.34, 0.25)
            .boxed(0.0, 0.34, 0.0, 0.25, 0.0, 0.02, body)
            .boxed(0.0, 0.34, 0.0, 0.015, 0.02, 0.24, body)
            .boxed(0.015, 0.325, 0.015, 0.018, 0.035, 0.225, screen)
            .non_blocking()
    }

    fn add_shelf(&mut self, category: &'static str) -> bool {
        let w = self.range(0.7, 1.2);
        let h = self.range(1.2, 1.9);
        let d = 0.36;
        let wood = Material::new(pick(self.rng, WOODS), Pattern::Wood).scaled(2.0);
        let levels = ((h - 0.1) / 0.38).floor() as usize;
        let mut item = Item::new(category, w, d)
            .boxed(0.0, w, 0.0, 0.02, 0.0, h, wood)
            .boxed(0.0, 0.03, 0.0, d, 0.0, h, wood)
            .boxed(w - 0.03, w, 0.0, d, 0.0, h, wood)
            .boxed(0.0, w, 0.0, d, h - 0.03, h, wood);
        for k in 0..levels {
            let y = 0.05 + k as f32 * 0.38;
            item = item.boxed(0.03, w - 0.03, 0.02, d, y, y + 0.025, wood);
            if y + 0.025 + 0.3 < h - 0.03 {
                item = item.surface_at(
                    0.04,
                    w - 0.04,
                    0.03,
                    d - 0.02,
                    y + 0.025,
                    SurfaceKind::Shelf,
                );
            }
        }
        item.surfaces.push(LocalSurface {
            u0: 0.04,
            u1: w - 0.04,
            v0: 0.03,
            v1: d - 0.02,
            y: h,
            kind: SurfaceKind::Low,
        });
        self.against_wall(&item, 40).is_some()
    }
}

impl Item {
    fn non_blocking_named(mut self, category: &'static str) -> Self {
        self.category = category;
        self.blocks = false;
        self
    }
}

/// The frame of a wall: u runs along the wall from `a`, v into the room.
fn wall_frame(wall: &Wall, s: f32, y: f32) -> Frame {
    let len = wall.length();
    let t = [(wall.b[0] - wall.a[0]) / len, (wall.b[1] - wall.a[1]) / len];
    Frame {
        origin: [wall.a[0] + t[0] * s, wall.a[1] + t[1] * s],
        t,
        n: wall.normal,
        y,
    }
}

/// Every object category that occurs in the 120 built-in rooms, sorted.
pub fn builtin_categories() -> Vec<String> {
    let mut cats: Vec<String> = SceneId::all()
        .flat_map(|id| generate(id).objects.into_iter().map(|o| o.category))
        .collect();
    cats.sort();
    cats.dedup();
    cats
}
