//! The `prox-mc` command line: parsing, dispatch, and mapping errors to exit codes.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

const EXIT_CODES: &str = "Exit codes:
  0  done (and every threshold gate passed)
  1  a threshold gate failed
  2  invalid input or usage (nothing is written)
  3  I/O failure
  4  internal failure";

#[derive(Parser)]
#[command(name = "prox-mc", version, about = "Monte Carlo robustness analysis of spacecraft 6-DOF proximity control", after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a campaign file's nominal scenario with every listed controller; print the
    /// paper's Table 2/3 comparison and write runs.parquet and trace.parquet.
    #[command(after_help = EXIT_CODES)]
    Sim {
        /// campaign file (YAML)
        file: PathBuf,
        /// output directory [default: results/<name>/]
        #[arg(long)]
        out: Option<PathBuf>,
        /// overwrite the files prox-mc writes in a non-empty output directory
        #[arg(long)]
        force: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Sim { file, out, force } => match prox_mc::nominal::run(&file, out.as_deref(), force) {
            Ok(outcome) => {
                println!("{}: {}", outcome.campaign.name, outcome.campaign.description.as_deref().unwrap_or(""));
                println!("\n{}", outcome.table);
                println!("wrote {}/runs.parquet and trace.parquet", outcome.out_dir.display());
                ExitCode::from(prox_mc::exit::OK)
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(e.exit_code())
            }
        },
    }
}
