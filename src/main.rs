//! The `skycover` command line: a thin shell over the library. Its arguments are
//! [`skycover::cli::args`], what each subcommand does is [`skycover::cli::commands`].

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = skycover::cli::args::Cli::parse();
    match skycover::cli::commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
