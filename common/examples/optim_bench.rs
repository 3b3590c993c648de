//! CMA-ES (and IPOP, and the original EANT ES) on the reference test functions with the
//! reference protocol: x₀ = 3·1, σ₀ = 1 (Rastrigin 2), default λ, 7 seeds, success = an
//! iteration's best f < 1e-8, fevals = iterations × λ, a budget of 20,000·n fevals. One
//! JSON line per (strategy, function, n). `us_per_iteration` is the time spent in ask and
//! tell, the function's own evaluations excluded. Run with
//! `cargo run --release -p eant-common --example optim_bench [-- NAME…]`, where the names
//! pick functions (sphere, ellipsoid, rosenbrock, rastrigin), strategies (cmaes, ipop, es)
//! and dimensions (10, 30, 100); by default all of each. `lazy=F` sets CMA-ES's
//! `lazy_eigen_factor` (default 15). Each CMA-ES and IPOP run is repeated `repeats=R`
//! times (default 3; the ES once) and its fastest repetition timed: the runs are
//! deterministic, so repetitions do the same work and the minimum strips the VM's noise.

use std::hint::black_box;
use std::time::{Duration, Instant};

use eant_common::optim::testfn::{Function, evaluate};
use eant_common::optim::{
    Cmaes, CmaesSettings, EsSettings, Ipop, IpopSettings, Optimizer, SelfAdaptiveEs,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const SEEDS: u64 = 7;
const TIMING_REPEATS: usize = 3;
const TARGET: f64 = 1e-8;

struct Run {
    fevals: u64,
    iterations: u64,
    best_f: f64,
    success: bool,
    busy: Duration,
}

fn drive(opt: &mut dyn Optimizer, func: Function) -> Run {
    let mut fitness = Vec::new();
    let mut busy = Duration::ZERO;
    while opt.stopped().is_none() {
        let start = Instant::now();
        let candidates = opt.ask().expect("running");
        busy += start.elapsed();
        fitness.clear();
        fitness.extend(candidates.iter().map(|x| evaluate(func, black_box(x))));
        let start = Instant::now();
        opt.tell(&fitness).expect("finite fitness");
        busy += start.elapsed();
    }
    let best_f = opt.best().expect("evaluated").f;
    Run {
        fevals: opt.fevals(),
        iterations: opt.iterations(),
        best_f,
        success: best_f < TARGET,
        busy,
    }
}

/// `repeats` runs of each seed's optimiser; the results of one, the fastest time of all.
fn runs_of(repeats: usize, make: impl Fn(u64) -> Box<dyn Optimizer>, func: Function) -> Vec<Run> {
    (1..=SEEDS)
        .map(|seed| {
            let mut fastest = drive(make(seed).as_mut(), func);
            for _ in 1..repeats {
                let again = drive(make(seed).as_mut(), func);
                assert_eq!(
                    (again.fevals, again.best_f.to_bits()),
                    (fastest.fevals, fastest.best_f.to_bits()),
                    "a repeated run must repeat exactly"
                );
                fastest.busy = fastest.busy.min(again.busy);
            }
            fastest
        })
        .collect()
}

fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    Some(if values.len() % 2 == 1 {
        values[mid]
    } else {
        (values[mid - 1] + values[mid]) / 2.0
    })
}

fn json_number(value: Option<f64>) -> String {
    value.map_or("null".into(), |v| format!("{v}"))
}

fn report(strategy: &str, func: Function, n: usize, runs: &[Run]) {
    let successes = runs.iter().filter(|r| r.success).count();
    let fevals = median(
        runs.iter()
            .filter(|r| r.success)
            .map(|r| r.fevals as f64)
            .collect(),
    );
    let best = median(runs.iter().map(|r| r.best_f).collect());
    // The median over runs damps this VM's bursts of noise.
    let us_per_iteration = median(
        runs.iter()
            .map(|r| r.busy.as_secs_f64() * 1e6 / r.iterations as f64)
            .collect(),
    )
    .unwrap_or(f64::NAN);
    println!(
        "{{\"strategy\":\"{strategy}\",\"func\":\"{}\",\"n\":{n},\"runs\":{},\"successes\":{successes},\"median_fevals\":{},\"median_best_f\":{:.3e},\"us_per_iteration\":{:.2}}}",
        func.name(),
        runs.len(),
        json_number(fevals),
        best.unwrap_or(f64::NAN),
        us_per_iteration,
    );
}

fn settings(n: usize, lazy_eigen_factor: f64) -> CmaesSettings {
    CmaesSettings {
        max_fevals: Some(20_000 * n as u64),
        target_f: Some(TARGET),
        lazy_eigen_factor,
        ..CmaesSettings::default()
    }
}

fn main() {
    let wanted: Vec<String> = std::env::args().skip(1).collect();
    let lazy = wanted
        .iter()
        .find_map(|w| w.strip_prefix("lazy="))
        .map_or(CmaesSettings::default().lazy_eigen_factor, |f| {
            f.parse().expect("lazy=F takes a number")
        });
    let repeats = wanted
        .iter()
        .find_map(|w| w.strip_prefix("repeats="))
        .map_or(TIMING_REPEATS, |r| {
            r.parse().expect("repeats=R takes a whole number")
        });
    let picked = |group: &[&str], name: &str| {
        let named: Vec<&String> = wanted
            .iter()
            .filter(|w| group.contains(&w.as_str()))
            .collect();
        named.is_empty() || named.iter().any(|w| *w == name)
    };
    let funcs: Vec<&str> = Function::ALL.iter().map(|f| f.name()).collect();
    let strategy = |name| picked(&["cmaes", "ipop", "es"], name);
    for func in Function::ALL {
        if !picked(&funcs, func.name()) {
            continue;
        }
        let sigma0 = if func == Function::Rastrigin {
            2.0
        } else {
            1.0
        };
        for n in [10, 30, 100] {
            if !picked(&["10", "30", "100"], &n.to_string()) {
                continue;
            }
            let x0 = vec![3.0; n];
            if strategy("cmaes") {
                let make = |seed| -> Box<dyn Optimizer> {
                    let rng = ChaCha8Rng::seed_from_u64(seed);
                    Box::new(Cmaes::new(&x0, sigma0, &settings(n, lazy), rng).expect("valid"))
                };
                report("cmaes", func, n, &runs_of(repeats, make, func));
            }
            if func == Function::Rastrigin && n <= 30 && strategy("ipop") {
                let make = |seed| -> Box<dyn Optimizer> {
                    let rng = ChaCha8Rng::seed_from_u64(seed);
                    let restarts = IpopSettings::default();
                    Box::new(
                        Ipop::new(&x0, sigma0, &settings(n, lazy), &restarts, rng).expect("valid"),
                    )
                };
                report("ipop", func, n, &runs_of(repeats, make, func));
            }
            if !strategy("es") {
                continue;
            }
            let es_settings = EsSettings {
                population_factor: 7,
                generations: 20_000 / 7,
                max_fevals: Some(20_000 * n as u64),
                target_f: Some(TARGET),
                ..EsSettings::default()
            };
            let make = |seed| -> Box<dyn Optimizer> {
                let rng = ChaCha8Rng::seed_from_u64(seed);
                Box::new(SelfAdaptiveEs::new(&x0, sigma0, &es_settings, rng).expect("valid"))
            };
            let es = runs_of(1, make, func);
            report("es", func, n, &es);
        }
    }
}
