//! One module per subcommand.

mod bench;
mod envs;
mod train;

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
    }
}
