//! A one-line progress bar on stderr, shown only when stderr is a terminal.

use std::io::{IsTerminal, Write};
use std::time::Instant;

/// Steps done, steps/s, ETA and the recent return, redrawn at most 10 times a second.
#[derive(Debug)]
pub struct ProgressBar {
    total: u64,
    start: Instant,
    last_draw: Option<Instant>,
    enabled: bool,
}

impl ProgressBar {
    /// A bar for `total` steps; silent unless stderr is a terminal.
    pub fn new(total: u64) -> Self {
        Self { total, start: Instant::now(), last_draw: None, enabled: std::io::stderr().is_terminal() }
    }

    /// Redraws the bar if 100 ms passed since the last draw.
    pub fn update(&mut self, done: u64, recent_return: f64) {
        if !self.enabled {
            return;
        }
        let now = Instant::now();
        if self.last_draw.is_some_and(|t| now.duration_since(t).as_millis() < 100) && done < self.total {
            return;
        }
        self.last_draw = Some(now);
        let el = self.start.elapsed().as_secs_f64().max(1e-9);
        let rate = done as f64 / el;
        let eta = if rate > 0.0 { (self.total.saturating_sub(done)) as f64 / rate } else { 0.0 };
        let frac = done as f64 / self.total.max(1) as f64;
        let filled = (frac * 30.0) as usize;
        let ret = if recent_return.is_finite() { format!("{recent_return:.1}") } else { "-".into() };
        let mut e = std::io::stderr();
        let _ = write!(
            e,
            "\r[{}{}] {done}/{} {rate:.0} steps/s ETA {:.0}s return(10) {ret}   ",
            "#".repeat(filled),
            " ".repeat(30 - filled.min(30)),
            self.total,
            eta
        );
        let _ = e.flush();
    }

    /// Erases the bar.
    pub fn finish(&mut self) {
        if self.enabled {
            let _ = write!(std::io::stderr(), "\r{}\r", " ".repeat(100));
        }
    }
}
