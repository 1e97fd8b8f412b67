//! `crest-rl plot`, and the learning-curve figures `reproduce` writes: episode reward and success
//! rate against env steps, one line per algorithm (mean over seeds, min–max band), optionally
//! with reference curves in the paper's CSV schema (dashed).

use crate::CliError;
use crate::args::PlotArgs;
use crest_runlog::plot::{Figure, Series, tick_label, ticks};
use crest_runlog::results::{Curve, interpolate, read_curve};
use crest_viz::{Anchor, Canvas};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Line colours, in series order.
pub const PALETTE: [[u8; 3]; 8] =
    [[31, 119, 180], [214, 39, 40], [44, 160, 44], [255, 127, 14], [148, 103, 189], [140, 86, 75], [227, 119, 194], [23, 190, 207]];

/// One labelled group of runs (the seeds of one algorithm), or one reference log.
pub struct Group {
    /// Legend label.
    pub label: String,
    /// One curve per seed.
    pub curves: Vec<Curve>,
    /// Drawn dashed, without a band.
    pub reference: bool,
}

/// Mean and min–max band of `curves` on a common grid of 100 steps.
fn aggregate(curves: &[Curve], pick: fn(&Curve) -> &Vec<f64>) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let end = curves.iter().filter_map(|c| c.steps.last().copied()).fold(0.0f64, f64::max);
    let start = curves.iter().filter_map(|c| c.steps.first().copied()).fold(f64::INFINITY, f64::min);
    let (mut x, mut y, mut lo, mut hi) = (vec![], vec![], vec![], vec![]);
    if !(end > 0.0 && start.is_finite()) {
        return (x, y, lo, hi);
    }
    for k in 0..=100 {
        let s = start + (end - start) * k as f64 / 100.0;
        let vals: Vec<f64> = curves.iter().filter_map(|c| interpolate(&c.steps, pick(c), s)).filter(|v| v.is_finite()).collect();
        if vals.is_empty() {
            continue;
        }
        x.push(s);
        y.push(vals.iter().sum::<f64>() / vals.len() as f64);
        lo.push(vals.iter().copied().fold(f64::INFINITY, f64::min));
        hi.push(vals.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    }
    (x, y, lo, hi)
}

/// The reward and success-rate figures of `groups`.
pub fn figures(groups: &[Group], title: &str) -> [Figure; 2] {
    let make = |metric: &str, pick: fn(&Curve) -> &Vec<f64>| Figure {
        title: format!("{title}: {metric}"),
        x_label: "env steps".into(),
        y_label: metric.into(),
        series: groups
            .iter()
            .enumerate()
            .map(|(i, g)| {
                let (x, y, lo, hi) = aggregate(&g.curves, pick);
                let band = !g.reference && g.curves.len() > 1;
                Series {
                    label: g.label.clone(),
                    color: PALETTE[i % PALETTE.len()],
                    x,
                    y,
                    lo: if band { lo } else { vec![] },
                    hi: if band { hi } else { vec![] },
                    dashed: g.reference,
                }
            })
            .collect(),
    };
    [make("episode reward (mean of last 100 episodes)", |c| &c.reward), make("success rate (last 100 episodes)", |c| &c.success)]
}

/// Text colour of the PNG figures (the SVG's default fill).
const INK: [u8; 3] = [0, 0, 0];

/// The largest of the text scales 2 and 1 at which every string of `texts` is at most `room` px wide.
fn fit_scale<'a>(texts: impl IntoIterator<Item = &'a str>, room: f64) -> u32 {
    if texts.into_iter().all(|s| Canvas::text_width(s, 2) - 2.0 <= room) { 2 } else { 1 }
}

/// Rasterises a figure to PNG: grid, band, lines, legend, and the SVG's text (see [`figure_canvas`]).
pub fn figure_png(fig: &Figure, width: u32, height: u32) -> Vec<u8> {
    crest_viz::encode_png(&figure_canvas(fig, width, height))
}

/// Draws a figure like [`Figure::to_svg`] does: grid, band, lines, legend swatches and labels,
/// title, axis labels and tick labels (same ticks and [`tick_label`] formatting), in the
/// built-in bitmap font. Each text (the tick labels of both axes together, the legend labels
/// together) is drawn at scale 2 where it fits its room and at scale 1 otherwise; positions
/// follow the SVG's, adjusted to the font's 7-row capitals.
pub fn figure_canvas(fig: &Figure, width: u32, height: u32) -> Canvas {
    let f = fig.frame(width as f64, height as f64);
    let mut c = Canvas::new(width, height, [255, 255, 255]);
    let [l, r, t, b] = f.margins;
    let (w, h) = (width as f64, height as f64);
    let (pw, ph) = (w - l - r, h - t - b);
    let cap = |k: u32| f64::from(crest_viz::font::ASCENT * k);
    let xt = ticks(f.range[0], f.range[1], 6);
    let yt = ticks(f.range[2], f.range[3], 6);
    for &tx in &xt {
        let (px, _) = f.to_px(tx, 0.0);
        c.polyline(&[[px, t], [px, h - b]], 1.0, [229, 229, 229]);
    }
    for &ty in &yt {
        let (_, py) = f.to_px(0.0, ty);
        c.polyline(&[[l, py], [w - r, py]], 1.0, [229, 229, 229]);
    }
    c.polyline(&[[l, t], [w - r, t], [w - r, h - b], [l, h - b], [l, t]], 1.0, [0, 0, 0]);
    for (k, s) in fig.series.iter().enumerate() {
        let px = |xs: &[f64], ys: &[f64]| -> Vec<[f64; 2]> {
            xs.iter().zip(ys).filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| f.to_px(*x, *y)).map(|(a, b)| [a, b]).collect()
        };
        if !s.lo.is_empty() {
            let mut band = px(&s.x, &s.hi);
            band.extend(px(&s.x, &s.lo).into_iter().rev());
            c.blend_polygons(&[band], s.color, 0.18);
        }
        let line = px(&s.x, &s.y);
        if s.dashed {
            c.dashed_polyline(&line, 2.0, 6.0, 4.0, s.color);
        } else {
            c.polyline(&line, 2.0, s.color);
        }
        let ly = t + 14.0 + 20.0 * k as f64;
        let swatch = [[w - r + 12.0, ly], [w - r + 36.0, ly]];
        if s.dashed {
            c.dashed_polyline(&swatch, 3.0, 6.0, 4.0, s.color);
        } else {
            c.polyline(&swatch, 3.0, s.color);
        }
    }

    // Title: centred over the plot area, baseline at y = 22 as in the SVG.
    let k = fit_scale([fig.title.as_str()], w - 8.0);
    c.text(l + pw / 2.0, 22.0, &fig.title, k, INK, Anchor::Center);
    // Axis labels: x centred under the plot (baseline at h - 12 as in the SVG), y rotated with
    // its baseline at x = 16 and centred on the plot's height.
    let k = fit_scale([fig.x_label.as_str()], pw);
    c.text(l + pw / 2.0, h - 12.0, &fig.x_label, k, INK, Anchor::Center);
    let ky = fit_scale([fig.y_label.as_str()], ph);
    c.text_vertical(16.0, t + ph / 2.0, &fig.y_label, ky, INK, Anchor::Center);
    // Tick labels, one scale for both axes: x centred under their grid lines with their tops
    // 6 px below the axis; y right-aligned 6 px left of the axis, centred on their grid lines,
    // clear of the y-axis label (whose descenders reach x = 16 + 2·scale).
    let xl: Vec<String> = xt.iter().map(|v| tick_label(*v)).collect();
    let yl: Vec<String> = yt.iter().map(|v| tick_label(*v)).collect();
    let spacing = if xt.len() > 1 { (f.to_px(xt[1], 0.0).0 - f.to_px(xt[0], 0.0).0).abs() } else { pw };
    let y_room = l - 6.0 - (16.0 + f64::from(crest_viz::font::DESCENT * ky)) - 3.0;
    let k = fit_scale(xl.iter().map(String::as_str), spacing - 8.0).min(fit_scale(yl.iter().map(String::as_str), y_room));
    for (&tx, label) in xt.iter().zip(&xl) {
        c.text(f.to_px(tx, 0.0).0, h - b + 6.0 + cap(k), label, k, INK, Anchor::Center);
    }
    for (&ty, label) in yt.iter().zip(&yl) {
        c.text(l - 6.0, f.to_px(0.0, ty).1 + cap(k) / 2.0, label, k, INK, Anchor::Right);
    }
    // Legend labels, 6 px right of the swatches and centred on them.
    let lx = w - r + 42.0;
    let k = fit_scale(fig.series.iter().map(|s| s.label.as_str()), w - lx - 4.0);
    for (i, s) in fig.series.iter().enumerate() {
        c.text(lx, t + 14.0 + 20.0 * i as f64 + cap(k) / 2.0, &s.label, k, INK, Anchor::Left);
    }
    c
}

/// Writes `<stem>_reward.{svg,png}` and `<stem>_success.{svg,png}` into `dir`; returns the file names.
pub fn write_figures(dir: &Path, stem: &str, figs: &[Figure; 2]) -> Result<Vec<String>, CliError> {
    let mut names = write_figure(dir, &format!("{stem}_reward"), &figs[0])?;
    names.extend(write_figure(dir, &format!("{stem}_success"), &figs[1])?);
    Ok(names)
}

/// Writes `<stem>.svg` and `<stem>.png` (900 × 520 px) into `dir`; returns the file names.
pub fn write_figure(dir: &Path, stem: &str, fig: &Figure) -> Result<Vec<String>, CliError> {
    let mut names = Vec::new();
    for ext in ["svg", "png"] {
        let name = format!("{stem}.{ext}");
        let bytes = if ext == "svg" { fig.to_svg(900.0, 520.0).into_bytes() } else { figure_png(fig, 900, 520) };
        crest_runlog::write_atomic(&dir.join(&name), &bytes)
            .map_err(|e| CliError::runtime(format!("cannot write {}: {e}", dir.join(&name).display())))?;
        names.push(name);
    }
    Ok(names)
}

/// Reference curves in the paper's schema: every `*.csv` in `dir` whose name starts with `prefix`.
pub fn reference_groups(dir: &Path, prefix: &str) -> Result<Vec<Group>, CliError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| CliError::input(format!("cannot read --reference {}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv") && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with(prefix)))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let curve = read_curve(&p).map_err(CliError::input)?;
            let label = format!("paper: {}", p.file_stem().unwrap_or_default().to_string_lossy());
            Ok(Group { label, curves: vec![curve], reference: true })
        })
        .collect()
}

/// `crest-rl plot RUN_DIR... --out DIR`: run directories are grouped by name with a trailing
/// `-s<seed>` removed (so `ddpg-s0`, `ddpg-s1` make one line); a `.csv` file is its own line.
pub fn run(a: PlotArgs) -> Result<(), CliError> {
    if a.runs.is_empty() {
        return Err(CliError::input("give at least one run directory or progress CSV"));
    }
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    for p in &a.runs {
        let (label, file, reference) = if p.is_dir() {
            let name = p.file_name().unwrap_or_default().to_string_lossy().to_string();
            let label = match name.rsplit_once("-s") {
                Some((stem, seed)) if !seed.is_empty() && seed.chars().all(|c| c.is_ascii_digit()) => stem.to_string(),
                _ => name,
            };
            (label, p.join("progress.csv"), false)
        } else {
            (format!("paper: {}", p.file_stem().unwrap_or_default().to_string_lossy()), p.clone(), true)
        };
        let curve = read_curve(&file).map_err(CliError::input)?;
        groups.entry(label.clone()).or_insert_with(|| Group { label, curves: vec![], reference }).curves.push(curve);
    }
    std::fs::create_dir_all(&a.out).map_err(|e| CliError::runtime(format!("cannot create {}: {e}", a.out.display())))?;
    let groups: Vec<Group> = groups.into_values().collect();
    let names = write_figures(&a.out, "curves", &figures(&groups, &a.title))?;
    println!("wrote {} in {}", names.join(", "), a.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figure(title: &str) -> Figure {
        Figure {
            title: title.into(),
            x_label: "env steps".into(),
            y_label: "success rate".into(),
            series: vec![
                Series {
                    label: "ddpg".into(),
                    color: PALETTE[0],
                    x: vec![0.0, 50_000.0, 100_000.0],
                    y: vec![0.0, 0.4, 0.8],
                    lo: vec![0.0, 0.3, 0.7],
                    hi: vec![0.1, 0.5, 0.9],
                    dashed: false,
                },
                Series {
                    label: "paper: td3".into(),
                    color: PALETTE[1],
                    x: vec![0.0, 100_000.0],
                    y: vec![0.1, 0.6],
                    lo: vec![],
                    hi: vec![],
                    dashed: true,
                },
            ],
        }
    }

    /// Pixels of colour `INK` in the rectangle `x0..x1 × y0..y1`, and their bounding box.
    fn ink(c: &Canvas, x0: u32, y0: u32, x1: u32, y1: u32) -> (usize, [u32; 4]) {
        let (mut n, mut bb) = (0, [u32::MAX, u32::MAX, 0, 0]);
        for y in y0..y1 {
            for x in x0..x1 {
                if c.pixel(x, y) == Some(INK) {
                    n += 1;
                    bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
                }
            }
        }
        (n, bb)
    }

    #[test]
    fn png_canvas_draws_the_svg_text() {
        let fig = figure("crest: success rate");
        let c = figure_canvas(&fig, 900, 520);
        let [l, r, t, b] = fig.frame(900.0, 520.0).margins;
        let (l, r, t, b) = (l as u32, r as u32, t as u32, b as u32);
        // Title above the plot, centred over it, at scale 2 (7 · 2 rows of capitals above y = 22).
        let (n, bb) = ink(&c, 0, 0, 900, t - 2);
        assert!(n > 0, "no title");
        assert_eq!((bb[1], bb[3]), (22 - 14, 21));
        let centre = l + (900 - l - r) / 2;
        assert!((bb[0] + bb[2]).abs_diff(2 * centre) <= 2, "title not centred: {bb:?}");
        // Without a title the same region is blank: the ink above is the title's.
        assert_eq!(ink(&figure_canvas(&figure(""), 900, 520), 0, 0, 900, t - 2).0, 0);
        // X tick labels and the x-axis label below the plot, y tick labels left of it, the rotated
        // y-axis label at the left edge, legend labels right of the swatches.
        assert!(ink(&c, l, 520 - b + 3, 900 - r, 520 - 24).0 > 0, "no x tick labels");
        assert!(ink(&c, l, 520 - 24, 900 - r, 520).0 > 0, "no x-axis label");
        assert!(ink(&c, 20, t, l - 2, 520 - b).0 > 0, "no y tick labels");
        let (n, bb) = ink(&c, 0, t, 20, 520 - b);
        assert!(n > 0 && bb[3] - bb[1] > bb[2] - bb[0], "no vertical y-axis label: {bb:?}");
        let (n, bb) = ink(&c, 900 - r + 40, t, 900, t + 60);
        assert!(n > 0 && bb[0] == 900 - r + 42, "no legend labels: {bb:?}");
        // The tick labels are the SVG's: the last x tick reads "100k", right-anchored text ends
        // 6 px left of the axis.
        let svg = fig.to_svg(900.0, 520.0);
        assert!(svg.contains(">100k<") && svg.contains(">0.8<"));
        assert_eq!(ink(&c, 20, t, l - 2, 520 - b).1[2], l - 7);
        // The PNG encodes the same canvas.
        assert_eq!(figure_png(&fig, 900, 520), crest_viz::encode_png(&c));
    }

    #[test]
    fn long_text_falls_back_to_scale_one() {
        let long = "x".repeat(100);
        let c = figure_canvas(&figure(&long), 900, 520);
        // 100 glyphs at scale 2 would not fit in 900 px; at scale 1 the capitals are 7 rows tall.
        let (n, bb) = ink(&c, 0, 0, 900, 38);
        assert!(n > 0);
        assert_eq!(bb[3] - bb[1] + 1, 5, "x-height of 'x' at scale 1");
        assert_eq!(bb[2] - bb[0] + 1, 6 * 100 - 1);
    }
}
