//! Consumes the command line and produces an exit code: 0 when the command
//! succeeded, 2 when it failed (the error is printed as `sparsph: ...`).

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = sparsph::cli::Args::parse();
    match sparsph::cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("sparsph: {err:#}");
            std::process::ExitCode::from(2)
        }
    }
}
