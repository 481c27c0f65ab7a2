//! Line charts with error bars, axes, tick labels, titles and a legend, drawn on a [`Canvas`]
//! with an 8×8 bitmap font (ASCII and β), for the evaluation's figures.
//!
//! A figure is a grid of [`Panel`]s sharing one legend; each panel has numeric x positions (β
//! values, say), one [`Series`] per policy, and an optional interval per point.

use super::canvas::{Canvas, Rgb};

/// Colours of successive series (matplotlib's `tab10`).
pub const PALETTE: [Rgb; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
];

/// One point of a series: x, y and an optional interval `(lo, hi)` around y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Position on the x axis.
    pub x: f64,
    /// Value.
    pub y: f64,
    /// Interval, drawn as an error bar.
    pub interval: Option<(f64, f64)>,
}

/// One line of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// Line colour.
    pub colour: Rgb,
    /// Points, in x order.
    pub points: Vec<Point>,
}

/// One chart.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel {
    /// Title above the plot area.
    pub title: String,
    /// Label under the x axis.
    pub x_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Draw a dashed line at y = 0 when it lies within the range.
    pub zero_line: bool,
}

const PW: usize = 360;
const PH: usize = 250;
const LEFT: f32 = 58.0;
const RIGHT: f32 = 12.0;
const TOP: f32 = 24.0;
const BOTTOM: f32 = 38.0;
const INK: Rgb = [40, 40, 40];
const GRID: Rgb = [225, 225, 225];

/// The glyph of `c`: ASCII, β, or a box for anything else.
fn glyph(c: char) -> [u8; 8] {
    use font8x8::legacy::{BASIC_LEGACY, GREEK_LEGACY};
    match c as u32 {
        n @ 0..=127 => BASIC_LEGACY[n as usize],
        n @ 0x390..=0x3C9 => GREEK_LEGACY[(n - 0x390) as usize],
        _ => [0xFF, 0x81, 0x81, 0x81, 0x81, 0x81, 0xFF, 0x00],
    }
}

/// Width of `s` in pixels.
pub fn text_width(s: &str) -> f32 {
    8.0 * s.chars().count() as f32
}

/// Draws `s` with its top-left corner at `(x, y)`.
pub fn text(c: &mut Canvas, x: f32, y: f32, s: &str, colour: Rgb) {
    for (k, ch) in s.chars().enumerate() {
        let g = glyph(ch);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..8 {
                if bits >> col & 1 == 1 {
                    c.put((x + 8.0 * k as f32) as i64 + col, y as i64 + row as i64, colour);
                }
            }
        }
    }
}

/// About five round tick values covering `[lo, hi]`.
pub fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step =
        [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label: as few decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize + 1 };
    let s = format!("{v:.decimals$}");
    let s =
        if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" { "0".into() } else { s }
}

fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
    (lo <= hi).then_some((lo, hi))
}

fn draw_panel(c: &mut Canvas, p: &Panel, x0: f32, y0: f32) {
    let (l, r, t, b) = (x0 + LEFT, x0 + PW as f32 - RIGHT, y0 + TOP, y0 + PH as f32 - BOTTOM);
    text(c, x0 + 0.5 * (PW as f32 - text_width(&p.title)), y0 + 6.0, &p.title, INK);
    text(c, 0.5 * (l + r - text_width(&p.x_label)), b + 22.0, &p.x_label, INK);
    let pts = || p.series.iter().flat_map(|s| s.points.iter());
    let (Some((xl, xh)), Some((yl, yh))) = (
        range(pts().map(|q| q.x)),
        range(pts().flat_map(|q| {
            let (a, z) = q.interval.unwrap_or((q.y, q.y));
            [q.y, a, z]
        })),
    ) else {
        text(c, l + 8.0, 0.5 * (t + b), "no data", INK);
        return;
    };
    let (xl, xh) = if xh > xl { (xl, xh) } else { (xl - 1.0, xh + 1.0) };
    let pad = if yh > yl { 0.06 * (yh - yl) } else { yl.abs().max(1.0) * 0.1 };
    let (yl, yh) = (yl - pad, yh + pad);
    let inset = 10.0;
    let px = |x: f64| l + inset + (r - l - 2.0 * inset) * ((x - xl) / (xh - xl)) as f32;
    let py = |y: f64| b - (b - t) * ((y - yl) / (yh - yl)) as f32;
    let yt = ticks(yl, yh);
    let step = if yt.len() > 1 { yt[1] - yt[0] } else { (yh - yl).max(1e-12) };
    for &v in &yt {
        let y = py(v);
        c.line((l, y), (r, y), 1.0, GRID);
        let s = tick_label(v, step);
        text(c, l - 4.0 - text_width(&s), y - 4.0, &s, INK);
    }
    let mut xs: Vec<f64> = pts().map(|q| q.x).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    // Few x positions (β values) are ticked each; many (a curve) get round ticks.
    if xs.len() > 12 {
        xs = ticks(xl, xh);
    }
    let xstep = xs.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    for &v in &xs {
        let x = px(v);
        c.line((x, b), (x, b + 4.0), 1.0, INK);
        let s = tick_label(v, if xstep.is_finite() { xstep } else { 1.0 });
        text(c, x - 0.5 * text_width(&s), b + 7.0, &s, INK);
    }
    if p.zero_line && yl < 0.0 && yh > 0.0 {
        let y = py(0.0);
        let mut x = l;
        while x < r {
            c.line((x, y), ((x + 5.0).min(r), y), 1.0, [120, 120, 120]);
            x += 10.0;
        }
    }
    c.line((l, b), (r, b), 1.0, INK);
    c.line((l, t), (l, b), 1.0, INK);
    for s in &p.series {
        for w in s.points.windows(2) {
            if w[0].y.is_finite() && w[1].y.is_finite() {
                c.line((px(w[0].x), py(w[0].y)), (px(w[1].x), py(w[1].y)), 1.6, s.colour);
            }
        }
        for q in &s.points {
            if let Some((a, z)) = q.interval.filter(|(a, z)| a.is_finite() && z.is_finite()) {
                let x = px(q.x);
                c.line((x, py(a)), (x, py(z)), 1.2, s.colour);
                c.line((x - 4.0, py(a)), (x + 4.0, py(a)), 1.2, s.colour);
                c.line((x - 4.0, py(z)), (x + 4.0, py(z)), 1.2, s.colour);
            }
            if q.y.is_finite() && s.points.len() <= 30 {
                c.disc(px(q.x), py(q.y), 3.0, s.colour);
            }
        }
    }
}

/// A figure of `panels`, `cols` per row, with one legend (every distinct non-empty series
/// label, in order of appearance) under them.
pub fn figure(panels: &[Panel], cols: usize) -> Canvas {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let mut legend: Vec<(String, Rgb)> = Vec::new();
    for s in panels.iter().flat_map(|p| &p.series) {
        if !s.label.is_empty() && !legend.iter().any(|(l, _)| *l == s.label) {
            legend.push((s.label.clone(), s.colour));
        }
    }
    let per_row = (cols * PW / 200).max(1);
    let legend_h = 16 * legend.len().div_ceil(per_row) + 8;
    let mut c = Canvas::new(cols * PW, rows * PH + legend_h, [255, 255, 255]);
    for (k, p) in panels.iter().enumerate() {
        draw_panel(&mut c, p, (k % cols * PW) as f32, (k / cols * PH) as f32);
    }
    for (k, (label, colour)) in legend.iter().enumerate() {
        let x = 20.0 + 200.0 * (k % per_row) as f32;
        let y = (rows * PH) as f32 + 4.0 + 16.0 * (k / per_row) as f32;
        c.line((x, y + 4.0), (x + 18.0, y + 4.0), 2.0, *colour);
        text(&mut c, x + 24.0, y, label, INK);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let t = ticks(0.0, 1.0);
        assert_eq!(t.len(), 6);
        assert!(t.iter().zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0]).all(|(a, b)| (a - b).abs() < 1e-12));
        let t = ticks(-3.7, 12.2);
        assert_eq!(t, vec![0.0, 5.0, 10.0]);
        assert_eq!(tick_label(0.5, 0.25), "0.5");
        assert_eq!(tick_label(-0.0, 0.2), "0");
        assert_eq!(tick_label(12.0, 5.0), "12");
    }

    #[test]
    fn text_sets_the_glyph_pixels() {
        let mut c = Canvas::new(20, 10, [255, 255, 255]);
        text(&mut c, 0.0, 0.0, "β", INK);
        let g = glyph('β');
        for (row, bits) in g.iter().enumerate() {
            for col in 0..8 {
                let on = c.get(col, row) == INK;
                assert_eq!(on, bits >> col & 1 == 1, "row {row} col {col}");
            }
        }
        assert_ne!(glyph('β'), glyph('?'));
    }

    #[test]
    fn a_figure_draws_every_series_colour() {
        let series = |k: usize| Series {
            label: format!("policy {k}"),
            colour: PALETTE[k],
            points: (0..5)
                .map(|i| Point {
                    x: f64::from(i) * 0.5 - 1.0,
                    y: f64::from(i + k as i32),
                    interval: Some((f64::from(i) - 0.5, f64::from(i) + 0.5)),
                })
                .collect(),
        };
        let p = Panel {
            title: "success".into(),
            x_label: "β".into(),
            series: vec![series(0), series(1)],
            zero_line: true,
        };
        let c = figure(&[p.clone(), p], 2);
        for (k, colour) in PALETTE.iter().take(2).enumerate() {
            let found = (0..c.w).any(|x| (0..c.h).any(|y| c.get(x, y) == *colour));
            assert!(found, "series {k} not drawn");
        }
    }
}
