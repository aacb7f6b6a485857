//! Procedural, deterministic generation of the 120 built-in rooms.
//!
//! Every room is drawn from a ChaCha8 stream seeded by its FloorPlan number, so the same
//! number always gives the same room, byte for byte. A room is built the way a person
//! furnishes one: pick a floor shape (rectangle, L shape, notch, pillar), put doors and
//! windows in the walls, stand the large furniture of its type along the walls and in the
//! middle, then put small objects on the furniture's surfaces. A placement that would
//! collide with earlier ones, block a door, or cut the walkable floor in two is refused
//! and retried elsewhere.

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::layout::*;
use crate::types::{RoomType, SceneId, GRID_STEP};

/// Generate the built-in room of a scene.
pub fn generate(scene: SceneId) -> Layout {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6e61_766d_656d_0000 ^ scene.number as u64);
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

    fn add_books(&mut self, n: usize, on: &[SurfaceKind]) {
        for _ in 0..n {
            let cover = Material::new(pick(self.rng, BRIGHT), Pattern::Plain);
            let pages = Material::new([0.95, 0.93, 0.85], Pattern::Plain);
            let item = if self.maybe(0.5) {
                // Lying flat.
                let (w, d, h) = (
                    self.range(0.15, 0.24),
                    self.range(0.2, 0.3),
                    self.range(0.02, 0.05),
                );
                Item::new("Book", w, d).slab(0.0, h, cover).boxed(
                    0.01,
                    w,
                    0.01,
                    d - 0.01,
                    0.003,
                    h - 0.003,
                    pages,
                )
            } else {
                // Standing, spine out.
                let (w, d, h) = (
                    self.range(0.03, 0.06),
                    self.range(0.15, 0.22),
                    self.range(0.2, 0.3),
                );
                Item::new("Book", w, d).slab(0.0, h, cover)
            }
            .non_blocking();
            self.on_surface(&item, on, 30);
        }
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

    // ------------------------------------------------------------------------------------
    // Room types.

    fn furnish_kitchen(&mut self) {
        let cabinet_mat = Material::new(
            pick(
                self.rng,
                &[
                    [0.95, 0.95, 0.93],
                    [0.55, 0.38, 0.22],
                    [0.3, 0.35, 0.42],
                    [0.75, 0.62, 0.45],
                    [0.45, 0.55, 0.5],
                ],
            ),
            Pattern::Panels,
        )
        .scaled(1.6);
        let top_mat = Material::new(
            pick(
                self.rng,
                &[
                    [0.2, 0.2, 0.22],
                    [0.85, 0.84, 0.8],
                    [0.55, 0.5, 0.45],
                    [0.35, 0.28, 0.25],
                ],
            ),
            Pattern::Marble,
        )
        .scaled(1.5);
        // Fridge first: it is the tallest thing and wants a wall.
        if self.maybe(0.95) {
            let w = self.range(0.7, 0.9);
            let h = self.range(1.7, 1.95);
            let body = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.95, 0.95, 0.95],
                        STEEL,
                        [0.15, 0.15, 0.16],
                        [0.85, 0.9, 0.95],
                    ],
                ),
                Pattern::Metal,
            )
            .scaled(0.5);
            let handle = Material::new([0.5, 0.5, 0.52], Pattern::Metal);
            let split = h * 0.62;
            let fridge = Item::new("Fridge", w, 0.72)
                .boxed(0.0, w, 0.0, 0.7, 0.0, h, body)
                .boxed(0.02, w - 0.02, 0.7, 0.72, 0.02, split - 0.01, body)
                .boxed(0.02, w - 0.02, 0.7, 0.72, split + 0.01, h - 0.02, body)
                .boxed(
                    w - 0.1,
                    w - 0.07,
                    0.72,
                    0.75,
                    split - 0.45,
                    split - 0.1,
                    handle,
                )
                .boxed(
                    w - 0.1,
                    w - 0.07,
                    0.72,
                    0.75,
                    split + 0.1,
                    split + 0.4,
                    handle,
                );
            self.against_wall(&fridge, 60);
        }
        // Counter runs along one to three walls.
        let runs = self.rng.random_range(1..=3);
        let mut counter_frames = Vec::new();
        for _ in 0..runs {
            let w = self.range(1.2, 3.0);
            let item = Item::new("CounterTop", w, 0.62)
                .boxed(0.0, w, 0.0, 0.62, 0.86, 0.9, top_mat)
                .surface_at(0.03, w - 0.03, 0.05, 0.58, 0.9, SurfaceKind::Counter);
            let cabinet =
                Item::new("Cabinet", w, 0.58).boxed(0.0, w, 0.0, 0.58, 0.0, 0.86, cabinet_mat);
            // Place the cabinet body as the blocking item, then the top on it.
            if let Some(f) = self.against_wall(&cabinet, 40) {
                self.commit(item, f);
                counter_frames.push((f, w));
                if self.maybe(0.6) {
                    let upper = Item::new("Cabinet", w, 0.35)
                        .boxed(0.0, w, 0.0, 0.35, 1.45, 2.15, cabinet_mat)
                        .non_blocking();
                    let parts = Self::world_parts(&upper, &f);
                    if !self.overlaps_existing(&parts, 0.0) {
                        self.commit_parts(&upper, f, parts);
                    }
                }
            }
        }
        // An island in bigger kitchens.
        let fb = self.layout.footprint.bounds();
        if (fb.x1 - fb.x0) * (fb.z1 - fb.z0) > 15.0 && self.maybe(0.5) {
            let w = self.range(1.0, 1.8);
            let island = Item::new("CounterTop", w, 0.8)
                .boxed(0.05, w - 0.05, 0.05, 0.75, 0.0, 0.86, cabinet_mat)
                .boxed(0.0, w, 0.0, 0.8, 0.86, 0.9, top_mat)
                .surface_at(0.03, w - 0.03, 0.03, 0.77, 0.9, SurfaceKind::Counter);
            self.in_middle(&island, 40, 0.75);
        }
        // A dining table with chairs when there is room.
        if self.maybe(0.6) {
            let (w, d) = (self.range(0.9, 1.5), self.range(0.7, 0.95));
            let table = self.make_table("DiningTable", w, d, 0.76);
            if let Some(f) = self.in_middle(&table, 40, 0.6) {
                let n = self.rng.random_range(1..=4);
                self.chairs_around(f, w, d, n);
            }
        }
        if self.maybe(0.4) {
            self.add_shelf("ShelvingUnit");
        }
        // Sink and stove on the counter.
        let metal = Material::new(STEEL, Pattern::Metal);
        let sink = Item::new("Sink", 0.55, 0.42)
            .boxed(0.0, 0.55, 0.0, 0.42, 0.0, 0.012, metal)
            .boxed(
                0.05,
                0.5,
                0.05,
                0.37,
                0.012,
                0.014,
                Material::new([0.45, 0.46, 0.48], Pattern::Metal),
            )
            .cyl(0.275, 0.04, 0.02, 0.0, 0.3, metal)
            .non_blocking();
        self.on_surface(&sink, &[SurfaceKind::Counter], 30);
        let stove = Item::new("StoveBurner", 0.6, 0.52)
            .boxed(
                0.0,
                0.6,
                0.0,
                0.52,
                0.0,
                0.015,
                Material::new(BLACK, Pattern::Screen),
            )
            .cyl(
                0.15,
                0.14,
                0.09,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .cyl(
                0.45,
                0.14,
                0.09,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .cyl(
                0.15,
                0.38,
                0.07,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .cyl(
                0.45,
                0.38,
                0.07,
                0.015,
                0.03,
                Material::new([0.25, 0.25, 0.25], Pattern::Metal),
            )
            .non_blocking();
        self.on_surface(&stove, &[SurfaceKind::Counter], 30);
        // Appliances: each target appears in most kitchens.
        if self.maybe(0.9) {
            let body = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.92, 0.92, 0.92],
                        [0.15, 0.15, 0.16],
                        STEEL,
                        [0.6, 0.1, 0.1],
                    ],
                ),
                Pattern::Metal,
            );
            let window = Material::new([0.08, 0.09, 0.1], Pattern::Screen);
            let panel = Material::new([0.3, 0.3, 0.32], Pattern::Plain);
            let (w, d, h) = (self.range(0.45, 0.55), 0.38, self.range(0.27, 0.33));
            let mw = Item::new("Microwave", w, d)
                .boxed(0.0, w, 0.0, d, 0.0, h, body)
                .boxed(0.03, w * 0.72, d, d + 0.01, 0.04, h - 0.04, window)
                .boxed(w * 0.76, w - 0.03, d, d + 0.01, 0.04, h - 0.04, panel)
                .non_blocking();
            if !self.on_surface(&mw, &[SurfaceKind::Counter], 30) {
                self.on_surface(&mw, &[SurfaceKind::Table], 20);
            }
        }
        if self.maybe(0.9) {
            let body = Material::new(
                pick(
                    self.rng,
                    &[
                        [0.8, 0.1, 0.1],
                        STEEL,
                        [0.95, 0.95, 0.9],
                        [0.2, 0.2, 0.22],
                        [0.3, 0.55, 0.75],
                    ],
                ),
                Pattern::Metal,
            );
            let toaster = Item::new("Toaster", 0.28, 0.18)
                .boxed(0.0, 0.28, 0.0, 0.18, 0.0, 0.2, body)
                .boxed(
                    0.05,
                    0.23,
                    0.04,
                    0.07,
                    0.2,
                    0.205,
                    Material::new(BLACK, Pattern::Plain),
                )
                .boxed(
                    0.05,
                    0.23,
                    0.11,
                    0.14,
                    0.2,
                    0.205,
                    Material::new(BLACK, Pattern::Plain),
                )
                .non_blocking();
            self.on_surface(&toaster, &[SurfaceKind::Counter, SurfaceKind::Table], 30);
        }
        if self.maybe(0.9) {
            let body = Material::new(
                pick(
                    self.rng,
                    &[[0.12, 0.12, 0.13], [0.9, 0.9, 0.9], [0.7, 0.2, 0.15]],
                ),
                Pattern::Plain,
            );
            let carafe = Material::new([0.25, 0.15, 0.08], Pattern::Glass);
            let cm = Item::new("CoffeeMaker", 0.22, 0.26)
                .boxed(0.0, 0.22, 0.0, 0.26, 0.0, 0.05, body)
                .boxed(0.0, 0.22, 0.0, 0.1, 0.05, 0.38, body)
                .boxed(0.0, 0.22, 0.0, 0.26, 0.32, 0.38, body)
                .cyl(0.11, 0.18, 0.07, 0.05, 0.2, carafe)
                .non_blocking();
            if !self.on_surface(&cm, &[SurfaceKind::Counter], 30) {
                self.on_surface(&cm, &[SurfaceKind::Table, SurfaceKind::Shelf], 30);
            }
        }
        self.add_garbage_cans(0.9, 0.2);
        self.add_box(0.8, &[SurfaceKind::Counter, SurfaceKind::Table]);
        let bowls = self.rng.random_range(1..=3);
        if self.maybe(0.9) {
            self.add_bowls(bowls, &[SurfaceKind::Counter, SurfaceKind::Table]);
        }
        self.add_small_clutter(
            &[
                "Mug", "Apple", "Plate", "Pot", "Pan", "Bread", "Kettle", "Cup",
            ],
            6,
            &[SurfaceKind::Counter, SurfaceKind::Table],
        );
        let nw = self.rng.random_range(0..=2);
        self.add_windows(nw);
        if self.maybe(0.3) {
            self.add_paintings(1);
        }
        let _ = counter_frames;
    }

    fn furnish_living_room(&mut self) {
        let fabric = Material::new(pick(self.rng, FABRICS), Pattern::Fabric).scaled(4.0);
        // Sofa against a wall or floating, facing into the room.
        let sw = self.range(1.7, 2.4);
        let sofa = Item::new("Sofa", sw, 0.9)
            .boxed(0.0, sw, 0.0, 0.9, 0.0, 0.42, fabric)
            .boxed(0.0, sw, 0.0, 0.22, 0.42, 0.85, fabric)
            .boxed(0.0, 0.2, 0.22, 0.9, 0.42, 0.62, fabric)
            .boxed(sw - 0.2, sw, 0.22, 0.9, 0.42, 0.62, fabric)
            .surface_at(0.25, sw - 0.25, 0.24, 0.5, 0.42, SurfaceKind::Seat);
        let sofa_frame = self
            .against_wall(&sofa, 60)
            .or_else(|| self.in_middle(&sofa, 40, 0.6));
        // The TV faces the sofa from the opposite side when possible.
        let tv_w = self.range(0.8, 1.3);
        let tv_h = tv_w * 0.58;
        let stand_w = tv_w + self.range(0.2, 0.6);
        let stand = Item::new("TVStand", stand_w, 0.45)
            .boxed(
                0.0,
                stand_w,
                0.0,
                0.45,
                0.0,
                0.5,
                Material::new(pick(self.rng, WOODS), Pattern::Wood).scaled(2.0),
            )
            .surface_at(0.05, stand_w - 0.05, 0.05, 0.4, 0.5, SurfaceKind::Low);
        let tv = Item::new("Television", tv_w, 0.1)
            .boxed(
                0.0,
                tv_w,
                0.0,
                0.06,
                0.1,
                0.1 + tv_h,
                Material::new(BLACK, Pattern::Plain),
            )
            .boxed(
                0.03,
                tv_w - 0.03,
                0.06,
                0.065,
                0.13,
                0.07 + tv_h,
                Material::new(jitter(self.rng, [0.1, 0.14, 0.2], 0.3), Pattern::Screen)
                    .glowing(0.25),
            )
            .boxed(
                tv_w * 0.4,
                tv_w * 0.6,
                0.0,
                0.1,
                0.0,
                0.1,
                Material::new(BLACK, Pattern::Plain),
            )
            .non_blocking();
        let tv_target = self.maybe(0.92);
        let mut stand_frame = None;
        if let Some(sf) = sofa_frame {
            // Try the wall that the sofa looks at.
            let look = sf.n;
            let centre = sf.point(sw * 0.5, 0.45);
            for _ in 0..40 {
                let Some(wall) = self
                    .walls
                    .iter()
                    .filter(|w| w.normal[0] * look[0] + w.normal[1] * look[1] < -0.5)
                    .copied()
                    .collect::<Vec<_>>()
                    .choose(self.rng)
                    .copied()
                else {
                    break;
                };
                if wall.length() < stand_w + 0.05 {
                    continue;
                }
                // Centre the stand opposite the sofa if it fits, else anywhere on that wall.
                let along = [wall.b[0] - wall.a[0], wall.b[1] - wall.a[1]];
                let len = wall.length();
                let proj =
                    ((centre[0] - wall.a[0]) * along[0] + (centre[1] - wall.a[1]) * along[1]) / len;
                let s = (proj - stand_w * 0.5 + self.range(-0.3, 0.3)).clamp(0.0, len - stand_w);
                let f = wall_frame(&wall, s, 0.0);
                if self.try_place(&stand, f, 0.02) {
                    stand_frame = Some(f);
                    break;
                }
            }
        }
        if stand_frame.is_none() {
            stand_frame = self.against_wall(&stand, 40);
        }
        if tv_target {
            if let Some(f) = stand_frame {
                let tf = f.sub(stand_w * 0.5, 0.2, tv_w, 0.1, 0.5);
                self.commit(tv, tf);
                if let Some(last) = self.surfaces.last_mut() {
                    last.taken.push(tf.rect(0.0, tv_w, 0.0, 0.1));
                }
            } else {
                self.on_wall(&tv, 1.0, 20);
            }
        }
        // Coffee table between sofa and TV.
        let (ctw, ctd) = (self.range(0.8, 1.3), self.range(0.45, 0.65));
        let ct = self.make_table("CoffeeTable", ctw, ctd, 0.42);
        let mut ct_placed = false;
        if let Some(sf) = sofa_frame {
            for dv in [1.35, 1.45, 1.6] {
                let f = sf.sub(sw * 0.5, dv, ctw, ctd, 0.0);
                if self.try_place(&ct, f, 0.02) {
                    ct_placed = true;
                    break;
                }
            }
        }
        if !ct_placed {
            self.in_middle(&ct, 30, 0.6);
        }
        // Armchairs.
        let n_arm = self.rng.random_range(0..=2);
        for _ in 0..n_arm {
            let fab = Material::new(pick(self.rng, FABRICS), Pattern::Fabric).scaled(4.0);
            let aw = self.range(0.75, 0.95);
            let arm = Item::new("ArmChair", aw, 0.85)
                .boxed(0.0, aw, 0.0, 0.85, 0.0, 0.42, fab)
                .boxed(0.0, aw, 0.0, 0.2, 0.42, 0.9, fab)
                .boxed(0.0, 0.15, 0.2, 0.85, 0.42, 0.62, fab)
                .boxed(aw - 0.15, aw, 0.2, 0.85, 0.42, 0.62, fab)
                .surface_at(0.17, aw - 0.17, 0.22, 0.5, 0.42, SurfaceKind::Seat);
            if self.against_wall(&arm, 30).is_none() {
                self.in_middle(&arm, 20, 0.6);
            }
        }
        let n_shelves = self.rng.random_range(1..=2);
        for _ in 0..n_shelves {
            self.add_shelf("Shelf");
        }
        if self.maybe(0.6) {
            let (w, d) = (self.range(0.9, 1.4), self.range(0.7, 0.9));
            let table = self.make_table("DiningTable", w, d, 0.76);
            if let Some(f) = self.in_middle(&table, 40, 0.7) {
                let n = self.rng.random_range(1..=4);
                self.chairs_around(f, w, d, n);
            }
        }
        // Side tables with lamps.
        let n_side = self.rng.random_range(1..=2);
        for _ in 0..n_side {
            let st = self.make_table("SideTable", 0.5, 0.45, 0.55);
            if self.against_wall(&st, 30).is_some() && self.maybe(0.7) {
                let lamp = self.make_lamp(false);
                self.on_surface(
                    &lamp.non_blocking_named("DeskLamp"),
                    &[SurfaceKind::Table],
                    10,
                );
            }
        }
        if self.maybe(0.5) {
            let fl = self.make_lamp(true);
            self.against_wall(&fl, 30);
        }
        // Targets.
        let n_pillows = if self.maybe(0.9) {
            self.rng.random_range(1..=4)
        } else {
            0
        };
        self.add_pillows(n_pillows, &[SurfaceKind::Seat]);
        if self.maybe(0.88) {
            let lap = self.make_laptop();
            self.on_surface(
                &lap,
                &[SurfaceKind::Table, SurfaceKind::Low, SurfaceKind::Seat],
                30,
            );
        }
        self.add_garbage_cans(0.85, 0.15);
        self.add_box(
            0.85,
            &[SurfaceKind::Table, SurfaceKind::Low, SurfaceKind::Shelf],
        );
        if self.maybe(0.88) {
            let n = self.rng.random_range(1..=2);
            self.add_bowls(
                n,
                &[SurfaceKind::Table, SurfaceKind::Low, SurfaceKind::Shelf],
            );
        }
        if self.maybe(0.6) {
            self.add_house_plant(true, &[]);
        }
        if self.maybe(0.5) {
            let rug = Item::new("Rug", self.range(1.5, 2.5), self.range(1.2, 1.8)).non_blocking();
            let m = Material::new(pick(self.rng, FABRICS), Pattern::Fabric).scaled(2.0);
            let rug = rug.slab(0.0, 0.006, m);
            self.in_middle(&rug, 20, 0.3);
        }
        self.add_small_clutter(
            &[
                "RemoteControl",
                "Vase",
                "Statue",
                "Newspaper",
                "KeyChain",
                "CreditCard",
                "Watch",
            ],
            6,
            &[
                SurfaceKind::Table,
                SurfaceKind::Low,
                SurfaceKind::Shelf,
                SurfaceKind::Seat,
            ],
        );
        let nw = self.rng.random_range(1..=3);
        self.add_windows(nw);
        let np = self.rng.random_range(0..=3);
        self.add_paintings(np);
    }

    fn furnish_bedroom(&mut self) {
        let wood = Material::new(pick(self.rng, WOODS), Pattern::Wood).scaled(2.0);
        let bw = self.range(1.2, 1.8);
        let bl = self.range(1.9, 2.1);
        let sheet =
            Material::new(jitter(self.rng, [0.95, 0.95, 0.93], 0.03), Pattern::Fabric).scaled(5.0);
        let blanket = Material::new(
            pick(self.rng, FABRICS).map(|c| (c * 1.2).min(1.0)),
            Pattern::Fabric,
        )
        .scaled(3.0);
        let bed = Item::new("Bed", bw, bl)
            .boxed(0.0, bw, 0.0, bl, 0.0, 0.3, wood)
            .boxed(0.0, bw, 0.0, 0.08, 0.0, self.range(0.9, 1.2), wood)
            .boxed(0.02, bw - 0.02, 0.08, bl - 0.02, 0.3, 0.52, sheet)
            .boxed(0.0, bw, bl * 0.35, bl, 0.52, 0.56, blanket)
            .surface_at(0.1, bw - 0.1, 0.1, 0.5, 0.52, SurfaceKind::Bed)
            .surface_at(0.1, bw - 0.1, bl * 0.4, bl - 0.1, 0.56, SurfaceKind::Bed);
        let bed_frame = self.against_wall(&bed, 80);
        // Nightstands beside the bed head.
        if let Some(bf) = bed_frame {
            for side in [-0.5, bw + 0.03] {
                if !self.maybe(0.8) {
                    continue;
                }
                let ns = Item::new("SideTable", 0.47, 0.42)
                    .boxed(0.0, 0.47, 0.0, 0.42, 0.0, 0.55, wood)
                    .surface(0.03, 0.55, SurfaceKind::Low);
                let f = bf.sub(side + 0.235, 0.21, 0.47, 0.42, 0.0);
                self.try_place(&ns, f, 0.0);
            }
        }
        if self.maybe(0.8) {
            let w = self.range(0.9, 1.5);
            let h = self.range(0.75, 1.0);
            let dresser = Item::new("Dresser", w, 0.5)
                .boxed(
                    0.0,
                    w,
                    0.0,
                    0.5,
                    0.0,
                    h,
                    Material::new(wood.color, Pattern::Panels).scaled(2.5),
                )
                .surface(0.04, h, SurfaceKind::Low);
            self.against_wall(&dresser, 40);
        }
        if self.maybe(0.6) {
            let w = self.range(1.0, 1.4);
            let desk = self.make_table("Desk", w, 0.6, 0.75);
            let desk = Item {
                surfaces: vec![LocalSurface {
                    u0: 0.04,
                    u1: w - 0.04,
                    v0: 0.04,
                    v1: 0.56,
                    y: 0.75,
                    kind: SurfaceKind::Desk,
                }],
                ..desk
            };
            if let Some(f) = self.against_wall(&desk, 40) {
                let chair = self.make_chair(wood);
                let cf = f.sub(w * 0.5, 0.9, chair.w, chair.d, 0.0);
                let cf = Frame {
                    origin: cf.point(chair.w, chair.d),
                    t: [-cf.t[0], -cf.t[1]],
                    n: [-cf.n[0], -cf.n[1]],
                    y: 0.0,
                };
                self.try_place(&chair, cf, 0.02);
            }
        }
        if self.maybe(0.5) {
            self.add_shelf("Shelf");
        }
        let surfaces_all = [
            SurfaceKind::Low,
            SurfaceKind::Desk,
            SurfaceKind::Shelf,
            SurfaceKind::Table,
        ];
        // Targets: HousePlant, Lamp, Book, AlarmClock.
        if self.maybe(0.88) {
            let floor = self.maybe(0.5);
            if !self.add_house_plant(
                floor,
                &[SurfaceKind::Low, SurfaceKind::Desk, SurfaceKind::Shelf],
            ) {
                self.add_house_plant(!floor, &[SurfaceKind::Low, SurfaceKind::Desk]);
            }
        }
        if self.maybe(0.92) {
            let n = self.rng.random_range(1..=2);
            for _ in 0..n {
                let lamp = self.make_lamp(false).non_blocking_named("Lamp");
                if !self.on_surface(&lamp, &[SurfaceKind::Low, SurfaceKind::Desk], 20) {
                    let fl = self.make_lamp(true).non_blocking_named("Lamp");
                    let fl = Item { blocks: true, ..fl };
                    self.against_wall(&fl, 30);
                }
            }
        }
        if self.maybe(0.9) {
            let n = self.rng.random_range(1..=5);
            self.add_books(
                n,
                &[
                    SurfaceKind::Low,
                    SurfaceKind::Desk,
                    SurfaceKind::Shelf,
                    SurfaceKind::Bed,
                ],
            );
        }
        if self.maybe(0.88) {
            let body = Material::new(pick(self.rng, BRIGHT), Pattern::Plain);
            let face = Material::new([0.9, 0.25, 0.15], Pattern::Screen).glowing(0.5);
            let clock = Item::new("AlarmClock", 0.15, 0.08)
                .boxed(0.0, 0.15, 0.0, 0.08, 0.0, 0.1, body)
                .boxed(0.02, 0.13, 0.08, 0.085, 0.02, 0.08, face)
                .non_blocking();
            self.on_surface(
                &clock,
                &[SurfaceKind::Low, SurfaceKind::Desk, SurfaceKind::Shelf],
                30,
            );
        }
        self.add_pillows(2, &[SurfaceKind::Bed]);
        if self.maybe(0.5) {
            let lap = self.make_laptop();
            self.on_surface(&lap, &[SurfaceKind::Desk, SurfaceKind::Bed], 20);
        }
        self.add_garbage_cans(0.5, 0.0);
        self.add_box(0.3, &surfaces_all);
        self.add_small_clutter(
            &[
                "CellPhone",
                "Pen",
                "Pencil",
                "KeyChain",
                "CreditCard",
                "Mug",
                "Watch",
                "Statue",
            ],
            5,
            &surfaces_all,
        );
        if self.maybe(0.5) {
            let mirror = Item::new("Mirror", 0.6, 0.03)
                .slab(
                    0.0,
                    0.9,
                    Material::new([0.75, 0.8, 0.82], Pattern::Glass).glowing(0.2),
                )
                .non_blocking();
            self.on_wall(&mirror, 1.0, 20);
        }
        let nw = self.rng.random_range(1..=2);
        self.add_windows(nw);
        let np = self.rng.random_range(0..=2);
        self.add_paintings(np);
    }

    fn furnish_bathroom(&mut self) {
        let ceramic = Material::new(CERAMIC, Pattern::Plain);
        // Bathtub along a wall in most bathrooms.
        if self.maybe(0.7) {
            let l = self.range(1.4, 1.7);
            let tub = Item::new("Bathtub", l, 0.75)
                .boxed(0.0, l, 0.0, 0.75, 0.0, 0.55, ceramic)
                .boxed(
                    0.08,
                    l - 0.08,
                    0.08,
                    0.67,
                    0.55,
                    0.56,
                    Material::new([0.8, 0.85, 0.9], Pattern::Glass),
                )
                .surface_at(0.02, l - 0.02, 0.0, 0.07, 0.56, SurfaceKind::Tank);
            self.against_wall(&tub, 60);
        }
        // Toilet.
        let toilet = Item::new("Toilet", 0.42, 0.7)
            .boxed(0.04, 0.38, 0.18, 0.7, 0.0, 0.4, ceramic)
            .boxed(0.0, 0.42, 0.0, 0.2, 0.0, 0.8, ceramic)
            .boxed(
                0.03,
                0.39,
                0.2,
                0.68,
                0.4,
                0.43,
                Material::new([0.97, 0.97, 0.97], Pattern::Plain),
            )
            .surface_at(0.03, 0.39, 0.02, 0.18, 0.8, SurfaceKind::Tank);
        let toilet_frame = self.against_wall(&toilet, 60);
        // Sink: a vanity cabinet with a basin, or a pedestal.
        let vw = self.range(0.55, 1.0);
        let vanity_mat = Material::new(
            pick(
                self.rng,
                &[[0.95, 0.95, 0.93], [0.5, 0.33, 0.2], [0.3, 0.32, 0.35]],
            ),
            Pattern::Panels,
        )
        .scaled(1.6);
        let vanity = Item::new("Cabinet", vw, 0.5)
            .boxed(0.0, vw, 0.0, 0.5, 0.0, 0.8, vanity_mat)
            .boxed(
                0.0,
                vw,
                0.0,
                0.52,
                0.8,
                0.84,
                Material::new(
                    pick(self.rng, &[[0.9, 0.9, 0.88], [0.25, 0.25, 0.27]]),
                    Pattern::Marble,
                ),
            )
            .surface_at(0.03, vw - 0.03, 0.03, 0.12, 0.84, SurfaceKind::Counter)
            .surface_at(
                0.03,
                (vw * 0.5 - 0.24).max(0.03),
                0.12,
                0.49,
                0.84,
                SurfaceKind::Counter,
            )
            .surface_at(
                (vw * 0.5 + 0.24).min(vw - 0.03),
                vw - 0.03,
                0.12,
                0.49,
                0.84,
                SurfaceKind::Counter,
            );
        let vf = self.against_wall(&vanity, 60);
        if let Some(f) = vf {
            if self.maybe(0.95) {
                let sink = Item::new("Sink", 0.44, 0.36)
                    .boxed(0.0, 0.44, 0.0, 0.36, 0.0, 0.03, ceramic)
                    .boxed(
                        0.05,
                        0.39,
                        0.05,
                        0.31,
                        0.03,
                        0.032,
                        Material::new([0.75, 0.78, 0.82], Pattern::Plain),
                    )
                    .cyl(
                        0.22,
                        0.03,
                        0.015,
                        0.03,
                        0.2,
                        Material::new(STEEL, Pattern::Metal),
                    )
                    .non_blocking();
                let sf = f.sub(vw * 0.5, 0.31, 0.44, 0.36, 0.84);
                self.commit(sink, sf);
            }
            if self.maybe(0.8) {
                let mirror = Item::new("Mirror", (vw - 0.1).max(0.45), 0.03)
                    .slab(
                        0.0,
                        0.7,
                        Material::new([0.75, 0.8, 0.82], Pattern::Glass).glowing(0.2),
                    )
                    .non_blocking();
                let mf = f.sub(vw * 0.5, 0.015, mirror.w, 0.03, 1.15);
                let parts = Self::world_parts(&mirror, &mf);
                if !self.overlaps_existing(&parts, 0.0) {
                    self.commit_parts(&mirror, mf, parts);
                }
            }
        } else if self.maybe(0.9) {
            let pedestal = Item::new("Sink", 0.5, 0.42)
                .cyl(0.25, 0.15, 0.08, 0.0, 0.78, ceramic)
                .boxed(0.0, 0.5, 0.0, 0.42, 0.78, 0.86, ceramic)
                .boxed(
                    0.05,
                    0.45,
                    0.08,
                    0.38,
                    0.86,
                    0.862,
                    Material::new([0.75, 0.78, 0.82], Pattern::Plain),
                )
                .surface_at(0.02, 0.48, 0.01, 0.07, 0.86, SurfaceKind::Counter);
            self.against_wall(&pedestal, 40);
        }
        // Toilet paper: on a wall holder beside the toilet, on the tank, or on the floor.
        if self.maybe(0.9) {
            let paper = Material::new([0.98, 0.98, 0.96], Pattern::Fabric).scaled(8.0);
            let roll = Item::new("ToiletPaper", 0.12, 0.12)
                .cyl(0.06, 0.06, 0.06, 0.0, 0.11, paper)
                .non_blocking();
            let mut done = false;
            if let Some(tf) = toilet_frame {
                if self.maybe(0.6) {
                    let side = if self.maybe(0.5) { -0.22 } else { 0.64 };
                    let hf = tf.sub(side, 0.1, 0.12, 0.12, 0.65);
                    let parts = Self::world_parts(&roll, &hf);
                    if !self.overlaps_existing(&parts, 0.01)
                        && self
                            .layout
                            .footprint
                            .contains(hf.point(0.06, 0.06)[0], hf.point(0.06, 0.06)[1])
                    {
                        self.commit_parts(&roll, hf, parts);
                        done = true;
                    }
                }
            }
            if !done && !self.on_surface(&roll, &[SurfaceKind::Tank, SurfaceKind::Counter], 20) {
                self.against_wall(
                    &Item {
                        blocks: true,
                        ..roll
                    },
                    30,
                );
            }
        }
        if self.maybe(0.9) {
            let n = self.rng.random_range(1..=2);
            for _ in 0..n {
                let bottle = Material::new(pick(self.rng, BRIGHT), Pattern::Plain);
                let soap = Item::new("SoapBottle", 0.08, 0.08)
                    .cyl(0.04, 0.04, 0.035, 0.0, 0.15, bottle)
                    .cyl(
                        0.04,
                        0.04,
                        0.012,
                        0.15,
                        0.2,
                        Material::new([0.95, 0.95, 0.95], Pattern::Plain),
                    )
                    .non_blocking();
                self.on_surface(&soap, &[SurfaceKind::Counter, SurfaceKind::Tank], 30);
            }
        }
        if self.maybe(0.7) {
            let towel = Material::new(
                pick(self.rng, FABRICS).map(|c| (c * 1.4).min(1.0)),
                Pattern::Fabric,
            )
            .scaled(6.0);
            let holder = Item::new("TowelHolder", 0.5, 0.08)
                .boxed(
                    0.0,
                    0.5,
                    0.0,
                    0.08,
                    0.45,
                    0.47,
                    Material::new(STEEL, Pattern::Metal),
                )
                .boxed(0.05, 0.45, 0.03, 0.06, 0.0, 0.45, towel)
                .non_blocking();
            self.on_wall(&holder, 1.0, 20);
        }
        if self.maybe(0.5) {
            let mat = Material::new([0.15, 0.45, 0.7], Pattern::Fabric).scaled(5.0);
            let rug = Item::new("BathMat", 0.7, 0.45)
                .slab(0.0, 0.008, mat)
                .non_blocking();
            self.in_middle(&rug, 20, 0.1);
        }
        if self.maybe(0.4) {
            let plunger = Item::new("Plunger", 0.12, 0.12)
                .cyl(
                    0.06,
                    0.06,
                    0.06,
                    0.0,
                    0.07,
                    Material::new([0.6, 0.1, 0.1], Pattern::Plain),
                )
                .cyl(
                    0.06,
                    0.06,
                    0.012,
                    0.07,
                    0.45,
                    Material::new([0.5, 0.35, 0.2], Pattern::Wood),
                );
            self.against_wall(&plunger, 20);
        }
        self.add_garbage_cans(0.7, 0.0);
        self.add_small_clutter(
            &[
                "SprayBottle",
                "Candle",
                "TissueBox",
                "Cloth",
                "HandTowel",
                "ScrubBrush",
            ],
            4,
            &[SurfaceKind::Counter, SurfaceKind::Tank],
        );
        if self.maybe(0.4) {
            self.add_windows(1);
        }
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
