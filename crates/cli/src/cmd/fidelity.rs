//! `crest-rl fidelity`: the clone against real MetaDrive on the same scenarios
//! ([`crest_fidelity::study::run`]), with MetaDrive reached through `python/runtime/export_scenario.py`
//! in the venv. This file holds the process edge; the comparison and the report are the
//! crest-fidelity crate's.

use crate::CliError;
use crate::args::FidelityArgs;
use crate::cmd::common::parse_seeds;
use crest_fidelity::FidelityError;
use crest_fidelity::export::{Export, ExportRequest};
use std::process::{Command, Stdio};

/// The exporter, relative to the repo root.
pub const EXPORT_SCRIPT: &str = "python/runtime/export_scenario.py";

/// `crest-rl fidelity`.
pub fn run(a: FidelityArgs) -> Result<(), CliError> {
    let range = parse_seeds(&a.seeds)?;
    if a.steps == 0 {
        return Err(CliError::input("--steps must be positive"));
    }
    // The scenarios MetaDrive can export: checked here, not by a traceback of the exporter.
    let env = crate::cmd::common::drive_env(crest_fidelity::ENV_ID, &[])?;
    crate::cmd::common::check_scenarios(&env, crest_fidelity::ENV_ID, &format!("--seeds {}", a.seeds), *range.start(), *range.end())?;
    let seeds: Vec<u64> = range.collect();
    crate::cmd::check_new_file("--out", &a.out)?;
    let mut export = |r: &ExportRequest| run_exporter(r).map_err(|e| FidelityError::Exporter(e.message));
    let report = crest_fidelity::study::run(&seeds, a.steps as usize, &mut export, &mut |line| eprintln!("fidelity: {line}"))
        .map_err(|e| CliError::runtime(e.to_string()))?;
    crest_runlog::write_atomic(&a.out, report.markdown().as_bytes()).map_err(|e| CliError::runtime(format!("{}: {e}", a.out.display())))?;
    eprintln!("fidelity: wrote {} in {:.0} s", a.out.display(), report.wall_s);
    if a.json {
        println!("{}", serde_json::to_string(&report).map_err(|e| CliError::runtime(e.to_string()))?);
    }
    Ok(())
}

/// Runs the exporter on `request` (see the script's docstring) and reads its output.
pub fn run_exporter(request: &ExportRequest) -> Result<Export, CliError> {
    let root = crest_bridge::find_root().map_err(|e| CliError::runtime(e.to_string()))?;
    let python = crest_bridge::find_python(&root);
    if !python.is_file() {
        return Err(CliError::runtime(format!("no Python at {}: run scripts/setup-python", python.display())));
    }
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("crest-fidelity-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| CliError::runtime(format!("{}: {e}", dir.display())))?;
    let (req, out) = (dir.join("request.json"), dir.join("out.json"));
    let result = (|| {
        let body = serde_json::to_string(request).map_err(|e| CliError::runtime(e.to_string()))?;
        std::fs::write(&req, body).map_err(|e| CliError::runtime(format!("{}: {e}", req.display())))?;
        let o = Command::new(&python)
            .arg(root.join(EXPORT_SCRIPT))
            .arg(&req)
            .arg(&out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .output()
            .map_err(|e| CliError::runtime(format!("cannot run {}: {e}", python.display())))?;
        if !o.status.success() {
            let err = String::from_utf8_lossy(&o.stderr);
            let tail: Vec<&str> = err.lines().rev().take(12).collect::<Vec<_>>().into_iter().rev().collect();
            return Err(CliError::runtime(format!("{EXPORT_SCRIPT} failed ({}):\n{}", o.status, tail.join("\n"))));
        }
        let text = std::fs::read_to_string(&out).map_err(|e| CliError::runtime(format!("{}: {e}", out.display())))?;
        serde_json::from_str(&text).map_err(|e| CliError::runtime(format!("{}: {e}", out.display())))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crest_fidelity::ENV_ID;
    use crest_sim::geom::Vec2;
    use crest_sim::traffic::TrafficConfig;

    /// Real MetaDrive (the venv of scripts/setup-python): export seed 1000 and import it.
    #[test]
    fn export_and_import_metadrive_seed_1000() {
        let root = crest_bridge::find_root().unwrap();
        if !crest_bridge::find_python(&root).is_file() {
            eprintln!("skipped: no .venv (run scripts/setup-python)");
            return;
        }
        let out = run_exporter(&ExportRequest::scenarios(ENV_ID, &[1000])).unwrap();
        let s = &out.scenarios[0];
        assert_eq!(s.blocks, "IRXX");
        let sc = s.import().unwrap();
        let md = s.route_length;
        assert!((sc.map.route.length - md).abs() <= 0.01 * md, "{} vs {md}", sc.map.route.length);
        assert_eq!(sc.map.block_string(), "IRXX");
        assert_eq!(sc.traffic.len(), s.traffic.len());
        let w = sc.world(&TrafficConfig::default(), 1000, true).unwrap();
        assert!((w.ego_position() - Vec2::new(s.ego.position[0], s.ego.position[1])).norm() < 1e-6);
        assert!(w.contacts().on_lane && !w.contacts().out_of_road());
    }
}
