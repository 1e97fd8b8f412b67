//! The local backend's live progress on stderr. On a terminal: one line per running run
//! (name, steps, steps/s, success over the last 100 episodes) and an overall line (runs done,
//! share of the work, time left), redrawn in place about once a second. Elsewhere (a log
//! file, a cluster job): one aggregate line every `every`. The numbers come from each running
//! run's `work/<name>/progress.csv`, which its `train` process appends to.

use super::{SweepPlan, SweepRun};
use std::io::{IsTerminal, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Relative cost of one env step of a configuration, for the share of the work done (a PPO
/// step costs far less than an off-policy one, which trains on every step).
pub(super) fn cost(plan: &SweepPlan, r: &SweepRun) -> f64 {
    let g = &plan.groups[r.group];
    let per_step = match g.algo.as_str() {
        "td3" => 1.3,
        "ddpg-s" => 0.65,
        "ppo" => 0.03,
        _ => 1.0,
    };
    g.steps.unwrap_or(1) as f64 * per_step
}

/// What the last row of a run's `progress.csv` says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Latest {
    /// Env steps so far.
    pub steps: u64,
    /// Success rate over the last 100 episodes (NaN where the env has none).
    pub success: f64,
    /// Env steps per second.
    pub steps_per_s: f64,
}

/// The last row of `progress.csv` at `path` (reading only its header and its last 8 KB).
pub(super) fn latest(path: &Path) -> Option<Latest> {
    let mut f = std::fs::File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    let mut head = vec![0u8; 4096.min(len as usize)];
    f.read_exact(&mut head).ok()?;
    let head = String::from_utf8_lossy(&head);
    let header: Vec<&str> = head.lines().next()?.split(',').collect();
    f.seek(SeekFrom::Start(len.saturating_sub(8192))).ok()?;
    let mut tail = String::new();
    f.read_to_string(&mut tail).ok()?;
    let last = tail.lines().rev().find(|l| !l.is_empty() && l.split(',').count() == header.len())?;
    let cells: Vec<&str> = last.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).and_then(|i| cells[i].parse::<f64>().ok());
    Some(Latest {
        steps: col("total_steps")? as u64,
        success: col("success_rate").unwrap_or(f64::NAN),
        steps_per_s: col("frame_per_second")?,
    })
}

/// `3 h 05 min`, `12 min`, `40 s`.
fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min", s / 60),
        _ => format!("{} h {:02} min", s / 3600, s % 3600 / 60),
    }
}

struct State {
    running: Vec<SweepRun>,
    done: usize,
    cost_done: f64,
    /// Lines of the live block now on the terminal.
    drawn: usize,
}

/// The progress of one local sweep; shared by its worker threads and its monitor.
pub(super) struct Progress<'a> {
    plan: &'a SweepPlan,
    work: PathBuf,
    logs: PathBuf,
    tty: bool,
    every: Duration,
    total: usize,
    cost_total: f64,
    t0: Instant,
    state: Mutex<State>,
}

impl<'a> Progress<'a> {
    /// Progress over the `todo` runs of `plan` in `out`; off a terminal a line every `every`.
    pub fn new(plan: &'a SweepPlan, out: &Path, todo: &[SweepRun], every: Duration) -> Self {
        Progress {
            plan,
            work: out.join("work"),
            logs: out.join("logs"),
            tty: std::io::stderr().is_terminal(),
            every: every.max(Duration::from_millis(100)),
            total: todo.len(),
            cost_total: todo.iter().map(|r| cost(plan, r)).sum::<f64>().max(f64::MIN_POSITIVE),
            t0: Instant::now(),
            state: Mutex::new(State { running: Vec::new(), done: 0, cost_done: 0.0, drawn: 0 }),
        }
    }

    /// How often the monitor redraws.
    pub fn interval(&self) -> Duration {
        if self.tty { Duration::from_secs(1) } else { self.every }
    }

    /// A worker took `run`.
    pub fn started(&self, run: &SweepRun) {
        self.state.lock().expect("progress").running.push(run.clone());
    }

    /// A worker finished `run` (or gave up on it): prints `lines(k, total, elapsed)` above the
    /// live block, `k` the run's 1-based place among the runs done.
    pub fn finished(&self, run: &SweepRun, lines: impl FnOnce(usize, usize, f64) -> Vec<String>) {
        let mut st = self.state.lock().expect("progress");
        st.running.retain(|r| r.name != run.name);
        st.done += 1;
        st.cost_done += cost(self.plan, run);
        let mut err = std::io::stderr().lock();
        self.clear(&mut st, &mut err);
        for l in lines(st.done, self.total, self.t0.elapsed().as_secs_f64()) {
            let _ = writeln!(err, "{l}");
        }
        if self.tty {
            self.draw(&mut st, &mut err);
        }
    }

    /// Redraws the live block (on a terminal) or prints the aggregate line.
    pub fn tick(&self) {
        let mut st = self.state.lock().expect("progress");
        let mut err = std::io::stderr().lock();
        if self.tty {
            self.clear(&mut st, &mut err);
            self.draw(&mut st, &mut err);
        } else {
            let _ = writeln!(err, "{}", self.summary(&st, true));
        }
    }

    /// Wipes the live block off the terminal.
    fn clear(&self, st: &mut State, err: &mut impl Write) {
        if self.tty && st.drawn > 0 {
            let _ = write!(err, "\x1b[{}A\x1b[J", st.drawn);
            st.drawn = 0;
        }
    }

    fn draw(&self, st: &mut State, err: &mut impl Write) {
        for r in &st.running {
            let _ = writeln!(err, "  {}", self.run_line(r));
        }
        let _ = writeln!(err, "{}", self.summary(st, false));
        st.drawn = st.running.len() + 1;
    }

    fn run_line(&self, r: &SweepRun) -> String {
        let planned = self.plan.groups[r.group].steps.map_or(String::new(), |s| format!("/{s}"));
        match latest(&self.work.join(&r.name).join("progress.csv")) {
            Some(l) => {
                let drives = super::report::has_success(&r.env);
                let success = if drives && l.success.is_finite() { format!(", success(100) {:.2}", l.success) } else { String::new() };
                format!("{} {}{planned} steps, {:.0} steps/s{success}", r.name, l.steps, l.steps_per_s)
            }
            None => format!("{} starting", r.name),
        }
    }

    /// The overall line: runs done, the share of the work, the time left, where the logs are;
    /// with `runs`, the running runs too (the one-line form off a terminal).
    fn summary(&self, st: &State, runs: bool) -> String {
        let partial: f64 = st
            .running
            .iter()
            .filter_map(|r| {
                let steps = self.plan.groups[r.group].steps? as f64;
                let l = latest(&self.work.join(&r.name).join("progress.csv"))?;
                Some(cost(self.plan, r) * (l.steps as f64 / steps).min(1.0))
            })
            .sum();
        let share = ((st.cost_done + partial) / self.cost_total).clamp(0.0, 1.0);
        let elapsed = self.t0.elapsed().as_secs_f64();
        let left =
            if share > 0.0 && share < 1.0 { format!(", about {} left", duration(elapsed * (1.0 - share) / share)) } else { String::new() };
        let running = if runs && !st.running.is_empty() {
            format!("; {}", st.running.iter().map(|r| self.run_line(r)).collect::<Vec<_>>().join("; "))
        } else {
            String::new()
        };
        format!(
            "sweep: {}/{} runs done, {} running, {:.0}% of the work in {}{left}{running} (each run's output: {})",
            st.done,
            self.total,
            st.running.len(),
            100.0 * share,
            duration(elapsed),
            self.logs.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latest_reads_the_last_complete_row_and_durations_read_well() {
        let p = std::env::temp_dir().join(format!("crest-progress-{}.csv", std::process::id()));
        let mut text = String::from("log_dir,frame_per_second,episode_reward,total_steps,success_rate\n");
        for k in 1..2000u64 {
            text.push_str(&format!("x,{},1.0,{},0.25\n", 100 + k, k * 10));
        }
        text.push_str("x,5,1.0"); // a row being written
        std::fs::write(&p, &text).unwrap();
        assert_eq!(latest(&p), Some(Latest { steps: 19_990, success: 0.25, steps_per_s: 2099.0 }));
        let _ = std::fs::remove_file(&p);
        assert_eq!(latest(Path::new("/nonexistent/progress.csv")), None);
        assert_eq!([duration(40.4), duration(754.0), duration(11_100.0)], ["40 s", "12 min", "3 h 05 min"]);
    }
}
