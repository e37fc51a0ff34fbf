//! The `prox-mc` command line: parsing, dispatch, and mapping errors to exit codes.

use clap::{Parser, Subcommand, ValueEnum};
use prox_mc::cmd;
use prox_mc::control::ControllerKind;
use prox_mc::{Error, exit};
use std::path::PathBuf;
use std::process::ExitCode;

const EXIT_CODES: &str = "Exit codes:
  0  done (and every threshold gate passed)
  1  a threshold gate failed (tune: no feasible candidate)
  2  invalid input or usage (nothing is written)
  3  I/O failure
  4  internal failure (or a CPU without the instructions this build needs)
  5  interrupted (SIGINT/SIGTERM): what is complete is kept; `run --resume` continues";

#[derive(Parser)]
#[command(name = "prox-mc", version, about = "Monte Carlo robustness analysis of spacecraft 6-DOF proximity control", after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a campaign file's nominal scenario with every listed controller; print the
    /// paper's Table 2/3 comparison and write runs.parquet, trace.parquet, the figures
    /// (fig_*.png and .svg) and report.html.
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
        /// draw no figures; report.html is still written
        #[arg(long)]
        no_plots: bool,
    },
    /// Run a Monte Carlo campaign: fly every sampled scenario with every controller and
    /// write runs.parquet, summary.parquet, paired.parquet, sensitivity.parquet,
    /// manifest.json, the figures, report.html and, with thresholds, thresholds.json and
    /// junit.xml.
    #[command(after_help = EXIT_CODES)]
    Run {
        #[command(flatten)]
        args: RunArgs,
        /// continue the interrupted campaign in the output directory (same file, --runs,
        /// --seed and --shard)
        #[arg(long)]
        resume: bool,
        /// fly only slice K of N (K from 0), e.g. 0/3; merge the slices with `merge`
        #[arg(long, value_parser = prox_mc::campaign::Shard::parse)]
        shard: Option<prox_mc::campaign::Shard>,
        /// also write runs as a Hive-partitioned dataset, runs/controller=*/part-*.parquet
        #[arg(long)]
        hive: bool,
        /// stop at the first 256-run chunk where every gate is decided, flying at most the
        /// campaign's runs (or --runs): the flag form of `runs: {max: N, until: decided}`
        #[arg(long)]
        until_decided: bool,
    },
    /// Merge the outputs of `run --shard K/N` (same campaign, every run exactly once) into
    /// the runs.parquet, summary.parquet and manifest of a single-machine run.
    #[command(after_help = EXIT_CODES)]
    Merge {
        /// the shards' output directories
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// output directory
        #[arg(long)]
        out: PathBuf,
        /// overwrite the files prox-mc writes in a non-empty output directory
        #[arg(long)]
        force: bool,
        /// also write runs as a Hive-partitioned dataset, runs/controller=*/part-*.parquet
        #[arg(long)]
        hive: bool,
        /// draw no figures; report.html is still written
        #[arg(long)]
        no_plots: bool,
    },
    /// Validate a campaign or a tune file without running it; print it fully resolved
    /// (defaults filled in) and an estimate of its run time on this machine.
    #[command(after_help = EXIT_CODES)]
    Check {
        /// campaign file, or tune file (it has a `base` key) (YAML)
        file: PathBuf,
        #[arg(long)]
        runs: Option<u64>,
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Tune one controller's gains: fly every candidate of a grid, random or
    /// Latin-hypercube search on the same scenarios (optionally with successive halving)
    /// and write tune.parquet, tune_runs.parquet, best.yaml, manifest.json, the figures
    /// and report.html. Exit code 1 when no candidate is feasible.
    #[command(after_help = EXIT_CODES)]
    Tune {
        #[command(flatten)]
        args: RunArgs,
        /// another tune's output directory (same base campaign, seed, objective and
        /// constraints): the CMA-ES progress figure draws its best on the same scenarios
        #[arg(long, value_name = "DIR")]
        compare: Option<PathBuf>,
    },
    /// Re-fly one run of a campaign from its keyed streams: print its metrics (equal to
    /// that run's rows of runs.parquet) and write its runs.parquet and trace.parquet.
    #[command(after_help = EXIT_CODES)]
    Replay {
        /// campaign file (YAML)
        file: PathBuf,
        /// the run to re-fly (0-based, below the campaign's runs)
        #[arg(long)]
        run: u64,
        /// the campaign's number of runs, if it was flown with `--runs` [default: the
        /// file's `runs`]
        #[arg(long)]
        runs: Option<u64>,
        /// only this controller [default: every listed controller]
        #[arg(long, value_enum)]
        controller: Option<ControllerArg>,
        /// campaign seed [default: the file's `seed`]
        #[arg(long)]
        seed: Option<u64>,
        /// output directory [default: results/<name>/replay-<run>/]
        #[arg(long)]
        out: Option<PathBuf>,
        /// overwrite the files prox-mc writes in a non-empty output directory
        #[arg(long)]
        force: bool,
        /// also write the run's drawn scenario as a fixed campaign file, scenario.yaml,
        /// that `prox-mc sim` flies to the same bits
        #[arg(long)]
        as_yaml: bool,
    },
    /// Print the JSON Schema of the campaign format (for editors and validators;
    /// campaigns/campaign.schema.json ships it).
    Schema {
        /// the schema of tune files instead (campaigns/tune.schema.json)
        #[arg(long)]
        tune: bool,
    },
}

/// The arguments of `run` and `tune`.
#[derive(clap::Args)]
struct RunArgs {
    /// campaign file, or tune file for `tune` (YAML)
    file: PathBuf,
    /// number of runs (scenarios; per candidate for `tune`) [default: the file's `runs`]
    #[arg(long)]
    runs: Option<u64>,
    /// campaign seed [default: the (base) campaign's `seed`]
    #[arg(long)]
    seed: Option<u64>,
    /// output directory [default: results/<name>/]
    #[arg(long)]
    out: Option<PathBuf>,
    /// no progress bar
    #[arg(long)]
    quiet: bool,
    /// overwrite the files prox-mc writes in a non-empty output directory
    #[arg(long)]
    force: bool,
    /// draw no figures (the fastest CI runs); report.html is still written
    #[arg(long)]
    no_plots: bool,
}

/// A controller named on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum ControllerArg {
    /// the adaptive finite-time controller
    Aft,
    /// the PD-type H-infinity controller
    #[value(name = "pd_hinf")]
    PdHinf,
}

impl From<ControllerArg> for ControllerKind {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::Aft => Self::Aft,
            ControllerArg::PdHinf => Self::PdHinf,
        }
    }
}

impl RunArgs {
    fn run_options(self) -> (PathBuf, cmd::run::RunOptions) {
        let Self { file, runs, seed, out, quiet, force, no_plots } = self;
        (file, cmd::run::RunOptions { runs, seed, out, quiet, force, no_plots, ..Default::default() })
    }

    fn tune_options(self) -> (PathBuf, cmd::tune::TuneOptions) {
        let Self { file, runs, seed, out, quiet, force, no_plots } = self;
        (file, cmd::tune::TuneOptions { runs, seed, out, quiet, force, no_plots, compare: None })
    }
}

fn fail(e: Error) -> ExitCode {
    if matches!(e, Error::AlreadyComplete { .. }) {
        println!("{e}"); // not a failure: the exit code is the finished campaign's
    } else {
        eprintln!("error: {e}");
    }
    ExitCode::from(e.exit_code())
}

/// The exit code of a command's result, after printing its report.
fn done<T>(result: Result<T, Error>, report: impl FnOnce(&T) -> (String, bool)) -> ExitCode {
    match result {
        Ok(o) => {
            let (text, passed) = report(&o);
            print!("{text}");
            ExitCode::from(if passed { exit::OK } else { exit::GATE_FAILED })
        }
        Err(e) => fail(e),
    }
}

#[cfg(all(target_os = "linux", target_arch = "x86_64", target_feature = "avx2"))]
mod cpu_guard;

fn main() -> ExitCode {
    cmd::record_invocation(std::env::args());
    let cli = Cli::parse();
    if let Err(value) = prox_mc::sim::lane_width() {
        let rule = "the lane-group width must be 1, 4 or 8 (README, \"Benchmarks, profile and step size\")";
        return fail(Error::refused("PROX_MC_LANE_WIDTH", format!("= {value:?}"), rule));
    }
    if let Err((value, rule)) = prox_mc::sim::instruction_set() {
        let rule = format!("{rule} (README, \"Build profile and CI\")");
        return fail(Error::refused("PROX_MC_ISA", format!("= {value:?}"), rule));
    }
    match cli.command {
        Command::Sim { file, out, force, no_plots } => {
            done(cmd::sim::sim(&file, out.as_deref(), force, no_plots), |o| (cmd::sim::report(o), true))
        }
        Command::Run { args, resume, shard, hive, until_decided } => {
            let (file, mut opts) = args.run_options();
            (opts.resume, opts.shard, opts.hive, opts.until_decided) = (resume, shard, hive, until_decided);
            done(cmd::run::run(&file, &opts), |d| (cmd::run::report(d), d.outcome.passed()))
        }
        Command::Check { file, runs, seed } => {
            done(cmd::check::check(&file, runs, seed), |o| (cmd::check::report(o), true))
        }
        Command::Tune { args, compare } => {
            let (file, mut opts) = args.tune_options();
            opts.compare = compare;
            done(cmd::tune::tune(&file, &opts), |d| (cmd::tune::report(d), d.outcome.best().is_some()))
        }
        Command::Replay { file, run, runs, controller, seed, out, force, as_yaml } => {
            let opts = cmd::replay::ReplayOptions {
                run,
                runs,
                controller: controller.map(Into::into),
                seed,
                out,
                force,
                as_yaml,
            };
            done(cmd::replay::replay(&file, &opts), |o| (cmd::replay::report(o), true))
        }
        Command::Merge { dirs, out, force, hive, no_plots } => {
            done(cmd::merge::merge(&dirs, &out, force, cmd::merge::MergeOptions { hive, no_plots }), |d| {
                (cmd::merge::report(d), d.outcome.passed())
            })
        }
        Command::Schema { tune } => done(Ok(cmd::schema::schema(tune)), |s| (s.clone(), true)),
    }
}
