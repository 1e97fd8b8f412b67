//! `crest-rl plot`, and the learning-curve figures `reproduce` writes: episode reward and success
//! rate against env steps, one line per algorithm (mean over seeds, min–max band), optionally
//! with reference curves in the paper's CSV schema (dashed).

use crate::CliError;
use crate::args::PlotArgs;
use crest_runlog::plot::{Figure, Series};
use crest_runlog::results::{Curve, interpolate, read_curve};
use crest_viz::Canvas;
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

/// Rasterises a figure to PNG: grid, band, lines and legend swatches (the SVG carries the text).
pub fn figure_png(fig: &Figure, width: u32, height: u32) -> Vec<u8> {
    let f = fig.frame(width as f64, height as f64);
    let mut c = Canvas::new(width, height, [255, 255, 255]);
    let [l, r, t, b] = f.margins;
    let (w, h) = (width as f64, height as f64);
    for tx in crest_runlog::plot::ticks(f.range[0], f.range[1], 6) {
        let (px, _) = f.to_px(tx, 0.0);
        c.polyline(&[[px, t], [px, h - b]], 1.0, [229, 229, 229]);
    }
    for ty in crest_runlog::plot::ticks(f.range[2], f.range[3], 6) {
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
        c.polyline(&[[w - r + 12.0, ly], [w - r + 36.0, ly]], 3.0, s.color);
    }
    crest_viz::encode_png(&c)
}

/// Writes `<stem>_reward.{svg,png}` and `<stem>_success.{svg,png}` into `dir`; returns the file names.
pub fn write_figures(dir: &Path, stem: &str, figs: &[Figure; 2]) -> Result<Vec<String>, CliError> {
    let mut names = Vec::new();
    for (fig, metric) in figs.iter().zip(["reward", "success"]) {
        for ext in ["svg", "png"] {
            let name = format!("{stem}_{metric}.{ext}");
            let bytes = if ext == "svg" { fig.to_svg(900.0, 520.0).into_bytes() } else { figure_png(fig, 900, 520) };
            std::fs::write(dir.join(&name), bytes)
                .map_err(|e| CliError::runtime(format!("cannot write {}: {e}", dir.join(&name).display())))?;
            names.push(name);
        }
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
