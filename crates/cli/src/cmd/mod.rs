//! One module per subcommand.

mod bench;
pub mod drive;
mod envs;
mod eval;
pub mod fidelity;
mod plot;
mod render;
mod reproduce;
pub mod train;

use crate::CliError;
use crate::args::{BenchCommand, Cli, Command};

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<(), CliError> {
    let threads = match &cli.command {
        Command::Train(a) => a.threads,
        Command::Bench(BenchCommand::Update(a)) => a.threads,
        _ => 1,
    };
    if threads == 0 {
        return Err(CliError::input("--threads must be positive"));
    }
    // One pool for everything that runs in parallel (twin critics, env copies, gemm), sized once.
    rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().map_err(|e| CliError::runtime(format!("thread pool: {e}")))?;
    crest_nn::matmul::set_threads(threads);
    match cli.command {
        Command::Train(a) => train::run(a),
        Command::Envs(a) => envs::run(a),
        Command::Bench(BenchCommand::Update(a)) => bench::update(a),
        Command::Bench(BenchCommand::Sim(a)) => drive::bench_sim(a),
        Command::Maps(a) => drive::maps(a),
        Command::Trace(a) => drive::trace(a),
        Command::Render(a) => render::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Fidelity(a) => fidelity::run(a),
    }
}
