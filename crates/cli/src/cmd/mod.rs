//! One module per subcommand.

mod bench;
mod envs;
mod train;

use crate::CliError;
use crate::args::{BenchCommand, Cli, Command};

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Train(a) => train::run(a),
        Command::Envs(a) => envs::run(a),
        Command::Bench(BenchCommand::Update(a)) => bench::update(a),
    }
}
