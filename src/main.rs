//! The `prox-mc` command line: parsing, dispatch, and mapping errors to exit codes.

use clap::{Parser, Subcommand};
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
    /// Validate a campaign without running it; print it fully resolved (defaults filled
    /// in) and an estimate of its run time on this machine.
    #[command(after_help = EXIT_CODES)]
    Check {
        /// campaign file (YAML)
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
    Tune(RunArgs),
    /// Re-fly one run of a campaign from its keyed streams: print its metrics (equal to
    /// that run's rows of runs.parquet) and write its runs.parquet and trace.parquet.
    #[command(after_help = EXIT_CODES)]
    Replay {
        /// campaign file (YAML)
        file: PathBuf,
        /// the run to re-fly (0-based, below the campaign's runs)
        #[arg(long)]
        run: u64,
        /// only this controller (aft or pd_hinf) [default: every listed controller]
        #[arg(long)]
        controller: Option<String>,
        /// campaign seed [default: the file's `seed`]
        #[arg(long)]
        seed: Option<u64>,
        /// output directory [default: results/<name>/replay-<run>/]
        #[arg(long)]
        out: Option<PathBuf>,
        /// overwrite the files prox-mc writes in a non-empty output directory
        #[arg(long)]
        force: bool,
    },
    /// Print the JSON Schema of the campaign format (for editors).
    Schema,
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

impl RunArgs {
    fn split(self) -> (PathBuf, prox_mc::campaign::RunOptions) {
        let Self { file, runs, seed, out, quiet, force, no_plots } = self;
        (file, prox_mc::campaign::RunOptions { runs, seed, out, quiet, force, no_plots, ..Default::default() })
    }
}

fn fail(e: prox_mc::Error) -> ExitCode {
    if matches!(e, prox_mc::Error::AlreadyComplete { .. }) {
        println!("{e}"); // not a failure: the exit code is the finished campaign's
    } else {
        eprintln!("error: {e}");
    }
    ExitCode::from(e.exit_code())
}

/// The start-up CPU check of an x86-64-v3 build (`.cargo/config.toml`; README, "Build
/// profile and CI"): before `main`, as an `.init_array` constructor that the dynamic
/// loader runs, CPUID and XGETBV are read and, if the CPU or the OS lacks any of AVX,
/// AVX2, FMA, BMI1, BMI2, F16C, LZCNT or MOVBE, prox-mc writes [`cpu_guard::MESSAGE`] to
/// stderr and exits with code 4, instead of dying of SIGILL at its first AVX instruction.
///
/// It is one `asm!` block because Rust cannot compile a single function for the baseline
/// target: anything written in Rust here (an iterator, a `Vec`, a format) may already
/// use AVX or BMI. The block uses only baseline instructions and Linux's `write` and
/// `exit_group` system calls. It checks x86-64-v3 only: a build for a newer CPU (say
/// `-C target-cpu=native` on an AVX-512 machine) is not covered. Tested under
/// `qemu-x86_64 -cpu Nehalem` and `-cpu SandyBridge` (tests/it/cli.rs).
#[cfg(all(target_os = "linux", target_arch = "x86_64", target_feature = "avx2"))]
mod cpu_guard {
    /// What an older CPU is told.
    pub static MESSAGE: &[u8] = b"error: this prox-mc was built for x86-64-v3 (the repository's .cargo/config.toml), and this CPU or its OS lacks one or more of AVX, AVX2, FMA, BMI1, BMI2, F16C, LZCNT, MOVBE; rebuild it with RUSTFLAGS=\"-C target-cpu=x86-64\" (README, \"Build profile and CI\")\n";

    /// CPUID leaf 1 ECX: FMA (12), MOVBE (22), OSXSAVE (27), AVX (28), F16C (29).
    const LEAF1_ECX: u32 = 1 << 12 | 1 << 22 | 1 << 27 | 1 << 28 | 1 << 29;
    /// CPUID leaf 7 sub-leaf 0 EBX: BMI1 (3), AVX2 (5), BMI2 (8).
    const LEAF7_EBX: u32 = 1 << 3 | 1 << 5 | 1 << 8;
    /// CPUID leaf 0x8000_0001 ECX: LZCNT (5).
    const EXT1_ECX: u32 = 1 << 5;

    extern "C" fn require_x86_64_v3() {
        // SAFETY: CPUID exists on every x86-64 CPU; XGETBV runs only once CPUID has
        // reported OSXSAVE; RBX, which the compiler reserves, is saved in R10 and restored
        // on the path that returns; every other register written is declared clobbered;
        // the failing path writes MESSAGE (a static) and ends the process.
        unsafe {
            std::arch::asm!(
                "mov r10, rbx",
                "xor eax, eax",
                "xor ecx, ecx",
                "cpuid",
                "cmp eax, 7",
                "jb 3f",
                "mov eax, 0x80000000",
                "xor ecx, ecx",
                "cpuid",
                "cmp eax, 0x80000001",
                "jb 3f",
                "mov eax, 1",
                "xor ecx, ecx",
                "cpuid",
                "and ecx, {leaf1}",
                "cmp ecx, {leaf1}",
                "jne 3f",
                "xor ecx, ecx",
                "xgetbv",
                "and eax, 6",
                "cmp eax, 6",
                "jne 3f",
                "mov eax, 7",
                "xor ecx, ecx",
                "cpuid",
                "and ebx, {leaf7}",
                "cmp ebx, {leaf7}",
                "jne 3f",
                "mov eax, 0x80000001",
                "xor ecx, ecx",
                "cpuid",
                "and ecx, {ext1}",
                "cmp ecx, {ext1}",
                "jne 3f",
                "mov rbx, r10",
                "jmp 4f",
                "3:",
                "mov eax, 1",
                "mov edi, 2",
                "mov rsi, r8",
                "mov rdx, r9",
                "syscall",
                "mov eax, 231",
                "mov edi, {code}",
                "syscall",
                "4:",
                leaf1 = const LEAF1_ECX,
                leaf7 = const LEAF7_EBX,
                ext1 = const EXT1_ECX,
                code = const prox_mc::exit::INTERNAL as u32,
                in("r8") MESSAGE.as_ptr(),
                in("r9") MESSAGE.len(),
                out("rax") _,
                out("rcx") _,
                out("rdx") _,
                out("rsi") _,
                out("rdi") _,
                out("r10") _,
                out("r11") _,
                options(nostack),
            );
        }
    }

    #[used]
    #[unsafe(link_section = ".init_array")]
    static REQUIRE: extern "C" fn() = require_x86_64_v3;
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Sim { file, out, force, no_plots } => {
            match prox_mc::nominal::run(&file, out.as_deref(), force, no_plots) {
                Ok(outcome) => {
                    println!("{}: {}", outcome.campaign.name, outcome.campaign.description.as_deref().unwrap_or(""));
                    println!("\n{}", outcome.table);
                    println!("wrote {}/", outcome.out_dir.display());
                    ExitCode::from(prox_mc::exit::OK)
                }
                Err(e) => fail(e),
            }
        }
        Command::Run { args, resume, shard, hive } => {
            let (file, mut opts) = args.split();
            (opts.resume, opts.shard, opts.hive) = (resume, shard, hive);
            match prox_mc::campaign::run(&file, &opts) {
                Ok(o) => {
                    print!("{}", prox_mc::report::run_outcome(&o));
                    ExitCode::from(if o.passed() { prox_mc::exit::OK } else { prox_mc::exit::GATE_FAILED })
                }
                Err(e) => fail(e),
            }
        }
        Command::Check { file, runs, seed } => match prox_mc::campaign::check(&file, runs, seed) {
            Ok(o) => {
                print!("{}", o.resolved_yaml);
                let step_s = o.campaign.sim.step_s;
                if step_s > prox_mc::config::DEFAULT_STEP_S {
                    println!(
                        "# note: sim.step_s = {} ms is coarser than the accuracy-matched default {} ms, the cheapest step whose metrics all stay within 0.1% of a 0.25 ms reference in the README's step study; coarser steps move some AFT steady-state metrics by more (in that study up to 0.65% at 1 ms, 6% at 2 ms)",
                        step_s * 1e3,
                        prox_mc::config::DEFAULT_STEP_S * 1e3
                    );
                }
                println!(
                    "# valid. estimated run time: {:.1} s ({} runs x {:.1} ms per run with {} controller(s), timed on {}, on {} thread(s))",
                    o.estimate_s,
                    o.campaign.runs,
                    o.run_s * 1e3,
                    o.campaign.controllers.len(),
                    if o.timed_runs == 1 { "run 0".to_string() } else { format!("runs 0-{}", o.timed_runs - 1) },
                    o.threads
                );
                ExitCode::from(prox_mc::exit::OK)
            }
            Err(e) => fail(e),
        },
        Command::Tune(args) => {
            let (file, opts) = args.split();
            match prox_mc::tune::run(&file, &opts) {
                Ok(o) => {
                    print!("{}", prox_mc::report::tune_outcome(&o));
                    ExitCode::from(if o.best().is_some() { prox_mc::exit::OK } else { prox_mc::exit::GATE_FAILED })
                }
                Err(e) => fail(e),
            }
        }
        Command::Replay { file, run, controller, seed, out, force } => {
            match prox_mc::replay::run(&file, run, controller.as_deref(), seed, out.as_deref(), force) {
                Ok(o) => {
                    print!("{}", prox_mc::replay::report(&o));
                    ExitCode::from(prox_mc::exit::OK)
                }
                Err(e) => fail(e),
            }
        }
        Command::Merge { dirs, out, force, hive, no_plots } => {
            match prox_mc::campaign::merge(&dirs, &out, force, prox_mc::campaign::Optional { hive, no_plots }) {
                Ok(o) => {
                    print!("{}", prox_mc::report::run_outcome(&o));
                    ExitCode::from(if o.passed() { prox_mc::exit::OK } else { prox_mc::exit::GATE_FAILED })
                }
                Err(e) => fail(e),
            }
        }
        Command::Schema => {
            println!("{}", prox_mc::config::json_schema());
            ExitCode::from(prox_mc::exit::OK)
        }
    }
}
