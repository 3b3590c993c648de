//! The robustness table of EXPERIMENTS.md ("Pole balancing") is kept honest by its
//! record, `experiments/results/pole/robustness.json` (written by the `pole_robustness`
//! example): its totals follow from its per-solution steps, and a sample of solutions,
//! fragile and sturdy, rerun to the same steps.

use std::path::{Path, PathBuf};

use eant_common::genome::Genome;
use eant_tasks::pole::robust::NUDGED_STARTS;
use eant_tasks::pole::{LONG_STEPS, PoleKind, PoleSettings, PoleTask};
use serde_json::Value;

fn results() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/results/pole")
}

fn record() -> Value {
    let text = std::fs::read_to_string(results().join("robustness.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn the_robustness_totals_follow_from_each_solutions_steps() {
    let record = record();
    let presets = record.as_object().unwrap();
    assert_eq!(presets.len(), 6, "{:?}", presets.keys());
    for (preset, summary) in presets {
        let balanced = summary["balanced"].as_object().unwrap();
        assert_eq!(summary["solutions"].as_u64(), Some(balanced.len() as u64));
        let full = |v: &Value| v.as_u64() == Some(LONG_STEPS);
        let nudged = |r: &Value| r["nudged"].as_array().unwrap().iter().all(full);
        let count = |pass: &dyn Fn(&Value) -> bool| balanced.values().filter(|r| pass(r)).count();
        assert_eq!(
            summary["standard"].as_u64(),
            Some(count(&|r| full(&r["standard"])) as u64)
        );
        assert_eq!(
            summary["all_nudged_starts"].as_u64(),
            Some(count(&nudged) as u64),
            "{preset}"
        );
        assert_eq!(
            summary["float32_inputs"].as_u64(),
            Some(count(&|r| full(&r["float32"])) as u64)
        );
        assert_eq!(
            summary["both"].as_u64(),
            Some(count(&|r| nudged(r) && full(&r["float32"])) as u64)
        );
        for r in balanced.values() {
            assert_eq!(r["nudged"].as_array().unwrap().len(), NUDGED_STARTS);
        }
    }
}

#[test]
fn fragile_and_sturdy_solutions_rerun_to_their_recorded_steps() {
    let record = record();
    // DPV seed 1 topples from 8 nudged starts and with float32 inputs; seed 2 holds under
    // every perturbation; DPNV seed 6 topples from 8.
    for (preset, kind, seed) in [
        ("dpv", PoleKind::Dpv, 1),
        ("dpv", PoleKind::Dpv, 2),
        ("dpnv", PoleKind::Dpnv, 6),
    ] {
        let task = PoleTask::new(kind, PoleSettings::default());
        let path = results().join(format!("{preset}/{seed}.json"));
        let genome = Genome::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
        let rerun = serde_json::to_value(task.genome_robustness(&genome).unwrap()).unwrap();
        assert_eq!(
            rerun,
            record[preset]["balanced"][seed.to_string()],
            "{preset} {seed}"
        );
    }
}
