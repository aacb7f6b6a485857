//! Bird's-eye maps: a room's floor, walls, furniture and labelled objects with a route
//! ([`birdview`]), a scene known only from its state graph ([`positions_birdview`]), the
//! memory graph drawn on either ([`draw_graph`]); titles wrap in a band above the room and
//! labels stay inside the canvas and off each other.

use image::{Rgb, RgbImage};
use imageproc::drawing::{
    draw_filled_circle_mut, draw_filled_rect_mut, draw_hollow_rect_mut, draw_line_segment_mut,
};
use imageproc::rect::Rect as PxRect;
use navmem_sim::layout::{Layout, Shape};
use navmem_sim::StateKey;

use crate::{draw_text, wrap_text};

/// The narrowest map canvas (a small room is centred on it): titles wrap to it in a few
/// lines and labels near a wall still fit.
pub const MIN_MAP_WIDTH: u32 = 400;

/// Height of one line of map text (8 px glyphs, 2 px apart).
const LINE_H: i32 = 10;

/// A map's canvas: the title band on top (wrapped to the width), the room centred below.
struct MapCanvas {
    width: u32,
    height: u32,
    title: Vec<String>,
    /// Height of the title band: labels stay below it.
    band: i32,
    /// Pixel of the room's left and top edges.
    left: f32,
    top: f32,
}

impl MapCanvas {
    /// A canvas for `content_w` x `content_h` pixels of room with a blank `margin` around
    /// them, titled `title`.
    fn new(content_w: f32, content_h: f32, margin: f32, title: &str) -> Self {
        let width = ((content_w + 2.0 * margin).ceil() as u32).max(MIN_MAP_WIDTH);
        let title = wrap_text(title, (width as usize - 12) / 8);
        let band = 6 + LINE_H * title.len() as i32;
        MapCanvas {
            width,
            height: (band as f32 + content_h + 2.0 * margin).ceil() as u32,
            title,
            band,
            left: ((width as f32 - content_w) * 0.5).floor(),
            top: band as f32 + margin,
        }
    }

    fn image(&self) -> RgbImage {
        RgbImage::from_pixel(self.width, self.height, Rgb([255, 255, 255]))
    }

    fn draw_title(&self, img: &mut RgbImage) {
        for (i, line) in self.title.iter().enumerate() {
            draw_text(img, 6, 4 + LINE_H * i as i32, line, Rgb([0, 0, 0]), 1);
        }
    }
}

/// Where each label goes: near its anchor (the label centred on it, or its top edge at
/// `below` pixels under it), moved up or down a line or more where it would cover an
/// earlier one, and always inside the `width` x `height` canvas below `top`. Returns each
/// label's top-left corner; labels are 8 px per character and [`LINE_H`] high.
fn place_labels(
    labels: &[(&str, i32, i32)],
    below: i32,
    width: u32,
    height: u32,
    top: i32,
) -> Vec<(i32, i32)> {
    let (w, h) = (width as i32, height as i32);
    let mut taken: Vec<(i32, i32, i32)> = Vec::new();
    let clash = |taken: &[(i32, i32, i32)], x: i32, y: i32, lw: i32| -> i32 {
        taken
            .iter()
            .map(|&(tx, ty, tw)| {
                let dx = (x + lw).min(tx + tw) - x.max(tx);
                let dy = (y + LINE_H).min(ty + LINE_H) - y.max(ty);
                dx.max(0) * dy.max(0)
            })
            .sum()
    };
    let mut out = Vec::with_capacity(labels.len());
    for &(text, cx, cy) in labels {
        let lw = 8 * text.chars().count() as i32;
        let x = (cx - lw / 2).clamp(2, (w - lw - 2).max(2));
        let y0 = if below >= 0 {
            cy + below
        } else {
            cy - LINE_H / 2
        };
        let fit = |y: i32| y.clamp(top, (h - LINE_H - 1).max(top));
        // Nearest free line first: 0, +1, -1, +2, -2, ... lines away.
        let candidates = (0..14).map(|k| {
            let step = (k + 1) / 2 * LINE_H;
            fit(if k % 2 == 1 { y0 + step } else { y0 - step })
        });
        let y = candidates
            .min_by_key(|&y| clash(&taken, x, y, lw))
            .unwrap_or_else(|| fit(y0));
        taken.push((x, y, lw));
        out.push((x, y));
    }
    out
}

/// Text with a white halo so it reads on any background.
fn draw_label(img: &mut RgbImage, x: i32, y: i32, text: &str, color: Rgb<u8>) {
    for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
        draw_text(img, x + dx, y + dy, text, Rgb([255, 255, 255]), 1);
    }
    draw_text(img, x, y, text, color, 1);
}

/// What to draw on a bird's-eye map besides the room.
#[derive(Default)]
pub struct BirdviewOverlay<'a> {
    /// Reachable grid positions (blue dots, as in the paper's Fig. 4).
    pub positions: &'a [navmem_sim::GridPos],
    /// A route of states (red line), its start marked green, its end red.
    pub path: &'a [StateKey],
    /// Categories whose objects are labelled in bold red (e.g. the episode's target).
    pub highlight: &'a [&'a str],
    /// Title drawn at the top left (None: the scene's name and room type).
    pub title: Option<String>,
}

/// Maps world metres to image pixels.
pub struct MapTransform {
    /// World x in metres at the map's left edge (the footprint's minimum x).
    pub x0: f32,
    /// World z in metres at the map's top edge (the footprint's maximum z: +z points up).
    pub z1: f32,
    /// Scale in pixels per metre.
    pub px_per_m: f32,
    /// Pixel of the room's left edge (a small room is centred on the canvas).
    pub left: f32,
    /// Pixel of the room's top edge (below the title band and a blank margin).
    pub top: f32,
}

impl MapTransform {
    /// The pixel (x, y) of the world point (x, z) in metres.
    pub fn px(&self, x: f32, z: f32) -> (f32, f32) {
        // Image y grows downwards; draw +z upwards like a map.
        (
            self.left + (x - self.x0) * self.px_per_m,
            self.top + (self.z1 - z) * self.px_per_m,
        )
    }
}

/// A top-down map of a room: floor, walls, furniture footprints coloured by category,
/// objects labelled, reachable positions, an optional path.
pub fn birdview(layout: &Layout, overlay: &BirdviewOverlay) -> (RgbImage, MapTransform) {
    let (img, t, _) = birdview_with_labels(layout, overlay);
    (img, t)
}

/// [`birdview`], with the canvas's title lines and each label's text and top-left corner.
fn birdview_with_labels(
    layout: &Layout,
    overlay: &BirdviewOverlay,
) -> (RgbImage, MapTransform, MapText) {
    let b = layout.footprint.bounds();
    let px_per_m = 110.0;
    let margin = 24.0;
    let title = overlay
        .title
        .clone()
        .unwrap_or_else(|| format!("{} ({})", layout.scene.name(), layout.scene.room_type()));
    let canvas = MapCanvas::new(
        (b.x1 - b.x0) * px_per_m,
        (b.z1 - b.z0) * px_per_m,
        margin,
        &title,
    );
    let t = MapTransform {
        x0: b.x0,
        z1: b.z1,
        px_per_m,
        left: canvas.left,
        top: canvas.top,
    };
    let mut img = canvas.image();
    let fill = |img: &mut RgbImage, x0: f32, z0: f32, x1: f32, z1: f32, c: Rgb<u8>| {
        let (ax, ay) = t.px(x0, z1);
        let (bx, by) = t.px(x1, z0);
        let (wpx, hpx) = (
            (bx - ax).round().max(1.0) as u32,
            (by - ay).round().max(1.0) as u32,
        );
        draw_filled_rect_mut(
            img,
            PxRect::at(ax.round() as i32, ay.round() as i32).of_size(wpx, hpx),
            c,
        );
    };
    let floor = layout
        .floor_material
        .color
        .map(|c| (150.0 + 100.0 * c) as u8);
    for r in &layout.footprint.rects {
        fill(&mut img, r.x0, r.z0, r.x1, r.z1, Rgb(floor));
    }
    // Furniture first (big, floor-standing), then small objects on top.
    let mut order: Vec<&navmem_sim::layout::ObjectInstance> = layout.objects.iter().collect();
    order.sort_by(|a, b| {
        let ha = a.bounds().max[1] - a.bounds().min[1];
        let hb = b.bounds().max[1] - b.bounds().min[1];
        (b.blocks, hb)
            .partial_cmp(&(a.blocks, ha))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    for o in &order {
        for p in &o.parts {
            let c = p.material.color.map(|c| (c.powf(1.0 / 2.2) * 255.0) as u8);
            match p.shape {
                Shape::Box(bb) => {
                    fill(&mut img, bb.min[0], bb.min[2], bb.max[0], bb.max[2], Rgb(c))
                }
                Shape::Cylinder { cx, cz, radius, .. } => {
                    let (x, y) = t.px(cx, cz);
                    draw_filled_circle_mut(
                        &mut img,
                        (x as i32, y as i32),
                        (radius * px_per_m).max(1.5) as i32,
                        Rgb(c),
                    );
                }
            }
        }
        let bb = o.bounds();
        if o.blocks {
            let (ax, ay) = t.px(bb.min[0], bb.max[2]);
            let (bx, by) = t.px(bb.max[0], bb.min[2]);
            draw_hollow_rect_mut(
                &mut img,
                PxRect::at(ax as i32, ay as i32)
                    .of_size(((bx - ax) as u32).max(1), ((by - ay) as u32).max(1)),
                Rgb([60, 60, 60]),
            );
        }
    }
    for p in &layout.structure {
        let bb = p.shape.bounds();
        fill(
            &mut img,
            bb.min[0],
            bb.min[2],
            bb.max[0],
            bb.max[2],
            Rgb([150, 110, 70]),
        );
    }
    for (wall, _) in &layout.walls {
        let (ax, ay) = t.px(wall.a[0], wall.a[1]);
        let (bx, by) = t.px(wall.b[0], wall.b[1]);
        for k in -2..=2 {
            let o = k as f32 * 0.6;
            let (dx, dy) = if (ax - bx).abs() > (ay - by).abs() {
                (0.0, o)
            } else {
                (o, 0.0)
            };
            draw_line_segment_mut(
                &mut img,
                (ax + dx, ay + dy),
                (bx + dx, by + dy),
                Rgb([30, 30, 30]),
            );
        }
    }
    for p in overlay.positions {
        let (x, y) = t.px(p.x(), p.z());
        draw_filled_circle_mut(&mut img, (x as i32, y as i32), 2, Rgb([40, 90, 230]));
    }
    // Path: line through the positions, start and end markers, heading ticks.
    if let Some(first) = overlay.path.first() {
        for w in overlay.path.windows(2) {
            let (a, b) = (
                t.px(w[0].pos.x(), w[0].pos.z()),
                t.px(w[1].pos.x(), w[1].pos.z()),
            );
            for d in [-1.0, 0.0, 1.0] {
                draw_line_segment_mut(&mut img, (a.0 + d, a.1), (b.0 + d, b.1), Rgb([220, 30, 30]));
                draw_line_segment_mut(&mut img, (a.0, a.1 + d), (b.0, b.1 + d), Rgb([220, 30, 30]));
            }
        }
        let mark = |img: &mut RgbImage, k: &StateKey, c: Rgb<u8>| {
            let (x, y) = t.px(k.pos.x(), k.pos.z());
            draw_filled_circle_mut(img, (x as i32, y as i32), 6, c);
            let r = (k.rotation as f32).to_radians();
            let (hx, hy) = (x + 14.0 * r.sin(), y - 14.0 * r.cos());
            for d in [-1.0, 0.0, 1.0] {
                draw_line_segment_mut(img, (x + d, y), (hx + d, hy), c);
            }
        };
        mark(&mut img, first, Rgb([20, 170, 40]));
        mark(
            &mut img,
            overlay.path.last().expect("non-empty"),
            Rgb([200, 20, 20]),
        );
    }
    // Labels: furniture and the room type's targets, each centred on its object and
    // moved a line or more where it would cover another (place_labels).
    let targets = navmem_task::targets(layout.scene.room_type());
    let labelled: Vec<(&str, i32, i32, Rgb<u8>)> = layout
        .objects
        .iter()
        .filter_map(|o| {
            let name = o.category.as_str();
            let is_target = targets.contains(&name);
            if !(o.blocks || is_target) {
                return None;
            }
            let bb = o.bounds();
            let (x, y) = t.px((bb.min[0] + bb.max[0]) * 0.5, (bb.min[2] + bb.max[2]) * 0.5);
            let color = if overlay.highlight.contains(&name) {
                Rgb([220, 0, 0])
            } else if is_target {
                Rgb([0, 0, 0])
            } else {
                Rgb([90, 90, 90])
            };
            Some((name, x as i32, y as i32, color))
        })
        .collect();
    let text = draw_labels(&mut img, &canvas, &labelled, -1);
    (img, t, text)
}

/// The text of a map: the title's lines and every label with its top-left corner (what
/// the layout test checks).
#[cfg_attr(not(test), allow(dead_code))]
struct MapText {
    title: Vec<String>,
    labels: Vec<(String, i32, i32)>,
}

/// Draw the labels (text, anchor x, y, colour) where [`place_labels`] puts them, and the
/// title; `below` as there.
fn draw_labels(
    img: &mut RgbImage,
    canvas: &MapCanvas,
    labels: &[(&str, i32, i32, Rgb<u8>)],
    below: i32,
) -> MapText {
    let anchors: Vec<(&str, i32, i32)> = labels.iter().map(|&(n, x, y, _)| (n, x, y)).collect();
    let at = place_labels(
        &anchors,
        below,
        canvas.width,
        canvas.height,
        canvas.band + 4,
    );
    for (&(name, _, _, color), &(x, y)) in labels.iter().zip(&at) {
        draw_label(img, x, y, name, color);
    }
    canvas.draw_title(img);
    MapText {
        title: canvas.title.clone(),
        labels: labels
            .iter()
            .zip(&at)
            .map(|(&(n, ..), &(x, y))| (n.to_string(), x, y))
            .collect(),
    }
}

/// What to draw of a memory graph on a bird's-eye map (the paper's Fig. 2).
pub struct GraphOverlay<'a> {
    /// Where each node's state is (its position and heading).
    pub nodes: &'a [StateKey],
    /// Edges (a, b, is_shortcut).
    pub edges: &'a [(usize, usize, bool)],
    /// The target node (orange), if any.
    pub target: Option<usize>,
    /// Relocalisation candidates (green) and their hint nodes (blue) at one step.
    pub candidates: &'a [usize],
    /// The hint nodes at that step (blue): each candidate's next node towards the target.
    pub hints: &'a [usize],
    /// The agent's true state at that step.
    pub agent: Option<StateKey>,
}

/// Draw a memory graph over a bird's-eye map: temporal edges grey, shortcuts blue, nodes
/// as small dots, the target node orange, candidates green, hints blue, the agent black.
/// Nodes at the same position are spread slightly by heading so they stay visible.
pub fn draw_graph(img: &mut RgbImage, t: &MapTransform, g: &GraphOverlay) {
    let at = |k: &StateKey| {
        let (x, y) = t.px(k.pos.x(), k.pos.z());
        let r = (k.rotation as f32).to_radians();
        (x + 5.0 * r.sin(), y - 5.0 * r.cos())
    };
    for &(a, b, shortcut) in g.edges {
        let (pa, pb) = (at(&g.nodes[a]), at(&g.nodes[b]));
        let c = if shortcut {
            Rgb([40, 110, 255])
        } else {
            Rgb([140, 140, 140])
        };
        draw_line_segment_mut(img, pa, pb, c);
        if shortcut {
            draw_line_segment_mut(img, (pa.0 + 1.0, pa.1), (pb.0 + 1.0, pb.1), c);
        }
    }
    for k in g.nodes {
        let (x, y) = at(k);
        draw_filled_circle_mut(img, (x as i32, y as i32), 2, Rgb([90, 90, 90]));
    }
    let big = |img: &mut RgbImage, n: usize, c: Rgb<u8>, r: i32| {
        let (x, y) = at(&g.nodes[n]);
        draw_filled_circle_mut(img, (x as i32, y as i32), r, c);
    };
    for &h in g.hints {
        big(img, h, Rgb([30, 60, 230]), 5);
    }
    for &c in g.candidates {
        big(img, c, Rgb([20, 180, 60]), 5);
    }
    if let Some(tn) = g.target {
        big(img, tn, Rgb([255, 140, 0]), 7);
    }
    if let Some(a) = g.agent {
        let (x, y) = t.px(a.pos.x(), a.pos.z());
        draw_filled_circle_mut(img, (x as i32, y as i32), 6, Rgb([0, 0, 0]));
        let r = (a.rotation as f32).to_radians();
        draw_line_segment_mut(
            img,
            (x, y),
            (x + 14.0 * r.sin(), y - 14.0 * r.cos()),
            Rgb([0, 0, 0]),
        );
    }
}

/// A bird's-eye map of a scene known only from its state graph and objectIds (a SAVN
/// dataset folder has no geometry): reachable positions, objects at the positions their
/// ids give (labelled), and an optional path; with the transform to draw more on it.
pub fn positions_birdview(
    positions: &[navmem_sim::GridPos],
    objects: &[(String, f32, f32)],
    path: &[StateKey],
    highlight: &[&str],
    title: &str,
) -> (RgbImage, MapTransform) {
    let xs = positions
        .iter()
        .map(|p| p.x())
        .chain(objects.iter().map(|o| o.1));
    let zs = positions
        .iter()
        .map(|p| p.z())
        .chain(objects.iter().map(|o| o.2));
    let (x0, x1) = xs.fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (z0, z1) = zs.fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (x0, z0, x1, z1) = if x0.is_finite() {
        (x0 - 0.5, z0 - 0.5, x1 + 0.5, z1 + 0.5)
    } else {
        (0.0, 0.0, 1.0, 1.0)
    };
    let px_per_m = 110.0;
    let margin = 24.0;
    let canvas = MapCanvas::new((x1 - x0) * px_per_m, (z1 - z0) * px_per_m, margin, title);
    let t = MapTransform {
        x0,
        z1,
        px_per_m,
        left: canvas.left,
        top: canvas.top,
    };
    let mut img = canvas.image();
    for p in positions {
        let (x, y) = t.px(p.x(), p.z());
        draw_filled_rect_mut(
            &mut img,
            PxRect::at(x as i32 - 13, y as i32 - 13).of_size(27, 27),
            Rgb([235, 232, 225]),
        );
    }
    for p in positions {
        let (x, y) = t.px(p.x(), p.z());
        draw_filled_circle_mut(&mut img, (x as i32, y as i32), 2, Rgb([40, 90, 230]));
    }
    for w in path.windows(2) {
        let (a, b) = (
            t.px(w[0].pos.x(), w[0].pos.z()),
            t.px(w[1].pos.x(), w[1].pos.z()),
        );
        draw_line_segment_mut(&mut img, a, b, Rgb([220, 30, 30]));
    }
    // Each object a dot, its label just below it.
    let labelled: Vec<(&str, i32, i32, Rgb<u8>)> = objects
        .iter()
        .map(|(cat, x, z)| {
            let (px, py) = t.px(*x, *z);
            draw_filled_circle_mut(&mut img, (px as i32, py as i32), 3, Rgb([60, 60, 60]));
            let c = if highlight.contains(&cat.as_str()) {
                Rgb([220, 0, 0])
            } else {
                Rgb([0, 0, 0])
            };
            (cat.as_str(), px as i32, py as i32, c)
        })
        .collect();
    draw_labels(&mut img, &canvas, &labelled, 4);
    (img, t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use navmem_sim::{generate, GridPos, RoomType, SceneId};

    /// Every map's title and labels lie inside its canvas, the labels below the title and
    /// none covering another: all named rooms and some generated ones, with the longest
    /// titles the commands give (the demo's episode title, an exploration's figures).
    #[test]
    fn map_titles_and_labels_fit_their_canvas_and_do_not_overlap() {
        let mut ids: Vec<SceneId> = (1..=30)
            .flat_map(|i| [i, 200 + i, 300 + i, 400 + i])
            .filter_map(SceneId::new)
            .collect();
        for t in RoomType::ALL {
            ids.extend((1..=3).filter_map(|i| SceneId::generated(t, i)));
        }
        assert_eq!(ids.len(), 132);
        let titles = [
            None,
            Some(
                "FloorPlan426: pose-memory [oracle target] -> SoapBottle (success, 11 steps, L=6)"
                    .to_string(),
            ),
            Some(
                "Gen-LivingRoom-00003 learned explorer: 11 of 19 objects, 26 positions, 200 steps"
                    .to_string(),
            ),
        ];
        for id in ids {
            let layout = generate(id);
            for title in &titles {
                let overlay = BirdviewOverlay {
                    title: title.clone(),
                    ..Default::default()
                };
                let (img, t, text) = birdview_with_labels(&layout, &overlay);
                let (w, h) = (img.width() as i32, img.height() as i32);
                assert!(img.width() >= MIN_MAP_WIDTH);
                let band = 6 + LINE_H * text.title.len() as i32;
                assert!(
                    band + 20 <= t.top as i32,
                    "{id}: the room starts below the title"
                );
                for line in &text.title {
                    assert!(
                        6 + 8 * line.chars().count() as i32 <= w,
                        "{id}: title line {line:?}"
                    );
                }
                let joined = text.title.join(" ");
                let want = title
                    .clone()
                    .unwrap_or_else(|| format!("{} ({})", id.name(), id.room_type()));
                assert_eq!(joined, want, "{id}: the whole title is drawn");
                for (i, (name, x, y)) in text.labels.iter().enumerate() {
                    let lw = 8 * name.len() as i32;
                    assert!(*x >= 0 && x + lw <= w, "{id}: label {name} at x {x} of {w}");
                    assert!(*y >= band && y + LINE_H <= h, "{id}: label {name} at y {y}");
                    for (other, ox, oy) in &text.labels[..i] {
                        let ow = 8 * other.len() as i32;
                        let apart = x + lw <= *ox
                            || ox + ow <= *x
                            || y + LINE_H <= *oy
                            || oy + LINE_H <= *y;
                        assert!(apart, "{id}: label {name} covers {other}");
                    }
                }
            }
        }
    }

    #[test]
    fn text_wraps_at_spaces_and_breaks_long_words() {
        assert_eq!(wrap_text("ab cd ef", 5), ["ab cd", "ef"]);
        assert_eq!(wrap_text("abcdefgh", 3), ["abc", "def", "gh"]);
        assert_eq!(wrap_text("", 4), [""]);
    }

    #[test]
    fn graph_overlay_and_gif_are_drawn_and_written() {
        let layout = generate(SceneId::new(401).unwrap());
        let (mut img, t) = birdview(&layout, &BirdviewOverlay::default());
        let before = img.clone();
        let nodes: Vec<StateKey> = (0..4)
            .map(|i| StateKey::new(GridPos::new(i, 0), 90, 0))
            .collect();
        let g = GraphOverlay {
            nodes: &nodes,
            edges: &[(0, 1, false), (1, 2, false), (0, 3, true)],
            target: Some(3),
            candidates: &[1],
            hints: &[2],
            agent: Some(nodes[0]),
        };
        draw_graph(&mut img, &t, &g);
        assert_ne!(img, before);
        let dir = std::env::temp_dir().join(format!("navmem-viz-{}", std::process::id()));
        let path = dir.join("a.gif");
        crate::save_gif(&[img.clone(), before], 200, &path).unwrap();
        let decoded = image::open(&path).unwrap();
        assert_eq!(decoded.width(), img.width());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
