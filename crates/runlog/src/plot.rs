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

/// A compact number for tick labels (`20k`, `1M`, `0.5`).
pub fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 && (v / 1e6).fract() == 0.0 {
        format!("{}M", v / 1e6)
    } else if a >= 1e3 && (v / 1e3).fract() == 0.0 {
        format!("{}k", v / 1e3)
    } else if a >= 1e3 {
        format!("{:.0}", v)
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

impl Figure {
    /// The frame this figure is drawn in at `width × height` px.
    pub fn frame(&self, width: f64, height: f64) -> Frame {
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
        Frame { width, height, margins: [70.0, 170.0, 40.0, 50.0], range: [x0.min(0.0), x1, y0 - pad, y1 + pad] }
    }

    /// The figure as a standalone SVG document.
    pub fn to_svg(&self, width: f64, height: f64) -> String {
        let f = self.frame(width, height);
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let [l, r, t, b] = f.margins;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>"#,
            l + (width - l - r) / 2.0,
            esc(&self.title)
        );
        for tx in ticks(f.range[0], f.range[1], 6) {
            let (px, _) = f.to_px(tx, f.range[2]);
            let _ = writeln!(s, r##"<line x1="{px:.1}" y1="{t}" x2="{px:.1}" y2="{:.1}" stroke="#e5e5e5"/>"##, height - b);
            let _ = writeln!(s, r#"<text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"#, height - b + 16.0, tick_label(tx));
        }
        for ty in ticks(f.range[2], f.range[3], 6) {
            let (_, py) = f.to_px(f.range[0], ty);
            let _ = writeln!(s, r##"<line x1="{l}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#e5e5e5"/>"##, width - r);
            let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#, l - 6.0, py + 4.0, tick_label(ty));
        }
        let _ = writeln!(
            s,
            r#"<rect x="{l}" y="{t}" width="{:.1}" height="{:.1}" fill="none" stroke="black"/>"#,
            width - l - r,
            height - t - b
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            l + (width - l - r) / 2.0,
            height - 12.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate(16,{:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
            t + (height - t - b) / 2.0,
            esc(&self.y_label)
        );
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
            let ly = t + 14.0 + 20.0 * k as f64;
            let lx = width - r + 12.0;
            let _ = writeln!(s, r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{col}" stroke-width="3"{dash}/>"#, lx + 24.0);
            let _ = writeln!(s, r#"<text x="{}" y="{}">{}</text>"#, lx + 30.0, ly + 4.0, esc(&se.label));
        }
        s.push_str("</svg>\n");
        s
    }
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
        assert_eq!(tick_label(20_000.0), "20k");
        assert_eq!(tick_label(1_000_000.0), "1M");
        assert_eq!(tick_label(0.25), "0.25");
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
        };
        let svg = fig.to_svg(640.0, 400.0);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert_eq!(svg.matches("<polygon").count(), 1);
        assert!(svg.contains("b&lt;") && svg.starts_with("<svg"));
    }
}
