//! The robustness of every committed pole solution (EXPERIMENTS.md, "Pole balancing"):
//! each solution's 100,000-step balance from the 12 nudged starts and with float32
//! inputs (`eant_tasks::pole::robust`), per preset, as JSON on standard output.
//!   cargo run --release -p eant-tasks --example pole_robustness -- dpv dpnv ... \
//!     > experiments/results/pole/robustness.json
//! Each preset is `experiments/<preset>.toml` with its solutions in
//! `experiments/results/pole/<preset>/<seed>.json`; run from the repository's root.

use eant_common::genome::Genome;
use eant_tasks::pole::robust::{NUDGED_STARTS, Robustness};
use eant_tasks::pole::{PoleKind, PoleSettings, PoleTask};
use serde_json::json;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let presets: Vec<String> = std::env::args().skip(1).collect();
    if presets.is_empty() {
        return Err("name the presets, e.g. dpv dpnv".into());
    }
    let mut report = serde_json::Map::new();
    for preset in &presets {
        let text = std::fs::read_to_string(format!("experiments/{preset}.toml"))?;
        let config = eant_tasks::config_from_toml(&text)?;
        let kind = PoleKind::from_name(&config.task).ok_or("not a pole preset")?;
        let settings = PoleSettings::of(&config).ok_or("no [pole] settings")?;
        let task = PoleTask::new(kind, settings);
        let dir = format!("experiments/results/pole/{preset}");
        let mut seeds: Vec<u64> = std::fs::read_dir(&dir)?
            .filter_map(|e| e.ok()?.path().file_stem()?.to_str()?.parse().ok())
            .collect();
        seeds.sort_unstable();
        let mut solutions = serde_json::Map::new();
        let (mut standard, mut nudged, mut float32, mut both) = (0, 0, 0, 0);
        for seed in &seeds {
            let genome =
                Genome::from_json(&std::fs::read_to_string(format!("{dir}/{seed}.json"))?)?;
            let r: Robustness = task.genome_robustness(&genome)?;
            let all_nudged = r.nudged_passed() == NUDGED_STARTS;
            standard += usize::from(r.standard == eant_tasks::pole::LONG_STEPS);
            nudged += usize::from(all_nudged);
            float32 += usize::from(r.float32_passed());
            both += usize::from(all_nudged && r.float32_passed());
            solutions.insert(seed.to_string(), serde_json::to_value(r)?);
            eprintln!(
                "{preset} {seed}: nudged {}/{NUDGED_STARTS}, float32 {}",
                r.nudged_passed(),
                r.float32
            );
        }
        report.insert(
            preset.clone(),
            json!({
                "solutions": seeds.len(),
                "standard": standard,
                "all_nudged_starts": nudged,
                "float32_inputs": float32,
                "both": both,
                "balanced": solutions,
            }),
        );
    }
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
