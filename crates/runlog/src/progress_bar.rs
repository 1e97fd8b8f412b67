//! Progress on stderr: a one-line bar redrawn in place on a terminal, and one plain line every
//! 30 s when stderr is redirected (a log file, a cluster job), so no run is silent until it ends.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Seconds between two progress lines when stderr is not a terminal.
pub const LINE_EVERY: Duration = Duration::from_secs(30);

/// Steps done, steps/s, ETA, the recent return and success rate.
#[derive(Debug)]
pub struct ProgressBar {
    total: u64,
    start: Instant,
    last_draw: Option<Instant>,
    terminal: bool,
}

impl ProgressBar {
    /// A bar for `total` steps: redrawn in place on a terminal, a line every [`LINE_EVERY`] otherwise.
    pub fn new(total: u64) -> Self {
        Self { total, start: Instant::now(), last_draw: None, terminal: std::io::stderr().is_terminal() }
    }

    /// Redraws the bar if 100 ms passed since the last draw (on a terminal), or prints a line
    /// if [`LINE_EVERY`] passed (otherwise). `success` is NaN where episodes cannot succeed.
    pub fn update(&mut self, done: u64, recent_return: f64, success: f64) {
        let now = Instant::now();
        let due = if self.terminal {
            done >= self.total || self.last_draw.is_none_or(|t| now.duration_since(t) >= Duration::from_millis(100))
        } else {
            now.duration_since(self.last_draw.unwrap_or(self.start)) >= LINE_EVERY
        };
        if !due {
            return;
        }
        self.last_draw = Some(now);
        let el = self.start.elapsed().as_secs_f64().max(1e-9);
        let rate = done as f64 / el;
        let eta = if rate > 0.0 { (self.total.saturating_sub(done)) as f64 / rate } else { 0.0 };
        let ret = if recent_return.is_finite() { format!("{recent_return:.1}") } else { "-".into() };
        let succ = if success.is_finite() { format!(" success(100) {success:.2}") } else { String::new() };
        let mut e = std::io::stderr();
        if self.terminal {
            let frac = done as f64 / self.total.max(1) as f64;
            let filled = ((frac * 30.0) as usize).min(30);
            let _ = write!(
                e,
                "\r[{}{}] {done}/{} {rate:.0} steps/s ETA {eta:.0}s return(10) {ret}{succ}   ",
                "#".repeat(filled),
                " ".repeat(30 - filled),
                self.total
            );
            let _ = e.flush();
        } else {
            let pct = 100.0 * done as f64 / self.total.max(1) as f64;
            let _ =
                writeln!(e, "progress: {done}/{} steps ({pct:.0}%), {rate:.0} steps/s, ETA {eta:.0} s, return(10) {ret}{succ}", self.total);
        }
    }

    /// Erases the bar (on a terminal).
    pub fn finish(&mut self) {
        if self.terminal {
            let _ = write!(std::io::stderr(), "\r{}\r", " ".repeat(100));
        }
    }
}
