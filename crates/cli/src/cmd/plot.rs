//! `crest-rl plot`, and the learning-curve figures `reproduce` writes: episode reward and success
//! rate against env steps, one line per algorithm (mean over seeds, min–max band), optionally
//! with reference curves in the paper's CSV schema (dashed).

use crate::CliError;
use crate::args::PlotArgs;
use crest_runlog::plot::{Figure, IntervalChart, LEGEND_TEXT_X, Series, sizes, tick_labels, ticks};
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

/// Mean and min–max band of `curves` on a grid of 100 steps over the range every curve
/// covers, so each point averages all seeds (a curve that ends later does not pull the mean's
/// tail to its own values).
fn aggregate(curves: &[Curve], pick: fn(&Curve) -> &Vec<f64>) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let end = curves.iter().filter_map(|c| c.steps.last().copied()).fold(f64::INFINITY, f64::min);
    let start = curves.iter().filter_map(|c| c.steps.first().copied()).fold(f64::NEG_INFINITY, f64::max);
    let (mut x, mut y, mut lo, mut hi) = (vec![], vec![], vec![], vec![]);
    if !(end.is_finite() && start.is_finite() && end > start) {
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
    let band = if groups.iter().any(|g| !g.reference && g.curves.len() > 1) {
        "Lines: mean over seeds; shaded band: min to max over seeds. Dashed: reference logs (single runs)."
    } else {
        "Lines: one run each. Dashed: reference logs (single runs)."
    };
    let make = |metric: &str, pick: fn(&Curve) -> &Vec<f64>| Figure {
        caption: band.into(),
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

/// Rasterises a figure to PNG (see [`figure_canvas`]).
pub fn figure_png(fig: &Figure, width: u32, height: u32) -> Vec<u8> {
    crest_viz::encode_png(&figure_canvas(fig, width, height))
}

/// Draws a figure as [`Figure::to_svg`] lays it out: grid, bands, lines, legend, title, axis
/// and tick labels and the caption, in anti-aliased DejaVu Sans at the sizes of
/// [`crest_runlog::plot::sizes`]; a title or caption too wide for the picture is drawn smaller,
/// never clipped.
pub fn figure_canvas(fig: &Figure, width: u32, height: u32) -> Canvas {
    let measure = |s: &str, size: f64| crest_viz::label_width(s, size);
    let f = fig.frame(width as f64, height as f64, &measure);
    let mut c = Canvas::new(width, height, [255, 255, 255]);
    let [l, r, t, b] = f.margins;
    let (w, h) = (width as f64, height as f64);
    let (pw, ph) = (w - l - r, h - t - b);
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
        let ly = t + 14.0 + 22.0 * k as f64;
        let swatch = [[w - r + 12.0, ly], [w - r + 36.0, ly]];
        if s.dashed {
            c.dashed_polyline(&swatch, 3.0, 6.0, 4.0, s.color);
        } else {
            c.polyline(&swatch, 3.0, s.color);
        }
        c.label(w - r + LEGEND_TEXT_X, ly + 4.5, &s.label, sizes::LEGEND, INK, Anchor::Left);
    }
    let title = Figure::fit(&fig.title, sizes::TITLE, w - 16.0, &measure);
    c.label(w / 2.0, 26.0, &fig.title, title, INK, Anchor::Center);
    c.label(l + pw / 2.0, h - b + 40.0, &fig.x_label, sizes::AXIS, INK, Anchor::Center);
    c.label_vertical(20.0, t + ph / 2.0, &fig.y_label, Figure::fit(&fig.y_label, sizes::AXIS, ph, &measure), INK, Anchor::Center);
    for (&tx, label) in xt.iter().zip(tick_labels(&xt)) {
        c.label(f.to_px(tx, 0.0).0, h - b + 18.0, &label, sizes::TICK, INK, Anchor::Center);
    }
    for (&ty, label) in yt.iter().zip(tick_labels(&yt)) {
        c.label(l - 6.0, f.to_px(0.0, ty).1 + 4.5, &label, sizes::TICK, INK, Anchor::Right);
    }
    if !fig.caption.is_empty() {
        let size = Figure::fit(&fig.caption, sizes::CAPTION, w - 16.0, &measure);
        c.label(8.0, h - 10.0, &fig.caption, size, [70, 70, 70], Anchor::Left);
    }
    c
}

/// Draws an [`IntervalChart`] as its SVG lays it out, 900 px wide.
pub fn interval_canvas(ch: &IntervalChart, width: u32) -> Canvas {
    let measure = |s: &str, size: f64| crest_viz::label_width(s, size);
    let f = ch.frame(width as f64, &measure);
    let (w, h) = (width as f64, f.height);
    let mut c = Canvas::new(width, h as u32, [255, 255, 255]);
    let [l, r, t, b] = f.margins;
    let xt = ticks(f.range[0], f.range[1], 6);
    for &tx in &xt {
        let (px, _) = f.to_px(tx, 0.0);
        c.polyline(&[[px, t], [px, h - b]], 1.0, [229, 229, 229]);
    }
    if let Some(x) = ch.reference {
        let (px, _) = f.to_px(x, 0.0);
        c.dashed_polyline(&[[px, t], [px, h - b]], 1.5, 5.0, 4.0, [85, 85, 85]);
    }
    let n = ch.rows.len() as f64;
    for (k, row) in ch.rows.iter().enumerate() {
        let y = n - k as f64 - 0.5;
        let ((x0, py), (x1, _)) = (f.to_px(row.lo, y), f.to_px(row.hi, y));
        if x0.is_finite() && x1.is_finite() {
            let x1 = x1.max(x0 + 1.0);
            c.blend_polygons(&[vec![[x0, py - 8.0], [x1, py - 8.0], [x1, py + 8.0], [x0, py + 8.0]]], row.color, 0.45);
        }
        let (pp, _) = f.to_px(row.point, y);
        if pp.is_finite() {
            c.polyline(&[[pp, py - 10.0], [pp, py + 10.0]], 3.0, row.color);
        }
        c.label(l - 8.0, py + 4.5, &row.label, sizes::LEGEND, INK, Anchor::Right);
    }
    c.polyline(&[[l, t], [w - r, t], [w - r, h - b], [l, h - b], [l, t]], 1.0, [0, 0, 0]);
    let title = Figure::fit(&ch.title, sizes::TITLE, w - 16.0, &measure);
    c.label(w / 2.0, 26.0, &ch.title, title, INK, Anchor::Center);
    c.label(l + (w - l - r) / 2.0, h - b + 40.0, &ch.x_label, sizes::AXIS, INK, Anchor::Center);
    for (&tx, label) in xt.iter().zip(tick_labels(&xt)) {
        c.label(f.to_px(tx, 0.0).0, h - b + 18.0, &label, sizes::TICK, INK, Anchor::Center);
    }
    if !ch.caption.is_empty() {
        let size = Figure::fit(&ch.caption, sizes::CAPTION, w - 16.0, &measure);
        c.label(8.0, h - 10.0, &ch.caption, size, [70, 70, 70], Anchor::Left);
    }
    c
}

/// Writes `<stem>.svg` and `<stem>.png` of an interval chart into `dir`; returns the file names.
pub fn write_intervals(dir: &Path, stem: &str, ch: &IntervalChart) -> Result<Vec<String>, CliError> {
    let mut names = Vec::new();
    for ext in ["svg", "png"] {
        let name = format!("{stem}.{ext}");
        let bytes = if ext == "svg" { ch.to_svg(900.0).into_bytes() } else { crest_viz::encode_png(&interval_canvas(ch, 900)) };
        crest_runlog::write_atomic(&dir.join(&name), &bytes)
            .map_err(|e| CliError::runtime(format!("cannot write {}: {e}", dir.join(&name).display())))?;
        names.push(name);
    }
    Ok(names)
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
    if a.out.exists() && !a.out.is_dir() {
        return Err(CliError::input(format!("--out {} is a file; plot writes a folder of figures", a.out.display())));
    }
    if let Some(f) = ["curves_reward.png", "curves_reward.svg"].iter().map(|f| a.out.join(f)).find(|f| f.exists()) {
        return Err(CliError::input(format!("{} exists; choose a new --out", f.display())));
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
    let groups: Vec<Group> = groups.into_values().collect();
    let figs = figures(&groups, &a.title);
    // A new folder is written beside its final name and renamed once whole, so a failed plot
    // (a full disk) leaves no empty or half-filled folder behind.
    let names = if a.out.exists() {
        write_figures(&a.out, "curves", &figs)?
    } else {
        let mut tmp = a.out.as_os_str().to_owned();
        tmp.push(format!(".{}.tmp", std::process::id()));
        let tmp = PathBuf::from(tmp);
        let written = std::fs::create_dir_all(&tmp)
            .map_err(|e| CliError::input(format!("cannot create --out {}: {e}", a.out.display())))
            .and_then(|_| write_figures(&tmp, "curves", &figs))
            .and_then(|names| {
                std::fs::rename(&tmp, &a.out).map_err(|e| CliError::runtime(format!("cannot write {}: {e}", a.out.display())))?;
                Ok(names)
            });
        if written.is_err() {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        written?
    };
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
                    label: "DDPG-S (n=5)".into(),
                    color: PALETTE[0],
                    x: vec![0.0, 50_000.0, 100_000.0],
                    y: vec![0.0, 0.4, 0.8],
                    lo: vec![0.0, 0.3, 0.7],
                    hi: vec![0.1, 0.5, 0.9],
                    dashed: false,
                },
                Series {
                    label: "paper: tut-hard-td3-a-long-reference-name".into(),
                    color: PALETTE[1],
                    x: vec![0.0, 100_000.0],
                    y: vec![0.1, 0.6],
                    lo: vec![],
                    hi: vec![],
                    dashed: true,
                },
            ],
            caption: "Lines: mean over seeds; shaded band: min to max over seeds.".into(),
        }
    }

    /// Dark (text) pixels in the rectangle `x0..x1 × y0..y1`, and their bounding box.
    fn ink(c: &Canvas, x0: u32, y0: u32, x1: u32, y1: u32) -> (usize, [u32; 4]) {
        let (mut n, mut bb) = (0, [u32::MAX, u32::MAX, 0, 0]);
        for y in y0..y1.min(c.height()) {
            for x in x0..x1.min(c.width()) {
                if c.pixel(x, y).is_some_and(|p| p.iter().all(|&v| v < 110)) {
                    n += 1;
                    bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
                }
            }
        }
        (n, bb)
    }

    #[test]
    fn png_text_is_never_clipped_and_sits_where_the_svg_puts_it() {
        let title = "MetaDrive-Tut-Hard-v0 (paper): success rate over the last 100 training episodes, five seeds";
        let fig = figure(title);
        let c = figure_canvas(&fig, 900, 520);
        let measure = |s: &str, size: f64| crest_viz::label_width(s, size);
        let [l, r, t, b] = fig.frame(900.0, 520.0, &measure).margins;
        let (l, r, t, b) = (l as u32, r as u32, t as u32, b as u32);
        // The long title is shrunk to fit, centred, with blank columns at both picture edges.
        let (n, bb) = ink(&c, 0, 0, 900, t - 4);
        assert!(n > 0, "no title");
        assert!(bb[0] >= 4 && bb[2] <= 895, "title clipped: {bb:?}");
        assert!((bb[0] + bb[2]).abs_diff(900) <= 4, "title not centred: {bb:?}");
        // The legend's longest label fits: the right margin grew to hold it.
        let (n, bb) = ink(&c, 900 - r + 40, t, 900, t + 60);
        assert!(n > 0 && bb[2] < 899, "legend clipped: {bb:?}");
        // Tick labels, axis labels and the caption below and left of the plot.
        assert!(ink(&c, l, 520 - b + 4, 900 - r, 520 - b + 24).0 > 0, "no x tick labels");
        assert!(ink(&c, l, 520 - b + 26, 900 - r, 520 - b + 46).0 > 0, "no x-axis label");
        assert!(ink(&c, 30, t, l - 2, 520 - b).0 > 0, "no y tick labels");
        let (n, bb) = ink(&c, 0, t, 28, 520 - b);
        assert!(n > 0 && bb[3] - bb[1] > bb[2] - bb[0], "no vertical y-axis label: {bb:?}");
        assert!(ink(&c, 0, 500, 900, 520).0 > 0, "no caption");
        // The tick labels are the SVG's, in one style.
        let svg = fig.to_svg(900.0, 520.0);
        assert!(svg.contains(">100k<") && svg.contains(">20k<") && svg.contains(">0.8<"));
        assert!(svg.contains("min to max over seeds"));
        assert_eq!(figure_png(&fig, 900, 520), crest_viz::encode_png(&c));
    }
}
