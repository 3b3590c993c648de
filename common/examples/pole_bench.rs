//! DPV on one core: control steps and episodes per second of the compiled evaluator (the
//! engine's hot loop) on a balancing 100,000-step episode, against the reference
//! interpreter and against a hand-written controller with no network at all (the
//! simulator's own cost), all measured in this run; then the episode rate of a real
//! search, whose episodes are mostly short. Run with
//! `cargo run --release -p eant-common --example pole_bench`.

mod support;

use std::hint::black_box;
use std::time::Instant;

use eant_common::config::{RunConfig, TaskName};
use eant_common::exploit::{ExploitJob, ExploitSettings};
use eant_common::genome::{Activation, Genome};
use eant_common::pole::{LinearTanh, PoleKind, PoleSettings, PoleTask};
use eant_common::task::Task;

fn main() {
    let task = PoleTask::new(PoleKind::Dpv, PoleSettings::default());
    let w = [-0.3, -0.4, -2.8, -2.8, 2.2, 0.7];
    let genome = Genome::minimal_with(6, 1, Activation::Tanh)
        .and_then(|g| g.with_weights(&w))
        .expect("the reference controller as a genome");
    let steps = task.assess_genome(&genome).expect("shape fits").steps;
    assert_eq!(steps, 100_000, "the reference controller balances");

    // The baseline: the same controller written out by hand, no network code.
    let mut hand = LinearTanh(w.to_vec());
    let hand_s = support::median_seconds(5, 3, || {
        black_box(task.episode(black_box(&mut hand)));
    });
    let mut evaluator = task.evaluator(&genome).expect("shape fits");
    let compiled_s = support::median_seconds(5, 3, || {
        black_box(evaluator.error(black_box(&w)).expect("finite"));
    });
    let interpreter_s = support::median_seconds(3, 1, || {
        black_box(task.assess_genome(black_box(&genome)).expect("shape fits"));
    });
    let per_second = |s: f64| steps as f64 / s;
    println!(
        "{{\"task\":\"dpv\",\"episode_steps\":{steps},\"compiled_steps_per_second\":{:.0},\"compiled_episodes_per_second\":{:.1},\"hand_written_steps_per_second\":{:.0},\"interpreter_steps_per_second\":{:.0},\"compiled_over_hand_written\":{:.2},\"compiled_over_interpreter\":{:.2}}}",
        per_second(compiled_s),
        1.0 / compiled_s,
        per_second(hand_s),
        per_second(interpreter_s),
        hand_s / compiled_s,
        interpreter_s / compiled_s,
    );

    // A real search: the dpv preset's first job, its three runs one after another on
    // this thread. Its episodes range from 22 steps to 100,000.
    let config = RunConfig::preset(TaskName::Dpv);
    let minimal = Genome::minimal_with(6, 1, config.output_activation).expect("valid");
    let (mut episodes, mut seconds) = (0u64, 0.0);
    for seed in 1..=10 {
        let job = ExploitJob {
            generation: 0,
            individual: 0,
            parent: None,
            genome: minimal.clone(),
            settings: ExploitSettings::from_config(&config),
            run_seed: seed,
        };
        let started = Instant::now();
        for run in 0..3 {
            episodes += job.run_one(&task, run).expect("the job runs").fevals;
        }
        seconds += started.elapsed().as_secs_f64();
    }
    println!(
        "{{\"task\":\"dpv\",\"search\":\"10 seeds x 3 runs of the dpv preset's generation 0\",\"episodes\":{episodes},\"seconds\":{seconds:.3},\"episodes_per_second\":{:.0}}}",
        episodes as f64 / seconds
    );
}
