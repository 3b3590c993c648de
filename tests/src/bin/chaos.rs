//! The long chaos run (RELIABILITY.md): rounds of a cluster run under a seeded fault
//! schedule until `--minutes` have passed, each round checked against the undisturbed
//! champion. Build the binaries it drives first:
//!   cargo build --release --bins && target/release/chaos --minutes 30

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Parser;
use eant_tests::chaos::{self, Plan};

#[derive(Parser)]
struct Args {
    /// Keep starting rounds until this many minutes have passed.
    #[arg(long, default_value_t = 30.0)]
    minutes: f64,
    /// Seeds the first round's fault schedule; round k uses seed + k.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 3)]
    workers: usize,
    /// Mean seconds between two worker faults (keep it above a job's length, or jobs
    /// rarely finish).
    #[arg(long, default_value_t = 8.0)]
    fault_interval: f64,
    #[arg(long, default_value_t = 2000)]
    lease_ttl_ms: u64,
    /// Master kills (each resumed) per round.
    #[arg(long, default_value_t = 2)]
    master_kills: usize,
    /// Generations of each round's run.
    #[arg(long, default_value_t = 6)]
    generations: u32,
    /// CMA-ES evaluations per optimisation.
    #[arg(long, default_value_t = 8000)]
    max_fevals: u64,
    /// The longest one round may take, in minutes.
    #[arg(long, default_value_t = 20.0)]
    round_minutes: f64,
    #[arg(long, default_value = "chaos-run")]
    out: PathBuf,
}

fn main() {
    let args = Args::parse();
    let bin_dir = std::env::current_exe()
        .expect("own path")
        .parent()
        .expect("a directory")
        .to_path_buf();
    std::fs::create_dir_all(&args.out).expect("the output directory");
    let config = args.out.join("chaos.toml");
    let toml = format!(
        "generations = {}\nmax_population = 6\n[cmaes]\nmax_fevals = {}\n",
        args.generations, args.max_fevals
    );
    std::fs::write(&config, toml).expect("the config");
    let reference = chaos::reference(&bin_dir, &config, &args.out.join("reference"));
    let started = Instant::now();
    let mut total = chaos::Report::default();
    let mut rounds = 0;
    let mut identical = 0;
    while started.elapsed() < Duration::from_secs_f64(args.minutes * 60.0) {
        let plan = Plan {
            seed: args.seed + rounds,
            config: config.clone(),
            workers: args.workers,
            lease_ttl: Duration::from_millis(args.lease_ttl_ms),
            fault_interval: Duration::from_secs_f64(args.fault_interval),
            master_kills: args.master_kills,
            generations: args.generations,
            out: args.out.join(format!("round-{rounds}")),
            bin_dir: bin_dir.clone(),
            deadline: Duration::from_secs_f64(args.round_minutes * 60.0),
        };
        let report = chaos::run(&plan);
        let same = chaos::outcome(&plan.out) == reference;
        rounds += 1;
        identical += usize::from(same);
        println!(
            "round {rounds}: seed {}, {:.0} s, faults {:?}, requeued {}, ignored {}, rejected {}, \
             given up {}, master starts {}, champion identical: {}",
            plan.seed,
            report.seconds,
            report.faults,
            report.jobs_requeued,
            report.results_ignored,
            report.results_rejected,
            report.jobs_given_up,
            report.master_starts,
            if same { "yes" } else { "NO" }
        );
        for (kind, n) in report.faults {
            *total.faults.entry(kind).or_default() += n;
        }
        total.jobs_requeued += report.jobs_requeued;
        total.results_ignored += report.results_ignored;
        total.results_rejected += report.results_rejected;
        total.jobs_given_up += report.jobs_given_up;
        total.workers_lost += report.workers_lost;
        total.master_starts += report.master_starts;
    }
    println!(
        "total: {rounds} rounds in {:.1} min; faults injected {} {:?}; jobs re-queued {}; \
         results ignored {}, rejected {}; jobs given up {}; workers dropped as lost {}; \
         master starts {}; champion identical in {identical} of {rounds} rounds",
        started.elapsed().as_secs_f64() / 60.0,
        total.faults_total(),
        total.faults,
        total.jobs_requeued,
        total.results_ignored,
        total.results_rejected,
        total.jobs_given_up,
        total.workers_lost,
        total.master_starts,
    );
    if identical != rounds as usize {
        std::process::exit(1);
    }
}
