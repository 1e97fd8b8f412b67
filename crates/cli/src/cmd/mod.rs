//! One module per subcommand.

mod bench;
pub mod common;
pub mod drive;
mod envs;
pub mod eval;
pub mod fidelity;
pub mod plot;
mod render;
mod reproduce;
mod sweep;
pub mod train;

use crate::CliError;
use crate::args::{BenchCommand, Cli, Command};

/// The most threads a command may use.
pub const MAX_THREADS: usize = 1024;

pub use common::check_new_file;

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<(), CliError> {
    let threads = match &cli.command {
        Command::Train(a) => a.threads,
        Command::Bench(BenchCommand::Update(a)) => a.threads,
        _ => 1,
    };
    if threads == 0 || threads > MAX_THREADS {
        return Err(CliError::input(format!("--threads must lie in 1..={MAX_THREADS}, got {threads}")));
    }
    // One pool for everything that runs in parallel (twin critics, halves of a matrix product,
    // env copies), sized once. The command itself runs on a pool thread, so that each of the
    // many small fork-joins of an update wakes no sleeping thread from outside the pool.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| CliError::runtime(format!("thread pool: {e}")))?;
    crest_nn::matmul::set_threads(threads);
    pool.install(|| run_command(cli))
}

fn run_command(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Train(a) => train::run(a),
        Command::Config(a) => train::print_config(a),
        Command::Envs(a) => envs::run(a),
        Command::Bench(BenchCommand::Update(a)) => bench::update(a),
        Command::Bench(BenchCommand::Sim(a)) => drive::bench_sim(a),
        Command::Bench(BenchCommand::Coreset(a)) => bench::coreset(a),
        Command::Maps(a) => drive::maps(a),
        Command::Trace(a) => drive::trace(a),
        Command::Render(a) => render::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Fidelity(a) => fidelity::run(a),
    }
}
