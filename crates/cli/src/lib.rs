//! `crest-rl`: the command line of crest-rl. The only crate that parses arguments.
//!
//! A library with a four-line `main.rs`, so that the fuzz targets (`fuzz/`) reach the parsers
//! of the files users hand it (`--config` TOML, action CSVs, reference logs, MetaDrive exports).

pub mod args;
pub mod cmd;
pub mod keys;
pub mod resolve;
pub mod signals;

use std::process::ExitCode;

/// A failure with the exit code it maps to: 2 for bad input, 1 for a run that failed.
#[derive(Debug)]
pub struct CliError {
    /// Process exit code.
    pub code: u8,
    /// One line for stderr.
    pub message: String,
}

impl CliError {
    /// Bad input: exit code 2.
    pub fn input(message: impl Into<String>) -> Self {
        Self { code: 2, message: message.into() }
    }
    /// A run that failed after it started: exit code 1.
    pub fn runtime(message: impl Into<String>) -> Self {
        Self { code: 1, message: message.into() }
    }
}

/// The whole program: parses the arguments, runs the command, prints one `error:` line on failure.
pub fn main() -> ExitCode {
    let cli = args::parse();
    if matches!(cli.command, args::Command::Train(_) | args::Command::Sweep(_) | args::Command::Reproduce(_)) {
        signals::install();
    }
    match cmd::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", e.message);
            ExitCode::from(e.code)
        }
    }
}
