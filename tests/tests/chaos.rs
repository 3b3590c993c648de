//! The chaos test, CI-sized: master + 3 workers as real processes, a seeded schedule of
//! worker kills and stalls, and one master kill resumed from its checkpoint; the champion
//! and every generation's figures must equal an undisturbed run's. The long version is
//! the `chaos` binary (RELIABILITY.md).

use std::time::Duration;

use eant_tests::chaos::{self, Plan};
use eant_tests::{binary, scratch};

#[test]
fn a_run_under_worker_and_master_faults_finds_the_undisturbed_champion() {
    let bin_dir = binary("eant-master").parent().unwrap().to_path_buf();
    let config = scratch(
        "chaos.toml",
        "generations = 4\nmax_population = 3\n[cmaes]\nmax_fevals = 10000\n",
    );
    let scratch_dir = config.parent().unwrap().to_path_buf();
    let reference = chaos::reference(&bin_dir, &config, &scratch_dir.join("chaos-reference"));
    let plan = Plan {
        seed: 7,
        config,
        workers: 3,
        lease_ttl: Duration::from_millis(1000),
        fault_interval: Duration::from_millis(1500),
        master_kills: 1,
        generations: 4,
        out: scratch_dir.join("chaos-run"),
        bin_dir,
        deadline: Duration::from_secs(600),
    };
    let report = chaos::run(&plan);
    println!("{report:?}");
    assert_eq!(
        report.faults.get("master killed, then resumed"),
        Some(&1),
        "{report:?}"
    );
    assert_eq!(report.master_starts, 2);
    assert!(report.faults_total() >= 4, "too few faults: {report:?}");
    assert!(
        report.jobs_requeued >= 1,
        "no fault cost a lease: {report:?}"
    );
    assert_eq!(report.jobs_given_up, 0, "{report:?}");
    assert_eq!(chaos::outcome(&plan.out), reference, "{report:?}");
}
