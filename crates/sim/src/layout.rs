//! The geometry of a room: floor footprint, walls, object instances made of parts,
//! materials and lights. A [`Layout`] is what the renderer draws and what the state
//! graph's collision test reads; it is produced by [`crate::generate()`].

use serde::{Deserialize, Serialize};

use crate::types::{GridPos, SceneId, GRID_STEP};

/// Clearance the agent's body needs around a grid position (AI2-THOR's agent radius is ~0.2 m).
pub const AGENT_RADIUS: f32 = 0.2;
/// Camera height above the floor in metres.
pub const CAMERA_HEIGHT: f32 = 1.5;

/// An axis-aligned rectangle on the floor, `x0 < x1`, `z0 < z1` in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Smallest x in metres.
    pub x0: f32,
    /// Smallest z in metres.
    pub z0: f32,
    /// Largest x in metres.
    pub x1: f32,
    /// Largest z in metres.
    pub z1: f32,
}

impl Rect {
    /// The rectangle between two corners in metres, in either order.
    pub fn new(x0: f32, z0: f32, x1: f32, z1: f32) -> Self {
        Rect {
            x0: x0.min(x1),
            z0: z0.min(z1),
            x1: x0.max(x1),
            z1: z0.max(z1),
        }
    }
    /// Whether the point (x, z) in metres is inside or on the edge.
    pub fn contains(&self, x: f32, z: f32) -> bool {
        x >= self.x0 && x <= self.x1 && z >= self.z0 && z <= self.z1
    }
    /// Euclidean distance from a point to the rectangle (0 inside).
    pub fn distance(&self, x: f32, z: f32) -> f32 {
        let dx = (self.x0 - x).max(0.0).max(x - self.x1);
        let dz = (self.z0 - z).max(0.0).max(z - self.z1);
        (dx * dx + dz * dz).sqrt()
    }
    /// Whether the two rectangles overlap once grown by `margin` metres (touching is not
    /// overlapping at margin 0).
    pub fn overlaps(&self, o: &Rect, margin: f32) -> bool {
        self.x0 < o.x1 + margin
            && o.x0 < self.x1 + margin
            && self.z0 < o.z1 + margin
            && o.z0 < self.z1 + margin
    }
    /// The centre point (x, z) in metres.
    pub fn centre(&self) -> (f32, f32) {
        ((self.x0 + self.x1) * 0.5, (self.z0 + self.z1) * 0.5)
    }
}

/// An axis-aligned box in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// The corner of smallest (x, y, z).
    pub min: [f32; 3],
    /// The corner of largest (x, y, z).
    pub max: [f32; 3],
}

impl Aabb {
    /// The box's footprint on the floor (its x and z extent).
    pub fn floor_rect(&self) -> Rect {
        Rect::new(self.min[0], self.min[2], self.max[0], self.max[2])
    }
}

/// A solid primitive. Cylinders are drawn as octagonal prisms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// An axis-aligned box.
    Box(Aabb),
    /// An upright cylinder (drawn as an octagonal prism).
    Cylinder {
        /// Centre x in metres.
        cx: f32,
        /// Centre z in metres.
        cz: f32,
        /// Radius in metres.
        radius: f32,
        /// Height of the bottom in metres.
        y0: f32,
        /// Height of the top in metres.
        y1: f32,
    },
}

impl Shape {
    /// The axis-aligned box that holds the shape.
    pub fn bounds(&self) -> Aabb {
        match *self {
            Shape::Box(b) => b,
            Shape::Cylinder {
                cx,
                cz,
                radius,
                y0,
                y1,
            } => Aabb {
                min: [cx - radius, y0, cz - radius],
                max: [cx + radius, y1, cz + radius],
            },
        }
    }
}

/// Surface patterns: a luminance texture the material colour is multiplied by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Pattern {
    /// Near-uniform, with faint noise.
    Plain,
    /// Wood grain rings.
    Wood,
    /// Four staggered boards per tile, with gaps and grain.
    Planks,
    /// Square tiles with dark grout.
    Tiles,
    /// A checkered weave with noise.
    Fabric,
    /// Noisy diagonal veins.
    Marble,
    /// Brushed streaks with a brightness gradient.
    Metal,
    /// One door per tile: a recessed panel with a handle.
    Panels,
    /// Painted wall: light noise.
    Paint,
    /// Blotchy foliage.
    Leaves,
    /// Fine corrugation stripes.
    Cardboard,
    /// A diagonal brightness gradient (screens).
    Screen,
    /// A brightness gradient with faint noise (windows).
    Glass,
    /// Large soft blotches.
    Canvas,
}

impl Pattern {
    /// Number of patterns.
    pub const COUNT: usize = 14;
}

/// How a surface looks: base colour (linear RGB 0-1), pattern, pattern scale (texture
/// repeats per metre) and emission (lamp shades, screens and windows glow a little).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Base colour, linear RGB in 0-1.
    pub color: [f32; 3],
    /// The luminance texture the colour is multiplied by.
    pub pattern: Pattern,
    /// Texture repeats per metre.
    pub scale: f32,
    /// Self-lit share of the colour (0: none).
    pub emission: f32,
}

impl Material {
    /// A material of this colour and pattern, scale 1, no emission.
    pub fn new(color: [f32; 3], pattern: Pattern) -> Self {
        Material {
            color,
            pattern,
            scale: 1.0,
            emission: 0.0,
        }
    }
    /// The same material with `scale` texture repeats per metre.
    pub fn scaled(mut self, scale: f32) -> Self {
        self.scale = scale;
        self
    }
    /// The same material glowing with `emission`.
    pub fn glowing(mut self, emission: f32) -> Self {
        self.emission = emission;
        self
    }
}

/// One primitive of an object with its material.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// The primitive's geometry.
    pub shape: Shape,
    /// How it looks.
    pub material: Material,
}

/// An object instance: a target or distractor category, an AI2-THOR style objectId,
/// the parts that draw it and whether it blocks the agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectInstance {
    /// 1-based; 0 in the instance buffer means walls, floor and ceiling.
    pub id: u32,
    /// The object's type ("Fridge").
    pub category: String,
    /// Centre of the object's bounds, metres.
    pub position: [f32; 3],
    /// The primitives that draw it.
    pub parts: Vec<Part>,
    /// Whether it blocks the agent (parts starting below 1 m keep the agent's body away).
    pub blocks: bool,
}

impl ObjectInstance {
    /// AI2-THOR objectId, e.g. `Fridge|-01.88|+00.91|+02.40`.
    pub fn object_id(&self) -> String {
        format!(
            "{}|{:+06.2}|{:+06.2}|{:+06.2}",
            self.category, self.position[0], self.position[1], self.position[2]
        )
    }
    /// The axis-aligned box around all parts.
    pub fn bounds(&self) -> Aabb {
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for p in &self.parts {
            let b = p.shape.bounds();
            for k in 0..3 {
                min[k] = min[k].min(b.min[k]);
                max[k] = max[k].max(b.max[k]);
            }
        }
        Aabb { min, max }
    }
}

/// A point light (ceiling lamp, window).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// Position (x, y, z) in metres, y up.
    pub position: [f32; 3],
    /// Brightness: the colour is scaled by it.
    pub intensity: f32,
    /// Colour, linear RGB.
    pub color: [f32; 3],
}

/// A straight wall piece: from `a` to `b` along one axis, with its inward normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Start point (x, z) in metres.
    pub a: [f32; 2],
    /// End point (x, z) in metres.
    pub b: [f32; 2],
    /// Unit normal (x, z) pointing into the room.
    pub normal: [f32; 2],
}

impl Wall {
    /// Length in metres (the wall runs along one axis).
    pub fn length(&self) -> f32 {
        (self.b[0] - self.a[0]).abs() + (self.b[1] - self.a[1]).abs()
    }
}

/// The floor of a room: a union of lattice-aligned rectangles (L shapes, notches).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Footprint {
    /// The rectangles whose union is the floor.
    pub rects: Vec<Rect>,
}

impl Footprint {
    /// Whether the point (x, z) in metres is on the floor.
    pub fn contains(&self, x: f32, z: f32) -> bool {
        self.rects.iter().any(|r| r.contains(x, z))
    }
    /// The bounding rectangle of the floor.
    pub fn bounds(&self) -> Rect {
        let mut b = self.rects[0];
        for r in &self.rects {
            b = Rect::new(
                b.x0.min(r.x0),
                b.z0.min(r.z0),
                b.x1.max(r.x1),
                b.z1.max(r.z1),
            );
        }
        b
    }

    /// The boundary of the union as maximal straight wall pieces with inward normals,
    /// found on the 0.25 m lattice the rectangles are aligned to.
    pub fn walls(&self) -> Vec<Wall> {
        let b = self.bounds();
        let s = GRID_STEP;
        let nx = ((b.x1 - b.x0) / s).round() as i32;
        let nz = ((b.z1 - b.z0) / s).round() as i32;
        let inside = |i: i32, k: i32| -> bool {
            i >= 0
                && k >= 0
                && i < nx
                && k < nz
                && self.contains(b.x0 + (i as f32 + 0.5) * s, b.z0 + (k as f32 + 0.5) * s)
        };
        let mut walls = Vec::new();
        // Walls of constant z (between rows k-1 and k), scanning along x.
        for k in 0..=nz {
            for (dir, normal) in [(1, [0.0, 1.0]), (-1, [0.0, -1.0])] {
                let mut start: Option<i32> = None;
                for i in 0..=nx {
                    let is_wall = i < nx && {
                        let (inner, outer) = if dir == 1 { (k, k - 1) } else { (k - 1, k) };
                        inside(i, inner) && !inside(i, outer)
                    };
                    match (is_wall, start) {
                        (true, None) => start = Some(i),
                        (false, Some(i0)) => {
                            let z = b.z0 + k as f32 * s;
                            walls.push(Wall {
                                a: [b.x0 + i0 as f32 * s, z],
                                b: [b.x0 + i as f32 * s, z],
                                normal,
                            });
                            start = None;
                        }
                        _ => {}
                    }
                }
            }
        }
        // Walls of constant x, scanning along z.
        for i in 0..=nx {
            for (dir, normal) in [(1, [1.0, 0.0]), (-1, [-1.0, 0.0])] {
                let mut start: Option<i32> = None;
                for k in 0..=nz {
                    let is_wall = k < nz && {
                        let (inner, outer) = if dir == 1 { (i, i - 1) } else { (i - 1, i) };
                        inside(inner, k) && !inside(outer, k)
                    };
                    match (is_wall, start) {
                        (true, None) => start = Some(k),
                        (false, Some(k0)) => {
                            let x = b.x0 + i as f32 * s;
                            walls.push(Wall {
                                a: [x, b.z0 + k0 as f32 * s],
                                b: [x, b.z0 + k as f32 * s],
                                normal,
                            });
                            start = None;
                        }
                        _ => {}
                    }
                }
            }
        }
        walls
    }
}

/// A whole room: what the renderer draws and the collision test reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    /// The scene this layout is.
    pub scene: SceneId,
    /// The floor plan.
    pub footprint: Footprint,
    /// Floor-to-ceiling height in metres.
    pub wall_height: f32,
    /// The wall pieces of the footprint, each with its paint (rooms may have an accent wall).
    pub walls: Vec<(Wall, Material)>,
    /// The floor's look.
    pub floor_material: Material,
    /// The ceiling's look.
    pub ceiling_material: Material,
    /// Floor-to-ceiling structure that is not an object (pillars, door panels).
    pub structure: Vec<Part>,
    /// The object instances; instance id i is `objects[i - 1]`.
    pub objects: Vec<ObjectInstance>,
    /// The point lights.
    pub lights: Vec<Light>,
    /// Light every surface gets besides the point lights (the same in each colour channel).
    pub ambient: f32,
}

impl Layout {
    /// Whether the agent's body fits at a grid position: inside the room, at least
    /// [`AGENT_RADIUS`] from walls, pillars and blocking objects.
    pub fn position_is_free(&self, p: GridPos) -> bool {
        let (x, z) = (p.x(), p.z());
        let r = AGENT_RADIUS;
        let fp = &self.footprint;
        // The disc of radius r around the point must be inside the footprint: checking
        // the 8 compass points is exact for lattice-aligned rectilinear footprints.
        let d = r * std::f32::consts::FRAC_1_SQRT_2;
        let probes = [
            (x, z),
            (x + r, z),
            (x - r, z),
            (x, z + r),
            (x, z - r),
            (x + d, z + d),
            (x - d, z + d),
            (x + d, z - d),
            (x - d, z - d),
        ];
        if !probes.iter().all(|&(px, pz)| fp.contains(px, pz)) {
            return false;
        }
        let blocked_by = |s: &Shape| s.bounds().floor_rect().distance(x, z) < r;
        if self.structure.iter().any(|p| blocked_by(&p.shape)) {
            return false;
        }
        !self
            .objects
            .iter()
            .filter(|o| o.blocks)
            .flat_map(|o| o.parts.iter())
            .any(|p| p.shape.bounds().min[1] < 1.0 && blocked_by(&p.shape))
    }

    /// Every lattice position inside the footprint's bounds where the agent fits.
    pub fn free_positions(&self) -> Vec<GridPos> {
        let b = self.footprint.bounds();
        let i0 = (b.x0 / GRID_STEP).floor() as i32;
        let i1 = (b.x1 / GRID_STEP).ceil() as i32;
        let k0 = (b.z0 / GRID_STEP).floor() as i32;
        let k1 = (b.z1 / GRID_STEP).ceil() as i32;
        let mut out = Vec::new();
        for k in k0..=k1 {
            for i in i0..=i1 {
                let p = GridPos::new(i, k);
                if self.position_is_free(p) {
                    out.push(p);
                }
            }
        }
        out
    }

    /// The object of instance id `id` (1-based; None for 0, the structure, or unknown ids).
    pub fn object(&self, id: u32) -> Option<&ObjectInstance> {
        id.checked_sub(1).and_then(|i| self.objects.get(i as usize))
    }
}

/// The largest 4-connected region of grid positions, sorted. Diagonal moves need both
/// orthogonal neighbours, so this is exactly the set reachable from any of its cells.
pub fn largest_connected_region(cells: &[GridPos]) -> Vec<GridPos> {
    use std::collections::{HashSet, VecDeque};
    let set: HashSet<GridPos> = cells.iter().copied().collect();
    let mut seen: HashSet<GridPos> = HashSet::new();
    let mut best: Vec<GridPos> = Vec::new();
    let mut sorted = cells.to_vec();
    sorted.sort();
    for &c in &sorted {
        if seen.contains(&c) {
            continue;
        }
        let mut q = VecDeque::from([c]);
        seen.insert(c);
        let mut region = Vec::new();
        while let Some(p) = q.pop_front() {
            region.push(p);
            for (dx, dz) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let nb = GridPos::new(p.ix + dx, p.iz + dz);
                if set.contains(&nb) && seen.insert(nb) {
                    q.push_back(nb);
                }
            }
        }
        if region.len() > best.len() {
            best = region;
        }
    }
    best.sort();
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn l_shaped_footprint_has_six_walls() {
        let fp = Footprint {
            rects: vec![Rect::new(0.0, 0.0, 4.0, 2.0), Rect::new(0.0, 2.0, 2.0, 4.0)],
        };
        let walls = fp.walls();
        assert_eq!(walls.len(), 6, "{walls:?}");
        let perimeter: f32 = walls.iter().map(|w| w.length()).sum();
        assert!((perimeter - 16.0).abs() < 1e-4);
    }

    #[test]
    fn object_id_has_ai2thor_format() {
        let o = ObjectInstance {
            id: 1,
            category: "Fridge".into(),
            position: [-1.875, 0.91, 2.4],
            parts: vec![],
            blocks: true,
        };
        assert_eq!(o.object_id(), "Fridge|-01.88|+00.91|+02.40");
    }
}
