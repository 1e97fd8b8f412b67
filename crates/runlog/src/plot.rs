//! Line plots with a shaded band per series, as SVG text; the CLI rasterises the same
//! [`Figure`] to PNG.

use std::fmt::Write;

/// One line: x, the mean y, and the band around it (`lo ≤ y ≤ hi`).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// RGB colour.
    pub color: [u8; 3],
    /// X values.
    pub x: Vec<f64>,
    /// Y values (the mean over seeds).
    pub y: Vec<f64>,
    /// Lower band edge (e.g. the minimum over seeds); empty for no band.
    pub lo: Vec<f64>,
    /// Upper band edge; empty for no band.
    pub hi: Vec<f64>,
    /// Dashed line (used for reference curves).
    pub dashed: bool,
}

/// A plot: title, axis labels and series.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title above the plot.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// One line under the plot saying what the lines and bands are (empty for none).
    pub caption: String,
}

/// Font sizes [px] of a figure's texts, shared by the SVG and the PNG.
pub mod sizes {
    /// The title.
    pub const TITLE: f64 = 18.0;
    /// The axis labels.
    pub const AXIS: f64 = 15.0;
    /// Tick labels.
    pub const TICK: f64 = 13.0;
    /// Legend labels.
    pub const LEGEND: f64 = 13.0;
    /// The caption.
    pub const CAPTION: f64 = 12.0;
}

/// Where legend labels start, right of the plot area [px] (after a 24 px swatch).
pub const LEGEND_TEXT_X: f64 = 42.0;

/// A width estimate for SVG text (DejaVu Sans averages about 0.58 em per character), so the
/// SVG's frame leaves room without measuring glyphs.
pub fn estimate_width(text: &str, size: f64) -> f64 {
    0.58 * size * text.chars().count() as f64
}

/// Plot-area geometry shared by the SVG and PNG renderers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Picture width [px].
    pub width: f64,
    /// Picture height [px].
    pub height: f64,
    /// Left, right, top and bottom margins [px].
    pub margins: [f64; 4],
    /// Data range `[x0, x1, y0, y1]`.
    pub range: [f64; 4],
}

impl Frame {
    /// Maps a data point to pixels.
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        let [l, r, t, b] = self.margins;
        let [x0, x1, y0, y1] = self.range;
        (
            l + (x - x0) / (x1 - x0).max(1e-12) * (self.width - l - r),
            self.height - b - (y - y0) / (y1 - y0).max(1e-12) * (self.height - t - b),
        )
    }
}

/// Up to about `n` round tick values covering `[lo, hi]`.
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + step * 1e-9 {
        out.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        t += step;
    }
    out
}

/// Labels for a list of ticks in one style: all in M, all in k, or all plain, each with the
/// fewest decimals that tell the ticks apart (`0, 20k, 40k`; `0, 0.5M, 1M`; `0.25, 0.5`).
pub fn tick_labels(ticks: &[f64]) -> Vec<String> {
    let top = ticks.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (div, unit) = if top >= 1e6 {
        (1e6, "M")
    } else if top >= 1e4 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let exact = |d: i32| {
        ticks.iter().all(|v| {
            let x = v / div * 10f64.powi(d);
            (x - x.round()).abs() < 1e-6 * x.abs().max(1.0)
        })
    };
    let decimals = (0..=4).find(|&d| exact(d)).unwrap_or(4) as usize;
    ticks
        .iter()
        .map(|v| {
            let x = v / div;
            if x == 0.0 { "0".to_string() } else { format!("{x:.decimals$}{unit}") }
        })
        .collect()
}

impl Figure {
    /// The frame this figure is drawn in at `width × height` px, with room on the right for
    /// the legend as wide as `measure(label, size)` [px] says the longest label is (at most
    /// 40% of the width) and room below for the caption.
    pub fn frame(&self, width: f64, height: f64, measure: &dyn Fn(&str, f64) -> f64) -> Frame {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for (i, &x) in s.x.iter().enumerate() {
                for y in [Some(s.y[i]), s.lo.get(i).copied(), s.hi.get(i).copied()].into_iter().flatten().filter(|v| v.is_finite()) {
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
                if x.is_finite() {
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                }
            }
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if y1 - y0 < 1e-9 {
            (y0, y1) = (y0 - 0.5, y1 + 0.5);
        }
        let pad = 0.05 * (y1 - y0);
        let legend = self.series.iter().map(|s| measure(&s.label, sizes::LEGEND)).fold(0.0f64, f64::max);
        let right = (legend + LEGEND_TEXT_X + 12.0).clamp(40.0, 0.4 * width);
        let bottom = if self.caption.is_empty() { 56.0 } else { 78.0 };
        Frame { width, height, margins: [78.0, right, 44.0, bottom], range: [x0.min(0.0), x1, y0 - pad, y1 + pad] }
    }

    /// The largest size ≤ `size` at which `text` fits `room` [px] (at least 60% of `size`).
    pub fn fit(text: &str, size: f64, room: f64, measure: &dyn Fn(&str, f64) -> f64) -> f64 {
        let w = measure(text, size);
        if w <= room { size } else { (size * room / w.max(1e-9)).max(0.6 * size) }
    }

    /// The figure as a standalone SVG document.
    pub fn to_svg(&self, width: f64, height: f64) -> String {
        let f = self.frame(width, height, &estimate_width);
        let mut s = svg_head(width, height, &self.title);
        let [l, r, t, b] = f.margins;
        let xt = ticks(f.range[0], f.range[1], 6);
        for (tx, label) in xt.iter().zip(tick_labels(&xt)) {
            let (px, _) = f.to_px(*tx, f.range[2]);
            let _ = writeln!(s, r##"<line x1="{px:.1}" y1="{t}" x2="{px:.1}" y2="{:.1}" stroke="#e5e5e5"/>"##, height - b);
            let _ = writeln!(s, r#"<text x="{px:.1}" y="{:.1}" text-anchor="middle">{label}</text>"#, height - b + 18.0);
        }
        let yt = ticks(f.range[2], f.range[3], 6);
        for (ty, label) in yt.iter().zip(tick_labels(&yt)) {
            let (_, py) = f.to_px(f.range[0], *ty);
            let _ = writeln!(s, r##"<line x1="{l}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#e5e5e5"/>"##, width - r);
            let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{label}</text>"#, l - 6.0, py + 4.5);
        }
        let _ = writeln!(
            s,
            r#"<rect x="{l}" y="{t}" width="{:.1}" height="{:.1}" fill="none" stroke="black"/>"#,
            width - l - r,
            height - t - b
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="{}" text-anchor="middle">{}</text>"#,
            l + (width - l - r) / 2.0,
            height - b + 40.0,
            sizes::AXIS,
            esc(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate(20,{:.1}) rotate(-90)" font-size="{}" text-anchor="middle">{}</text>"#,
            t + (height - t - b) / 2.0,
            sizes::AXIS,
            esc(&self.y_label)
        );
        if !self.caption.is_empty() {
            let size = Self::fit(&self.caption, sizes::CAPTION, width - 16.0, &estimate_width);
            let _ = writeln!(
                s,
                r#"<text x="8" y="{:.1}" font-size="{size:.1}" fill="rgb(70,70,70)">{}</text>"#,
                height - 10.0,
                esc(&self.caption)
            );
        }
        for (k, se) in self.series.iter().enumerate() {
            let col = format!("rgb({},{},{})", se.color[0], se.color[1], se.color[2]);
            if !se.lo.is_empty() {
                let mut pts: Vec<(f64, f64)> =
                    se.x.iter().zip(&se.hi).filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| f.to_px(*x, *y)).collect();
                pts.extend(se.x.iter().zip(&se.lo).rev().filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| f.to_px(*x, *y)));
                let _ = writeln!(s, r#"<polygon points="{}" fill="{col}" fill-opacity="0.18" stroke="none"/>"#, points(&pts));
            }
            let pts: Vec<(f64, f64)> =
                se.x.iter().zip(&se.y).filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| f.to_px(*x, *y)).collect();
            let dash = if se.dashed { r#" stroke-dasharray="6,4""# } else { "" };
            let _ = writeln!(s, r#"<polyline points="{}" fill="none" stroke="{col}" stroke-width="2"{dash}/>"#, points(&pts));
            let ly = t + 14.0 + 22.0 * k as f64;
            let lx = width - r + 12.0;
            let _ = writeln!(s, r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{col}" stroke-width="3"{dash}/>"#, lx + 24.0);
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}" font-size="{}">{}</text>"#,
                width - r + LEGEND_TEXT_X,
                ly + 4.5,
                sizes::LEGEND,
                esc(&se.label)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}

/// One row of an [`IntervalChart`]: a label and an estimate with its interval.
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalRow {
    /// Row label, left of the plot.
    pub label: String,
    /// RGB colour of the interval bar.
    pub color: [u8; 3],
    /// The point estimate.
    pub point: f64,
    /// Lower end of the interval.
    pub lo: f64,
    /// Upper end of the interval.
    pub hi: f64,
}

impl IntervalRow {
    /// A row drawing `e` (point and interval) under `label`.
    pub fn new(label: String, color: [u8; 3], e: crate::stats::Estimate) -> Self {
        Self { label, color, point: e.point, lo: e.lo, hi: e.hi }
    }
}

/// rliable's interval plot: one horizontal bar per row from `lo` to `hi`, a tick at the point.
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalChart {
    /// Title above the plot.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// The rows, top to bottom.
    pub rows: Vec<IntervalRow>,
    /// The x range; `None` fits the intervals.
    pub x_range: Option<[f64; 2]>,
    /// A dashed vertical reference line (0.5 for probabilities of improvement).
    pub reference: Option<f64>,
    /// One line under the plot saying what the bars are.
    pub caption: String,
}

impl IntervalChart {
    /// Picture height [px] for `width`: 34 px per row plus margins.
    pub fn height(&self) -> f64 {
        (44.0 + 34.0 * self.rows.len() as f64 + if self.caption.is_empty() { 56.0 } else { 78.0 }).max(180.0)
    }

    /// The frame: the left margin holds the longest row label as `measure` sizes it.
    pub fn frame(&self, width: f64, measure: &dyn Fn(&str, f64) -> f64) -> Frame {
        let left = (self.rows.iter().map(|r| measure(&r.label, sizes::LEGEND)).fold(0.0f64, f64::max) + 16.0).clamp(60.0, 0.45 * width);
        let [x0, x1] = self.x_range.unwrap_or_else(|| {
            let lo = self.rows.iter().map(|r| r.lo).filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
            let hi = self.rows.iter().map(|r| r.hi).filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max);
            if lo.is_finite() && hi > lo { [lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)] } else { [lo - 1.0, lo + 1.0] }
        });
        let bottom = if self.caption.is_empty() { 56.0 } else { 78.0 };
        Frame { width, height: self.height(), margins: [left, 24.0, 44.0, bottom], range: [x0, x1, 0.0, self.rows.len().max(1) as f64] }
    }

    /// The chart as a standalone SVG document.
    pub fn to_svg(&self, width: f64) -> String {
        let f = self.frame(width, &estimate_width);
        let height = f.height;
        let [l, r, t, b] = f.margins;
        let mut s = svg_head(width, height, &self.title);
        let xt = ticks(f.range[0], f.range[1], 6);
        for (tx, label) in xt.iter().zip(tick_labels(&xt)) {
            let (px, _) = f.to_px(*tx, 0.0);
            let _ = writeln!(s, r##"<line x1="{px:.1}" y1="{t}" x2="{px:.1}" y2="{:.1}" stroke="#e5e5e5"/>"##, height - b);
            let _ = writeln!(s, r#"<text x="{px:.1}" y="{:.1}" text-anchor="middle">{label}</text>"#, height - b + 18.0);
        }
        if let Some(x) = self.reference {
            let (px, _) = f.to_px(x, 0.0);
            let _ =
                writeln!(s, r##"<line x1="{px:.1}" y1="{t}" x2="{px:.1}" y2="{:.1}" stroke="#555" stroke-dasharray="5,4"/>"##, height - b);
        }
        let n = self.rows.len() as f64;
        for (k, row) in self.rows.iter().enumerate() {
            let y = n - k as f64 - 0.5;
            let col = format!("rgb({},{},{})", row.color[0], row.color[1], row.color[2]);
            let ((x0, py), (x1, _)) = (f.to_px(row.lo, y), f.to_px(row.hi, y));
            if x0.is_finite() && x1.is_finite() {
                let _ = writeln!(
                    s,
                    r#"<rect x="{x0:.1}" y="{:.1}" width="{:.1}" height="16" fill="{col}" fill-opacity="0.45"/>"#,
                    py - 8.0,
                    (x1 - x0).max(1.0)
                );
            }
            let (pp, _) = f.to_px(row.point, y);
            if pp.is_finite() {
                let _ = writeln!(
                    s,
                    r#"<line x1="{pp:.1}" y1="{:.1}" x2="{pp:.1}" y2="{:.1}" stroke="{col}" stroke-width="3"/>"#,
                    py - 10.0,
                    py + 10.0
                );
            }
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" font-size="{}" text-anchor="end">{}</text>"#,
                l - 8.0,
                py + 4.5,
                sizes::LEGEND,
                esc(&row.label)
            );
        }
        let _ = writeln!(
            s,
            r#"<rect x="{l}" y="{t}" width="{:.1}" height="{:.1}" fill="none" stroke="black"/>"#,
            width - l - r,
            height - t - b
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="{}" text-anchor="middle">{}</text>"#,
            l + (width - l - r) / 2.0,
            height - b + 40.0,
            sizes::AXIS,
            esc(&self.x_label)
        );
        if !self.caption.is_empty() {
            let size = Figure::fit(&self.caption, sizes::CAPTION, width - 16.0, &estimate_width);
            let _ = writeln!(
                s,
                r#"<text x="8" y="{:.1}" font-size="{size:.1}" fill="rgb(70,70,70)">{}</text>"#,
                height - 10.0,
                esc(&self.caption)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}

/// An SVG document's opening: the element, a white background and the title (shrunk to fit).
fn svg_head(width: f64, height: f64, title: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="DejaVu Sans, sans-serif" font-size="{}">"#,
        sizes::TICK
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let size = Figure::fit(title, sizes::TITLE, width - 16.0, &estimate_width);
    let _ = writeln!(s, r#"<text x="{}" y="26" font-size="{size:.1}" text-anchor="middle">{}</text>"#, width / 2.0, esc(title));
    s
}

fn points(p: &[(f64, f64)]) -> String {
    p.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect::<Vec<_>>().join(" ")
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 100_000.0, 5), vec![0.0, 20_000.0, 40_000.0, 60_000.0, 80_000.0, 100_000.0]);
        // One style per axis: never "1k / 1500 / 2k".
        assert_eq!(tick_labels(&[0.0, 20_000.0, 40_000.0, 100_000.0]), ["0", "20k", "40k", "100k"]);
        assert_eq!(tick_labels(&[0.0, 500_000.0, 1_000_000.0]), ["0", "0.5M", "1.0M"]);
        assert_eq!(tick_labels(&[1000.0, 1500.0, 2000.0]), ["1000", "1500", "2000"]);
        assert_eq!(tick_labels(&[0.0, 0.25, 0.5]), ["0", "0.25", "0.50"]);
        assert_eq!(tick_labels(&[-1500.0, -1000.0, -500.0]), ["-1500", "-1000", "-500"]);
    }

    #[test]
    fn svg_has_one_polyline_per_series_and_a_band_when_asked() {
        let fig = Figure {
            title: "t".into(),
            x_label: "steps".into(),
            y_label: "reward".into(),
            series: vec![
                Series {
                    label: "a".into(),
                    color: [255, 0, 0],
                    x: vec![0.0, 1.0],
                    y: vec![0.0, 1.0],
                    lo: vec![-1.0, 0.0],
                    hi: vec![1.0, 2.0],
                    dashed: false,
                },
                Series {
                    label: "b<".into(),
                    color: [0, 0, 255],
                    x: vec![0.0, 1.0],
                    y: vec![1.0, 0.0],
                    lo: vec![],
                    hi: vec![],
                    dashed: true,
                },
            ],
            caption: "band = min-max".into(),
        };
        let svg = fig.to_svg(640.0, 400.0);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert_eq!(svg.matches("<polygon").count(), 1);
        assert!(svg.contains("b&lt;") && svg.starts_with("<svg"));
    }
}
