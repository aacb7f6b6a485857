//! A software rasteriser for first-person RGB, depth and instance-id images.
//!
//! Rooms are made of flat faces (boxes, octagonal prisms, walls), so a z-buffered polygon
//! rasteriser is exact and cheap: each face is clipped to the view frustum, projected and
//! scan-converted into an inverse-depth buffer that remembers which face won each pixel.
//! Shading is deferred: only the visible face of each pixel is textured and lit, once.
//! Textures are procedural luminance tiles (wood, tiles, fabric, ...) tinted by the
//! material colour, lit by the room's point lights with distance falloff, so nearby states
//! look alike and different places look different.

use crate::layout::{Layout, Material, Pattern, Shape, CAMERA_HEIGHT};
use crate::types::StateKey;

/// Field of view in degrees (SAVN's flag; vertical, square pixels).
pub const DEFAULT_FOV: f32 = 100.0;
const NEAR: f32 = 0.02;
const TEX: usize = 64;
const NO_FACE: u32 = u32::MAX;

/// Which buffers a render fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    /// Fill the RGB image.
    pub rgb: bool,
    /// Fill the depth buffer.
    pub depth: bool,
    /// Fill the instance buffer.
    pub instance: bool,
}

impl Outputs {
    /// Every buffer.
    pub const ALL: Outputs = Outputs {
        rgb: true,
        depth: true,
        instance: true,
    };
    /// The RGB image only.
    pub const RGB: Outputs = Outputs {
        rgb: true,
        depth: false,
        instance: false,
    };
}

/// A rendered view. `depth` is planar depth in metres, `instance` the object id of each
/// pixel (0 = walls, floor, ceiling).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// RGB bytes, row-major and interleaved, `width * height * 3` (empty when not rendered).
    pub rgb: Vec<u8>,
    /// Planar depth in metres per pixel, row-major (0 where nothing is hit; empty when not
    /// rendered).
    pub depth: Vec<f32>,
    /// Instance id per pixel, row-major (0 = walls, floor, ceiling; empty when not rendered).
    pub instance: Vec<u32>,
}

/// A camera pose: position, yaw (degrees, 0 = +z, 90 = +x), pitch (degrees down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Position (x, y, z) in metres, y up.
    pub position: [f32; 3],
    /// Heading in degrees, 0 = +z, 90 = +x.
    pub yaw: f32,
    /// Tilt in degrees below level.
    pub pitch: f32,
    /// Vertical field of view in degrees.
    pub fov: f32,
}

impl Camera {
    /// The agent's camera in a discrete state.
    pub fn at_state(key: StateKey, fov: f32) -> Self {
        Camera {
            position: [key.pos.x(), CAMERA_HEIGHT, key.pos.z()],
            yaw: key.rotation as f32,
            pitch: key.horizon as f32,
            fov,
        }
    }

    /// Right, up and forward unit vectors (Unity axes: x right, y up, z forward).
    pub fn basis(&self) -> ([f32; 3], [f32; 3], [f32; 3]) {
        let (sy, cy) = self.yaw.to_radians().sin_cos();
        let (sp, cp) = self.pitch.to_radians().sin_cos();
        let forward = [sy * cp, -sp, cy * cp];
        let right = [cy, 0.0, -sy];
        let up = [sy * sp, cp, cy * sp];
        (right, up, forward)
    }
}

#[derive(Clone, Copy)]
struct Face {
    verts: [[f32; 3]; 8],
    n_verts: u8,
    normal: [f32; 3],
    tu: [f32; 3],
    tv: [f32; 3],
    material: u16,
    instance: u32,
    /// Walls darken towards the floor (cheap ambient occlusion).
    wall_ao: bool,
}

/// What shading needs of a face, precomputed and compact (one cache line): texture axes
/// already scaled to texels, colour already scaled by the light gain, emission colour.
#[derive(Clone, Copy)]
struct Shade {
    tu: [f32; 3],
    tv: [f32; 3],
    normal: [f32; 3],
    color: [f32; 3],
    emit: [f32; 3],
    pattern: u8,
    wall_ao: bool,
}

/// Light gain of the diffuse term (keeps lit walls below saturation).
const LIGHT_GAIN: f32 = 0.62;

/// The faces, materials and lights of a room, ready to draw from any camera.
pub struct RenderScene {
    faces: Vec<Face>,
    shades: Vec<Shade>,
    materials: Vec<Material>,
    lights: Vec<([f32; 3], [f32; 3])>,
    ambient: f32,
    textures: &'static [[f32; TEX * TEX]],
}

/// Falloff table f(d^2) = 1 / (d (1 + d^2 / 4)) over d^2 in [0, 64) m^2: a look-up is
/// much cheaper per pixel than a square root and a division.
const FALLOFF_STEPS_PER_M2: f32 = 64.0;
const FALLOFF_LEN: usize = 4096;

fn falloff_table() -> &'static [f32; FALLOFF_LEN] {
    static T: std::sync::OnceLock<Box<[f32; FALLOFF_LEN]>> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let mut t = Box::new([0.0f32; FALLOFF_LEN]);
        for (i, v) in t.iter_mut().enumerate() {
            // Sample at the bin centre; clamp very near distances (lamps sit off surfaces).
            let d2 = ((i as f32 + 0.5) / FALLOFF_STEPS_PER_M2).max(0.01);
            *v = 1.0 / (d2.sqrt() * (1.0 + 0.25 * d2));
        }
        t
    })
}

fn textures() -> &'static [[f32; TEX * TEX]] {
    static T: std::sync::OnceLock<Vec<[f32; TEX * TEX]>> = std::sync::OnceLock::new();
    T.get_or_init(build_textures)
}

/// Texel column of a coordinate already in texels (tiles repeat): floor(x) mod TEX. The
/// offset, a multiple of TEX, keeps the truncating conversion a floor for any coordinate
/// a room can have (|x| < 8192), with no libm call or branch.
#[inline(always)]
fn tex_index(x: f32) -> usize {
    ((x + 8192.0) as u32 as usize) & (TEX - 1)
}

fn grow_rect(r: &crate::layout::Rect, e: f32) -> crate::layout::Rect {
    crate::layout::Rect::new(r.x0 - e, r.z0 - e, r.x1 + e, r.z1 + e)
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl RenderScene {
    /// The renderable faces, materials and lights of a layout.
    pub fn new(layout: &Layout) -> Self {
        let mut rs = RenderScene {
            faces: Vec::new(),
            shades: Vec::new(),
            materials: Vec::new(),
            lights: layout
                .lights
                .iter()
                .map(|l| (l.position, l.color.map(|c| c * l.intensity)))
                .collect(),
            ambient: layout.ambient,
            textures: textures(),
        };
        let h = layout.wall_height;
        let floor = rs.material(layout.floor_material);
        let ceiling = rs.material(layout.ceiling_material);
        // Floor, ceiling and walls overlap by EPS where they meet, so rounding at a shared
        // edge never leaves a pixel uncovered; the overlap is hidden by the depth test.
        const EPS: f32 = 0.02;
        for r in &layout.footprint.rects {
            let r = &grow_rect(r, EPS);
            rs.quad(
                [
                    [r.x0, 0.0, r.z0],
                    [r.x1, 0.0, r.z0],
                    [r.x1, 0.0, r.z1],
                    [r.x0, 0.0, r.z1],
                ],
                [0.0, 1.0, 0.0],
                floor,
                0,
                false,
            );
            rs.quad(
                [
                    [r.x0, h, r.z0],
                    [r.x1, h, r.z0],
                    [r.x1, h, r.z1],
                    [r.x0, h, r.z1],
                ],
                [0.0, -1.0, 0.0],
                ceiling,
                0,
                false,
            );
        }
        let skirting = rs.material(Material::new([0.92, 0.92, 0.9], Pattern::Plain));
        for (w, m) in &layout.walls {
            let mat = rs.material(*m);
            let n = [w.normal[0], 0.0, w.normal[1]];
            let (a, b) = (w.a, w.b);
            let len = w.length();
            let t = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
            let ga = [a[0] - t[0] * EPS, a[1] - t[1] * EPS];
            let gb = [b[0] + t[0] * EPS, b[1] + t[1] * EPS];
            rs.quad(
                [
                    [ga[0], -EPS, ga[1]],
                    [gb[0], -EPS, gb[1]],
                    [gb[0], h + EPS, gb[1]],
                    [ga[0], h + EPS, ga[1]],
                ],
                n,
                mat,
                0,
                true,
            );
            // Skirting board: a light strip along the floor, 1 cm proud of the wall.
            let o = [w.normal[0] * 0.01, w.normal[1] * 0.01];
            rs.quad(
                [
                    [a[0] + o[0], 0.0, a[1] + o[1]],
                    [b[0] + o[0], 0.0, b[1] + o[1]],
                    [b[0] + o[0], 0.08, b[1] + o[1]],
                    [a[0] + o[0], 0.08, a[1] + o[1]],
                ],
                n,
                skirting,
                0,
                false,
            );
        }
        for p in &layout.structure {
            let m = rs.material(p.material);
            rs.shape(&p.shape, m, 0);
        }
        for o in &layout.objects {
            for p in &o.parts {
                let m = rs.material(p.material);
                rs.shape(&p.shape, m, o.id);
            }
        }
        rs.shades = rs
            .faces
            .iter()
            .map(|f| {
                let m = rs.materials[f.material as usize];
                let k = m.scale * TEX as f32;
                Shade {
                    tu: f.tu.map(|x| x * k),
                    tv: f.tv.map(|x| x * k),
                    normal: f.normal,
                    color: m.color.map(|c| c * LIGHT_GAIN),
                    emit: m.color.map(|c| c * m.emission),
                    pattern: m.pattern as u8,
                    wall_ao: f.wall_ao,
                }
            })
            .collect();
        rs
    }

    fn material(&mut self, m: Material) -> u16 {
        if let Some(i) = self.materials.iter().position(|x| *x == m) {
            return i as u16;
        }
        self.materials.push(m);
        (self.materials.len() - 1) as u16
    }

    fn face(
        &mut self,
        verts: &[[f32; 3]],
        normal: [f32; 3],
        material: u16,
        instance: u32,
        wall_ao: bool,
    ) {
        let mut v = [[0.0; 3]; 8];
        v[..verts.len()].copy_from_slice(verts);
        // Texture axes: horizontal faces use (x, z); vertical ones run along the face and up.
        let (tu, tv) = if normal[1].abs() > 0.5 {
            ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        } else {
            ([normal[2], 0.0, -normal[0]], [0.0, 1.0, 0.0])
        };
        self.faces.push(Face {
            verts: v,
            n_verts: verts.len() as u8,
            normal,
            tu,
            tv,
            material,
            instance,
            wall_ao,
        });
    }

    fn quad(&mut self, v: [[f32; 3]; 4], n: [f32; 3], m: u16, inst: u32, ao: bool) {
        self.face(&v, n, m, inst, ao);
    }

    fn shape(&mut self, s: &Shape, m: u16, inst: u32) {
        match *s {
            Shape::Box(b) => {
                let (x0, y0, z0) = (b.min[0], b.min[1], b.min[2]);
                let (x1, y1, z1) = (b.max[0], b.max[1], b.max[2]);
                self.quad(
                    [[x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]],
                    [0.0, 1.0, 0.0],
                    m,
                    inst,
                    false,
                );
                self.quad(
                    [[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]],
                    [0.0, -1.0, 0.0],
                    m,
                    inst,
                    false,
                );
                self.quad(
                    [[x0, y0, z0], [x0, y1, z0], [x0, y1, z1], [x0, y0, z1]],
                    [-1.0, 0.0, 0.0],
                    m,
                    inst,
                    false,
                );
                self.quad(
                    [[x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]],
                    [1.0, 0.0, 0.0],
                    m,
                    inst,
                    false,
                );
                self.quad(
                    [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]],
                    [0.0, 0.0, -1.0],
                    m,
                    inst,
                    false,
                );
                self.quad(
                    [[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]],
                    [0.0, 0.0, 1.0],
                    m,
                    inst,
                    false,
                );
            }
            Shape::Cylinder {
                cx,
                cz,
                radius,
                y0,
                y1,
            } => {
                // An octagon whose flat sides touch the circle, sides facing the axes and
                // diagonals, so it fits the cylinder's bounding box exactly.
                let big_r = radius / (std::f32::consts::PI / 8.0).cos();
                let ring: Vec<[f32; 2]> = (0..8)
                    .map(|i| {
                        let a = (i as f32 + 0.5) * std::f32::consts::FRAC_PI_4;
                        [cx + big_r * a.cos(), cz + big_r * a.sin()]
                    })
                    .collect();
                let top: Vec<[f32; 3]> = ring.iter().map(|p| [p[0], y1, p[1]]).collect();
                let bottom: Vec<[f32; 3]> = ring.iter().map(|p| [p[0], y0, p[1]]).collect();
                self.face(&top, [0.0, 1.0, 0.0], m, inst, false);
                self.face(&bottom, [0.0, -1.0, 0.0], m, inst, false);
                for i in 0..8 {
                    let j = (i + 1) % 8;
                    let a = (i as f32 + 1.0) * std::f32::consts::FRAC_PI_4;
                    let n = [a.cos(), 0.0, a.sin()];
                    self.quad([bottom[i], bottom[j], top[j], top[i]], n, m, inst, false);
                }
            }
        }
    }

    /// Number of faces (polygons) to rasterise.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }
}

/// Reusable rasteriser state for one image size.
pub struct Renderer {
    width: usize,
    height: usize,
    inv_z: Vec<f32>,
    face_of: Vec<u32>,
    gamma: Vec<u8>,
    /// Per 2x2 block: the face whose lighting is cached, and that lighting.
    block_face: Vec<u32>,
    block_light: Vec<[f32; 3]>,
}

impl Renderer {
    /// A renderer for `width` x `height` images (both positive).
    pub fn new(width: usize, height: usize) -> Self {
        assert!(width > 0 && height > 0, "image size must be positive");
        let gamma = (0..1024)
            .map(|i| ((i as f32 / 1023.0).powf(1.0 / 2.2) * 255.0 + 0.5) as u8)
            .collect();
        Renderer {
            width,
            height,
            inv_z: vec![0.0; width * height],
            face_of: vec![NO_FACE; width * height],
            gamma,
            block_face: Vec::new(),
            block_light: Vec::new(),
        }
    }

    /// (width, height) of the images it renders, in pixels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Focal length in pixels for a vertical field of view.
    fn focal(&self, fov: f32) -> f32 {
        (self.height as f32 * 0.5) / (fov.to_radians() * 0.5).tan()
    }

    /// Render a view into `out` (buffers are resized as needed).
    pub fn render_into(
        &mut self,
        scene: &RenderScene,
        cam: &Camera,
        what: Outputs,
        out: &mut Frame,
    ) {
        self.rasterise(scene, cam);
        let (w, h) = (self.width, self.height);
        out.width = w;
        out.height = h;
        let n = w * h;
        if what.instance {
            out.instance.resize(n, 0);
            for (o, &f) in out.instance.iter_mut().zip(&self.face_of) {
                *o = if f == NO_FACE {
                    0
                } else {
                    scene.faces[f as usize].instance
                };
            }
        } else {
            out.instance.clear();
        }
        if what.depth {
            out.depth.resize(n, 0.0);
            for (o, &iz) in out.depth.iter_mut().zip(&self.inv_z) {
                *o = if iz > 0.0 { 1.0 / iz } else { 0.0 };
            }
        } else {
            out.depth.clear();
        }
        if what.rgb {
            out.rgb.resize(n * 3, 0);
            self.shade(scene, cam, &mut out.rgb);
        } else {
            out.rgb.clear();
        }
    }

    /// Render a view into a new frame (see [`Renderer::render_into`]).
    pub fn render(&mut self, scene: &RenderScene, cam: &Camera, what: Outputs) -> Frame {
        let mut f = Frame::default();
        self.render_into(scene, cam, what, &mut f);
        f
    }

    /// Instances seen within `max_distance` metres (Euclidean, camera to surface), with
    /// their pixel counts. Uses only the depth test, no shading.
    pub fn visible_instances(
        &mut self,
        scene: &RenderScene,
        cam: &Camera,
        max_distance: f32,
        out: &mut Vec<(u32, u32)>,
    ) {
        self.rasterise(scene, cam);
        out.clear();
        let f = self.focal(cam.fov);
        let (cx, cy) = (self.width as f32 * 0.5, self.height as f32 * 0.5);
        let max2 = max_distance * max_distance;
        for py in 0..self.height {
            let ry = (cy - py as f32 - 0.5) / f;
            let row = py * self.width;
            for px in 0..self.width {
                let fi = self.face_of[row + px];
                if fi == NO_FACE {
                    continue;
                }
                let inst = scene.faces[fi as usize].instance;
                if inst == 0 {
                    continue;
                }
                let z = 1.0 / self.inv_z[row + px];
                let rx = (px as f32 + 0.5 - cx) / f;
                let d2 = z * z * (1.0 + rx * rx + ry * ry);
                if d2 <= max2 {
                    match out.iter_mut().find(|(i, _)| *i == inst) {
                        Some(e) => e.1 += 1,
                        None => out.push((inst, 1)),
                    }
                }
            }
        }
    }

    fn rasterise(&mut self, scene: &RenderScene, cam: &Camera) {
        self.inv_z.fill(0.0);
        self.face_of.fill(NO_FACE);
        let (right, up, fwd) = cam.basis();
        let c = cam.position;
        let f = self.focal(cam.fov);
        let (w, h) = (self.width as f32, self.height as f32);
        // Frustum half-extents at z = 1, slightly enlarged so edge pixels are covered.
        let tx = (w * 0.5 + 1.0) / f;
        let ty = (h * 0.5 + 1.0) / f;
        let mut poly = [[0.0f32; 3]; 16];
        let mut tmp = [[0.0f32; 3]; 16];
        for (fi, face) in scene.faces.iter().enumerate() {
            // Back-face culling: faces are one-sided, their normal points at the viewer.
            if dot(sub(c, face.verts[0]), face.normal) <= 0.0 {
                continue;
            }
            let nv = face.n_verts as usize;
            for (p, &v) in poly.iter_mut().zip(&face.verts[..nv]) {
                let d = sub(v, c);
                *p = [dot(d, right), dot(d, up), dot(d, fwd)];
            }
            // Clip against near and the four side planes (Sutherland-Hodgman).
            let mut n = nv;
            let planes: [[f32; 4]; 5] = [
                [0.0, 0.0, 1.0, -NEAR],
                [-1.0, 0.0, tx, 0.0],
                [1.0, 0.0, tx, 0.0],
                [0.0, -1.0, ty, 0.0],
                [0.0, 1.0, ty, 0.0],
            ];
            for p in planes {
                let dist = |v: &[f32; 3]| p[0] * v[0] + p[1] * v[1] + p[2] * v[2] + p[3];
                let mut m = 0;
                for i in 0..n {
                    let a = poly[i];
                    let b = poly[(i + 1) % n];
                    let (da, db) = (dist(&a), dist(&b));
                    if da >= 0.0 {
                        tmp[m] = a;
                        m += 1;
                    }
                    if (da >= 0.0) != (db >= 0.0) {
                        let t = da / (da - db);
                        tmp[m] = [
                            a[0] + (b[0] - a[0]) * t,
                            a[1] + (b[1] - a[1]) * t,
                            a[2] + (b[2] - a[2]) * t,
                        ];
                        m += 1;
                    }
                }
                n = m;
                std::mem::swap(&mut poly, &mut tmp);
                if n < 3 {
                    break;
                }
            }
            if n < 3 {
                continue;
            }
            // Project to pixels; keep 1/z, which is affine in screen space.
            let mut sp = [[0.0f32; 3]; 16];
            for i in 0..n {
                let iz = 1.0 / poly[i][2];
                sp[i] = [
                    w * 0.5 + poly[i][0] * f * iz,
                    h * 0.5 - poly[i][1] * f * iz,
                    iz,
                ];
            }
            for i in 1..n - 1 {
                self.triangle(sp[0], sp[i], sp[i + 1], fi as u32);
            }
        }
    }

    #[inline]
    fn triangle(&mut self, a: [f32; 3], b: [f32; 3], c: [f32; 3], face: u32) {
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area.abs() < 1e-8 {
            return;
        }
        // Orient counter-clockwise in screen space so the edge functions are positive inside.
        let (b, c, area) = if area < 0.0 {
            (c, b, -area)
        } else {
            (b, c, area)
        };
        let (wf, hf) = (self.width as f32, self.height as f32);
        let minx = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let maxx = (a[0].max(b[0]).max(c[0]).ceil().min(wf) as usize).min(self.width);
        let miny = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let maxy = (a[1].max(b[1]).max(c[1]).ceil().min(hf) as usize).min(self.height);
        if minx >= maxx || miny >= maxy {
            return;
        }
        let inv_area = 1.0 / area;
        // Edge function e(p) = (v1 - v0) x (p - v0); weights of the opposite vertices.
        let e = |v0: [f32; 3], v1: [f32; 3]| {
            let dx = v1[0] - v0[0];
            let dy = v1[1] - v0[1];
            // e(x, y) = dx * (y - v0y) - dy * (x - v0x) = A x + B y + C
            (-dy, dx, dy * v0[0] - dx * v0[1])
        };
        let (a0, b0, c0) = e(b, c); // weight of a
        let (a1, b1, c1) = e(c, a); // weight of b
        let (a2, b2, c2) = e(a, b); // weight of c
                                    // 1/z as a plane over the screen.
        let dzdx = (a0 * a[2] + a1 * b[2] + a2 * c[2]) * inv_area;
        let dzdy = (b0 * a[2] + b1 * b[2] + b2 * c[2]) * inv_area;
        let z0 = (c0 * a[2] + c1 * b[2] + c2 * c[2]) * inv_area;
        let width = self.width;
        // Scan-convert row by row: each edge function is linear in x, so the covered span
        // of a row is solved for directly instead of testing every pixel of the bounds.
        // Pixel centres within SPAN_EPS of an edge are drawn by both neighbouring
        // triangles (hidden by the depth test), never by neither.
        const SPAN_EPS: f32 = 1e-3;
        let edges = [(a0, b0, c0), (a1, b1, c1), (a2, b2, c2)];
        let inv_a = edges.map(|(ea, _, _)| if ea != 0.0 { 1.0 / ea } else { 0.0 });
        'rows: for py in miny..maxy {
            let y = py as f32 + 0.5;
            let mut lo = minx as f32;
            let mut hi = (maxx - 1) as f32;
            for (k, &(ea, eb, ec)) in edges.iter().enumerate() {
                let r = eb * y + ec;
                if ea > 0.0 {
                    lo = lo.max((-r * inv_a[k] - 0.5 - SPAN_EPS).ceil());
                } else if ea < 0.0 {
                    hi = hi.min((-r * inv_a[k] - 0.5 + SPAN_EPS).floor());
                } else if r < 0.0 {
                    continue 'rows;
                }
            }
            if lo > hi {
                continue;
            }
            let (x0, x1) = (lo as usize, hi as usize + 1);
            let mut z = dzdx * (x0 as f32 + 0.5) + dzdy * y + z0;
            let row = py * width;
            let zrow = &mut self.inv_z[row + x0..row + x1];
            let frow = &mut self.face_of[row + x0..row + x1];
            for (zb, fb) in zrow.iter_mut().zip(frow.iter_mut()) {
                if z > *zb {
                    *zb = z;
                    *fb = face;
                }
                z += dzdx;
            }
        }
    }

    fn shade(&mut self, scene: &RenderScene, cam: &Camera, rgb: &mut [u8]) {
        let falloff = falloff_table();
        let gamma: &[u8; 1024] = self.gamma[..]
            .try_into()
            .expect("gamma table has 1024 entries");
        let blocks_w = self.width.div_ceil(2);
        let n_blocks = blocks_w * self.height.div_ceil(2);
        let mut block_face = std::mem::take(&mut self.block_face);
        let mut block_light = std::mem::take(&mut self.block_light);
        block_face.clear();
        block_face.resize(n_blocks, NO_FACE);
        block_light.resize(n_blocks, [0.0; 3]);
        let (right, up, fwd) = cam.basis();
        let c = cam.position;
        let f = self.focal(cam.fov);
        let (cx, cy) = (self.width as f32 * 0.5, self.height as f32 * 0.5);
        for py in 0..self.height {
            let ry = (cy - py as f32 - 0.5) / f;
            let row = py * self.width;
            for px in 0..self.width {
                let i = row + px;
                let fi = self.face_of[i];
                let o = &mut rgb[i * 3..i * 3 + 3];
                if fi == NO_FACE {
                    o.copy_from_slice(&[0, 0, 0]);
                    continue;
                }
                let face = &scene.shades[fi as usize];
                let z = 1.0 / self.inv_z[i];
                let rx = (px as f32 + 0.5 - cx) / f;
                let p = [
                    c[0] + z * (fwd[0] + rx * right[0] + ry * up[0]),
                    c[1] + z * (fwd[1] + rx * right[1] + ry * up[1]),
                    c[2] + z * (fwd[2] + rx * right[2] + ry * up[2]),
                ];
                let tex = &scene.textures[face.pattern as usize];
                let t = tex[tex_index(dot(p, face.tu)) + tex_index(dot(p, face.tv)) * TEX];
                // Lighting varies slowly, so it is computed once per 2x2 block (at the
                // block's top-left pixel) and reused by the block's pixels of the same face.
                let bi = (py / 2) * blocks_w + px / 2;
                let light = if px % 2 == 0 && py % 2 == 0 || block_face[bi] != fi {
                    let mut light = [scene.ambient; 3];
                    for (lp, lc) in &scene.lights {
                        let l = sub(*lp, p);
                        let ndl = dot(face.normal, l);
                        if ndl > 0.0 {
                            let d2 = dot(l, l);
                            let k = ndl
                                * falloff
                                    [((d2 * FALLOFF_STEPS_PER_M2) as usize).min(FALLOFF_LEN - 1)];
                            light[0] += lc[0] * k;
                            light[1] += lc[1] * k;
                            light[2] += lc[2] * k;
                        }
                    }
                    if px % 2 == 0 && py % 2 == 0 {
                        block_face[bi] = fi;
                        block_light[bi] = light;
                    }
                    light
                } else {
                    block_light[bi]
                };
                let ao = if face.wall_ao {
                    0.72 + 0.28 * (p[1] * 2.0).min(1.0)
                } else {
                    1.0
                };
                for k in 0..3 {
                    let lin = t * (face.color[k] * light[k] * ao + face.emit[k]);
                    // The mask lets the compiler drop the bounds check of the 1024-entry table.
                    o[k] = gamma[((lin.clamp(0.0, 1.0) * 1023.0) as u32 as usize) & 1023];
                }
            }
        }
        self.block_face = block_face;
        self.block_light = block_light;
    }
}

// ----------------------------------------------------------------------------------------
// Procedural texture tiles (luminance around 1.0), one per Pattern, fixed forever.

fn hash(x: i32, y: i32, seed: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h & 0xffff) as f32 / 65535.0
}

/// Tileable value noise over a `period`-cell lattice.
fn noise(x: f32, y: f32, period: i32, seed: u32) -> f32 {
    let (xi, yi) = (x.floor() as i32, y.floor() as i32);
    let (fx, fy) = (x - xi as f32, y - yi as f32);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let g = |i: i32, j: i32| hash(i.rem_euclid(period), j.rem_euclid(period), seed);
    let a = g(xi, yi) + (g(xi + 1, yi) - g(xi, yi)) * s(fx);
    let b = g(xi, yi + 1) + (g(xi + 1, yi + 1) - g(xi, yi + 1)) * s(fx);
    a + (b - a) * s(fy)
}

fn fbm(u: f32, v: f32, base: i32, seed: u32) -> f32 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut p = base;
    for o in 0..4 {
        let k = p as f32;
        sum += amp * noise(u * k, v * k, p, seed + o);
        amp *= 0.5;
        p *= 2;
    }
    sum / 0.9375
}

fn build_textures() -> Vec<[f32; TEX * TEX]> {
    let patterns = [
        Pattern::Plain,
        Pattern::Wood,
        Pattern::Planks,
        Pattern::Tiles,
        Pattern::Fabric,
        Pattern::Marble,
        Pattern::Metal,
        Pattern::Panels,
        Pattern::Paint,
        Pattern::Leaves,
        Pattern::Cardboard,
        Pattern::Screen,
        Pattern::Glass,
        Pattern::Canvas,
    ];
    debug_assert_eq!(patterns.len(), Pattern::COUNT);
    patterns
        .iter()
        .map(|&p| {
            let mut t = [1.0f32; TEX * TEX];
            for j in 0..TEX {
                for i in 0..TEX {
                    let (u, v) = (i as f32 / TEX as f32, j as f32 / TEX as f32);
                    t[i + j * TEX] = texel(p, u, v, i, j);
                }
            }
            t
        })
        .collect()
}

fn texel(p: Pattern, u: f32, v: f32, i: usize, j: usize) -> f32 {
    let tau = std::f32::consts::TAU;
    match p {
        Pattern::Plain => 0.97 + 0.06 * fbm(u, v, 8, 1),
        Pattern::Paint => 0.94 + 0.1 * fbm(u, v, 4, 2),
        Pattern::Wood => {
            let ring = (v * 10.0 + 3.0 * fbm(u, v, 2, 3)).fract();
            0.82 + 0.25 * (ring * tau).sin().abs() * 0.6 + 0.1 * fbm(u, v, 16, 4)
        }
        Pattern::Planks => {
            // Four boards per tile, staggered joints, grain along u.
            let board = (v * 4.0).floor();
            let fv = (v * 4.0).fract();
            let shift = hash(board as i32, 0, 5) * 0.7;
            let fu = (u + shift).fract();
            let gap = fv < 0.05 || fu < 0.015;
            let tone = 0.85 + 0.25 * hash(board as i32, (u + shift).floor() as i32, 6);
            let grain = 0.9 + 0.15 * (((v * 40.0) + 4.0 * fbm(u, v, 4, 7)) * tau).sin();
            if gap {
                0.45
            } else {
                tone * grain
            }
        }
        Pattern::Tiles => {
            let grout = i < 3 || j < 3;
            if grout {
                0.55
            } else {
                0.95 + 0.1 * fbm(u, v, 4, 8)
            }
        }
        Pattern::Fabric => {
            let weave = if (i + j).is_multiple_of(2) {
                1.04
            } else {
                0.94
            };
            weave * (0.88 + 0.22 * fbm(u, v, 8, 9))
        }
        Pattern::Marble => {
            let vein = ((u * 3.0 + v * 2.0 + 2.5 * fbm(u, v, 4, 10)) * tau)
                .sin()
                .abs();
            0.8 + 0.3 * vein.powf(0.3) + 0.05 * fbm(u, v, 16, 11) - 0.1
        }
        Pattern::Metal => 0.9 + 0.12 * noise(u * 2.0, v * 64.0, 64, 12) + 0.08 * (1.0 - v),
        Pattern::Panels => {
            // One door per tile: a recessed panel with a handle.
            let edge = !(0.04..=0.96).contains(&u) || !(0.04..=0.96).contains(&v);
            let inset = (0.12..0.88).contains(&u) && (0.12..0.88).contains(&v);
            let handle = (0.82..0.88).contains(&u) && (0.45..0.6).contains(&v);
            if edge {
                0.55
            } else if handle {
                0.4
            } else if inset {
                0.92 + 0.06 * fbm(u, v, 8, 13)
            } else {
                1.05
            }
        }
        Pattern::Leaves => 0.55 + 0.9 * fbm(u, v, 8, 14).powf(1.5),
        Pattern::Cardboard => 0.9 + 0.08 * ((v * 48.0) * tau).sin() + 0.08 * fbm(u, v, 8, 15),
        Pattern::Screen => 0.8 + 0.4 * (1.0 - v) * (0.5 + 0.5 * u),
        Pattern::Glass => 0.85 + 0.3 * (1.0 - v) + 0.05 * fbm(u, v, 4, 16),
        Pattern::Canvas => 0.35 + 1.0 * fbm(u, v, 2, 17).powf(1.3) + 0.2 * fbm(u, v, 8, 18),
    }
}
