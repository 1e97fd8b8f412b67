//! `crest-rl`; everything is in the library (`lib.rs`).

fn main() -> std::process::ExitCode {
    crest_cli::main()
}
