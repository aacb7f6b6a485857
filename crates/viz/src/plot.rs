//! Line charts (learning curves): one or more panels side by side, each with its own
//! axes, ticks and legend, drawn with the same primitives as the maps (no font files
//! needed: labels use the built-in 8x8 bitmap font).

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect as PxRect;

use crate::{draw_text, save_png};

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Line colour (see [`PALETTE`]).
    pub color: Rgb<u8>,
    /// (x, y) points in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Also mark each point with a dot (sparse series such as validation).
    pub dots: bool,
}

/// One panel.
#[derive(Debug, Clone)]
pub struct Chart {
    /// Panel title, drawn above the plot area.
    pub title: String,
    /// Label under the x axis.
    pub x_label: String,
    /// The lines of the panel, drawn in order and listed in the legend.
    pub series: Vec<Series>,
    /// Fixed y range (else the data's range, padded).
    pub y_range: Option<(f64, f64)>,
}

/// Distinct line colours.
pub const PALETTE: [Rgb<u8>; 5] = [
    Rgb([31, 119, 180]),
    Rgb([214, 39, 40]),
    Rgb([44, 160, 44]),
    Rgb([148, 103, 189]),
    Rgb([255, 127, 14]),
];

const W: u32 = 460;
const H: u32 = 320;
const LEFT: i32 = 62;
const RIGHT: i32 = 16;
const TOP: i32 = 30;
const BOTTOM: i32 = 44;

/// A "nice" tick step for a range.
fn tick_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let r = raw / mag;
    mag * if r < 1.5 {
        1.0
    } else if r < 3.5 {
        2.0
    } else if r < 7.5 {
        5.0
    } else {
        10.0
    }
}

/// A tick's label with as many decimals as the step needs, so neighbours differ.
fn fmt_tick(v: f64, step: f64) -> String {
    let a = v.abs();
    let decimals = |unit: f64| (-(step / unit).log10().floor()).clamp(0.0, 6.0) as usize;
    if a >= 1e6 {
        format!("{:.*}M", decimals(1e6).max(1), v / 1e6)
    } else if a >= 1e4 {
        format!("{:.*}k", decimals(1e3), v / 1e3)
    } else {
        format!("{:.*}", decimals(1.0), v)
    }
}

/// The ticks of an axis from `lo` to `hi`: round values and their labels, no label twice.
fn ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let step = tick_step(hi - lo);
    let mut out: Vec<(f64, String)> = Vec::new();
    let mut v = (lo / step).ceil() * step;
    while v <= hi + 1e-9 * step.max(1.0) {
        // -0 prints as "-0": the tick at zero reads "0".
        let label = fmt_tick(if v.abs() < step * 1e-9 { 0.0 } else { v }, step);
        if out.last().is_none_or(|(_, l)| *l != label) {
            out.push((v, label));
        }
        v += step;
    }
    out
}

/// The range an axis shows for data from `lo` to `hi`: padded by 5%, and a single value
/// (a short run's one validation, a flat line) widened so its ticks are distinct.
fn axis_range(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    let pad = if span > 1e-9 * lo.abs().max(hi.abs()).max(1.0) {
        span * 0.05
    } else {
        (0.05 * lo.abs()).max(0.5)
    };
    (lo - pad, hi + pad)
}

/// Draw one panel.
pub fn draw_chart(chart: &Chart) -> RgbImage {
    let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
    let black = Rgb([0, 0, 0]);
    let grey = Rgb([225, 225, 225]);
    let pts = chart.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let empty = x0 > x1;
    if empty {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if let Some((a, b)) = chart.y_range {
        (y0, y1) = (a, b);
    } else {
        (y0, y1) = axis_range(y0, y1);
    }
    if x1 - x0 < 1e-12 * x0.abs().max(1.0) {
        (x0, x1) = axis_range(x0, x1);
    }
    let (pw, ph) = (W as i32 - LEFT - RIGHT, H as i32 - TOP - BOTTOM);
    let px = |x: f64| LEFT as f32 + ((x - x0) / (x1 - x0)) as f32 * pw as f32;
    let py = |y: f64| TOP as f32 + (1.0 - ((y - y0) / (y1 - y0)) as f32) * ph as f32;

    // Grid and ticks.
    for (lo, hi, vertical) in [(x0, x1, true), (y0, y1, false)] {
        for (v, label) in ticks(lo, hi) {
            let lw = 8 * label.len() as i32;
            if vertical {
                let x = px(v);
                draw_line_segment_mut(&mut img, (x, TOP as f32), (x, (TOP + ph) as f32), grey);
                // Kept inside the panel: the last tick's label sits at the right edge.
                let lx = (x as i32 - lw / 2).clamp(0, W as i32 - lw);
                draw_text(&mut img, lx, TOP + ph + 6, &label, black, 1);
            } else {
                let y = py(v);
                draw_line_segment_mut(&mut img, (LEFT as f32, y), ((LEFT + pw) as f32, y), grey);
                let lx = (LEFT - 6 - lw).max(0);
                draw_text(&mut img, lx, y as i32 - 4, &label, black, 1);
            }
        }
    }
    // Axes box.
    let (l, t, r, b) = (
        LEFT as f32,
        TOP as f32,
        (LEFT + pw) as f32,
        (TOP + ph) as f32,
    );
    for (p, q) in [
        ((l, t), (r, t)),
        ((r, t), (r, b)),
        ((r, b), (l, b)),
        ((l, b), (l, t)),
    ] {
        draw_line_segment_mut(&mut img, p, q, black);
    }
    // Lines (clipped to the plot box).
    for s in &chart.series {
        let clip = |x: f64, y: f64| (px(x), py(y).clamp(t, b));
        for w in s.points.windows(2) {
            let (a, c) = (clip(w[0].0, w[0].1), clip(w[1].0, w[1].1));
            draw_line_segment_mut(&mut img, a, c, s.color);
            draw_line_segment_mut(&mut img, (a.0, a.1 + 1.0), (c.0, c.1 + 1.0), s.color);
        }
        if s.dots || s.points.len() == 1 {
            for &(x, y) in &s.points {
                let (cx, cy) = clip(x, y);
                draw_filled_rect_mut(
                    &mut img,
                    PxRect::at(cx as i32 - 2, cy as i32 - 2).of_size(5, 5),
                    s.color,
                );
            }
        }
    }
    if empty {
        let note = "no data yet (a run this short logs none)";
        let nx = LEFT + (pw - 8 * note.len() as i32).max(0) / 2;
        draw_text(
            &mut img,
            nx,
            TOP + ph / 2 - 4,
            note,
            Rgb([120, 120, 120]),
            1,
        );
    }
    // Title (wrapped to the panel), x label, legend.
    for (i, line) in crate::wrap_text(&chart.title, (W as usize - 8) / 8)
        .iter()
        .take(2)
        .enumerate()
    {
        let x = if 8 * line.len() as i32 <= W as i32 - LEFT {
            LEFT
        } else {
            4
        };
        draw_text(&mut img, x, 4 + 10 * i as i32, line, black, 1);
    }
    let xl = &chart.x_label;
    draw_text(
        &mut img,
        LEFT + pw / 2 - 4 * xl.len() as i32,
        H as i32 - 14,
        xl,
        black,
        1,
    );
    for (i, s) in chart.series.iter().enumerate() {
        let y = TOP + 8 + 12 * i as i32;
        draw_filled_rect_mut(
            &mut img,
            PxRect::at(LEFT + 8, y + 2).of_size(12, 4),
            s.color,
        );
        draw_text(&mut img, LEFT + 24, y, &s.label, black, 1);
    }
    img
}

/// Panels side by side, written as a PNG (atomically).
pub fn save_charts(charts: &[Chart], path: &Path) -> Result<(), String> {
    let panels: Vec<RgbImage> = charts.iter().map(draw_chart).collect();
    save_png(&crate::hstack(&panels), path)
}

/// A trailing moving average over `window` points (learning curves are noisy).
pub fn moving_average(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let w = window.max(1);
    let mut out = Vec::with_capacity(points.len());
    let mut sum = 0.0;
    for (i, &(x, y)) in points.iter().enumerate() {
        sum += y;
        if i >= w {
            sum -= points[i - w].1;
        }
        out.push((x, sum / (i + 1).min(w) as f64));
    }
    out
}

/// The learning curve of a training run from its metrics rows (`kind` "train" rows with
/// `frames`, `reward` and `train_figure`, a fraction; "val" rows with `frames` and `score`):
/// the training figure (moving average, in %) beside the validation score, and the training
/// return, written to `path`.
pub fn learning_curve(
    rows: &[serde_json::Value],
    label: &str,
    score_name: &str,
    train_figure: &str,
    path: &Path,
) -> Result<(), String> {
    let pick = |kind: &str, key: &str| -> Vec<(f64, f64)> {
        rows.iter()
            .filter(|r| r["kind"] == kind)
            .filter_map(|r| Some((r["frames"].as_f64()?, r[key].as_f64()?)))
            .collect()
    };
    let tf = train_figure;
    let train = moving_average(&pick("train", tf), 10);
    let val = pick("val", "score");
    let reward = moving_average(&pick("train", "reward"), 10);
    let charts = vec![
        Chart {
            title: format!("{label}: {score_name}"),
            x_label: "frames".into(),
            series: vec![
                Series {
                    label: format!("train {tf} % (moving avg)"),
                    color: PALETTE[0],
                    points: train.iter().map(|&(x, y)| (x, 100.0 * y)).collect(),
                    dots: false,
                },
                Series {
                    label: score_name.to_string(),
                    color: PALETTE[1],
                    points: val,
                    dots: true,
                },
            ],
            y_range: None,
        },
        Chart {
            title: format!("{label}: training episode return"),
            x_label: "frames".into(),
            series: vec![Series {
                label: "return (moving avg)".into(),
                color: PALETTE[2],
                points: reward,
                dots: false,
            }],
            y_range: None,
        },
    ];
    save_charts(&charts, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_differ_even_for_a_flat_or_single_point_series() {
        for (lo, hi) in [(10.0, 10.0), (3200.0, 3200.0), (0.0, 0.0), (99.99, 100.01)] {
            let (a, b) = axis_range(lo, hi);
            let t = ticks(a, b);
            assert!(t.len() >= 2, "{lo}..{hi}: {t:?}");
            let mut labels: Vec<&String> = t.iter().map(|(_, l)| l).collect();
            labels.dedup();
            assert_eq!(labels.len(), t.len(), "{lo}..{hi}: {t:?}");
        }
        assert_eq!(fmt_tick(3200.0, 50.0), "3200");
        assert_eq!(fmt_tick(0.4, 0.2), "0.4");
        assert_eq!(fmt_tick(1.5e6, 5e5), "1.5M");
    }

    #[test]
    fn ticks_are_round_numbers() {
        assert_eq!(tick_step(100.0), 20.0);
        assert_eq!(tick_step(1.0), 0.2);
        assert_eq!(tick_step(3e6), 5e5);
    }

    #[test]
    fn moving_average_of_a_step() {
        let p: Vec<(f64, f64)> = (0..6)
            .map(|i| (i as f64, if i < 3 { 0.0 } else { 3.0 }))
            .collect();
        let m = moving_average(&p, 3);
        assert_eq!(m[2].1, 0.0);
        assert_eq!(m[3].1, 1.0);
        assert_eq!(m[5].1, 3.0);
    }

    #[test]
    fn a_chart_draws_its_lines() {
        let c = Chart {
            title: "t".into(),
            x_label: "frames".into(),
            series: vec![Series {
                label: "a".into(),
                color: PALETTE[1],
                points: vec![(0.0, 0.0), (10.0, 1.0)],
                dots: false,
            }],
            y_range: None,
        };
        let img = draw_chart(&c);
        assert_eq!(img.dimensions(), (W, H));
        assert!(img.pixels().any(|p| *p == PALETTE[1]));
    }
}
