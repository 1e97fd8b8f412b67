//! `crest-rl`: the command line of crest-rl. The only crate that parses arguments.

mod args;
mod cmd;
mod signals;
mod spec;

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

fn main() -> ExitCode {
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
