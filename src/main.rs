//! Consumes the command line and produces an exit code: 0 when the command
//! succeeded (or printed its help), 2 when it failed; errors are printed as
//! `sparsph: ...` on standard error.

use clap::Parser;
use clap::error::ErrorKind;

fn main() -> std::process::ExitCode {
    let args = match sparsph::cli::Args::try_parse() {
        Ok(args) => args,
        Err(e) if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => {
            // A closed pipe (`| head`) is not an error of ours.
            let _ = e.print();
            return std::process::ExitCode::SUCCESS;
        }
        Err(e) => {
            let text = e.render().to_string();
            let text = text.strip_prefix("error: ").unwrap_or(&text);
            eprint!("sparsph: {text}");
            return std::process::ExitCode::from(2);
        }
    };
    match sparsph::cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("sparsph: {err:#}");
            std::process::ExitCode::from(2)
        }
    }
}
