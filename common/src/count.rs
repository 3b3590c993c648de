//! Counting evaluations to a solution (docs/pole.md, section 9) in the engine's
//! deterministic order, which is the order of a synchronous parallel engine: exploration
//! generations one after another; within one, every run of every job advances one
//! optimiser iteration at a time in lockstep (iteration 0 is each run's start point);
//! within an iteration, runs in (job id, run) order and candidates in sampling order.
//! The count therefore charges every parallel run's evaluations up to the solution, and
//! does not depend on how many workers there were or when their results arrived.

use serde::{Deserialize, Serialize};

use crate::exploit::{RunResult, Solved};

/// How many evaluations a run's solution cost, three ways.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolutionCounts {
    /// The spec's \[R\] count: for a task solved by an evaluation (DPV), the 1-based
    /// position of the first solving candidate; for a tested task (DPNV), every
    /// evaluation up to the end of the iteration whose tested candidate passed.
    pub evaluations: u64,
    /// NEAT's count: the 1-based position of the winner.
    pub neat_style: u64,
    /// Every evaluation up to the end of the winner's lockstep iteration.
    pub to_iteration_end: u64,
}

/// The first solution among one generation's runs, if any: its position in `runs`, where
/// it was found, and its counts. `runs` are in (job id, run) order; `before` is the
/// evaluations of the earlier generations.
pub fn first_solution(runs: &[&RunResult], before: u64) -> Option<(usize, Solved, SolutionCounts)> {
    let (winner, at) = runs
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.solved.map(|s| (i, s)))
        .min_by_key(|&(i, s)| (s.iteration, i))?;
    let (neat_style, to_iteration_end) = position(runs, winner, at.iteration, at.index, before);
    let evaluations = match at.test {
        Some(_) => to_iteration_end,
        None => neat_style,
    };
    Some((
        winner,
        at,
        SolutionCounts {
            evaluations,
            neat_style,
            to_iteration_end,
        },
    ))
}

/// The counts of `runs[winner]`'s result when it passed the success test that ends a
/// generation (DPNV under the spec's protocol): the spec's count is every evaluation to
/// the generation's end; the NEAT-style one, the position of the evaluation that found
/// the winner's weights.
pub fn generation_solution(runs: &[&RunResult], winner: usize, before: u64) -> SolutionCounts {
    let r = runs[winner];
    let (neat_style, to_iteration_end) =
        position(runs, winner, r.best_iteration, r.best_index, before);
    SolutionCounts {
        evaluations: saturating_sum(std::iter::once(before).chain(runs.iter().map(|r| r.fevals))),
        neat_style,
        to_iteration_end,
    }
}

/// The 1-based position of candidate `index` of iteration `iteration` of `runs[winner]`
/// in the engine's order, and the evaluations to the end of that lockstep iteration.
fn position(
    runs: &[&RunResult],
    winner: usize,
    iteration: u64,
    index: u64,
    before: u64,
) -> (u64, u64) {
    // Evaluations of run `r` in iterations 0..=k (saturating: the master checks every
    // result's accounting, but the arithmetic must not wrap whatever it is given).
    let through =
        |r: &RunResult, k: u64| r.fevals.min(k.saturating_mul(r.lambda).saturating_add(1));
    let until = |r: &RunResult| match iteration {
        0 => 0,
        k => through(r, k - 1),
    };
    let earlier = saturating_sum(runs.iter().map(|r| until(r)));
    let same_iteration_before = saturating_sum(
        runs[..winner]
            .iter()
            .map(|r| through(r, iteration).saturating_sub(until(r))),
    );
    let neat_style = saturating_sum([before, earlier, same_iteration_before, index, 1]);
    let to_iteration_end =
        saturating_sum(std::iter::once(before).chain(runs.iter().map(|r| through(r, iteration))));
    (neat_style, to_iteration_end)
}

fn saturating_sum(values: impl IntoIterator<Item = u64>) -> u64 {
    values.into_iter().fold(0, u64::saturating_add)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exploit::TestCounts;
    use crate::optim::Termination;
    use crate::task::SuccessTest;

    fn run(fevals: u64, lambda: u64, solved: Option<Solved>) -> RunResult {
        RunResult {
            run: 0,
            weights: vec![0.0],
            error: 1.0,
            fevals,
            iterations: 0,
            termination: Termination::MaxFevals,
            lambda,
            solved,
            tests: TestCounts::default(),
            best_iteration: solved.map_or(0, |s| s.iteration),
            best_index: solved.map_or(0, |s| s.index),
            trace: Vec::new(),
            search: None,
        }
    }

    fn at(iteration: u64, index: u64, tested: bool) -> Option<Solved> {
        Some(Solved {
            iteration,
            index,
            test: tested.then_some(SuccessTest {
                long_test_steps: 100_000,
                generalization: Some(300),
                passed: true,
                steps: 0,
            }),
        })
    }

    #[test]
    fn an_evaluation_solution_counts_every_parallel_run_up_to_it() {
        // Three runs of λ = 10. Run 0 stops by itself after iteration 2 (21 evaluations);
        // run 2 solves at candidate 3 of iteration 4 (1 + 3·10 + 4 evaluations); run 1
        // is still going.
        let runs = [
            run(21, 10, None),
            run(101, 10, None),
            run(35, 10, at(4, 3, false)),
        ];
        let refs: Vec<&RunResult> = runs.iter().collect();
        let (winner, solved, counts) = first_solution(&refs, 500).unwrap();
        assert_eq!((winner, solved.iteration), (2, 4));
        // Iterations 0–3: 21 + 31 + 31; iteration 4 before run 2: 0 + 10; then 4.
        assert_eq!(counts.neat_style, 500 + 83 + 10 + 4);
        assert_eq!(counts.evaluations, counts.neat_style);
        assert_eq!(counts.to_iteration_end, 500 + 21 + 41 + 35);
    }

    #[test]
    fn a_generations_tested_best_counts_the_whole_generation() {
        // Three runs of λ = 10 to their own stops; run 1's result was its candidate 6 of
        // iteration 3; 400 evaluations came before the generation.
        let runs = [
            run(21, 10, None),
            RunResult {
                best_iteration: 3,
                best_index: 6,
                ..run(51, 10, None)
            },
            run(101, 10, None),
        ];
        let refs: Vec<&RunResult> = runs.iter().collect();
        let counts = generation_solution(&refs, 1, 400);
        assert_eq!(counts.evaluations, 400 + 21 + 51 + 101);
        // Iterations 0–2: 21 + 21 + 21; iteration 3 before run 1: 0; then 7.
        assert_eq!(counts.neat_style, 400 + 63 + 7);
        assert_eq!(counts.to_iteration_end, 400 + 21 + 31 + 31);
        // A best at the start is the generation's first evaluation of that run.
        let start = generation_solution(&refs[..1], 0, 0);
        assert_eq!((start.neat_style, start.evaluations), (1, 21));
    }

    #[test]
    fn the_earliest_iteration_wins_then_the_earliest_run() {
        let runs = [
            run(60, 10, at(5, 9, false)),
            run(30, 10, at(3, 0, false)),
            run(31, 10, at(3, 9, false)),
        ];
        let refs: Vec<&RunResult> = runs.iter().collect();
        let (winner, _, counts) = first_solution(&refs, 0).unwrap();
        assert_eq!(winner, 1);
        // Iterations 0–2 of all three, then run 0's iteration 3, then the first candidate.
        assert_eq!(counts.neat_style, 3 * 21 + 10 + 1);
        assert!(first_solution(&[&run(50, 7, None)], 0).is_none());
    }

    #[test]
    fn a_tested_solution_counts_to_the_end_of_its_iteration() {
        let runs = [run(200, 8, None), run(17, 8, at(2, 5, true))];
        let refs: Vec<&RunResult> = runs.iter().collect();
        let (_, _, counts) = first_solution(&refs, 0).unwrap();
        assert_eq!(counts.neat_style, 9 + 9 + 8 + 6);
        assert_eq!(counts.to_iteration_end, 17 + 17);
        assert_eq!(counts.evaluations, counts.to_iteration_end);
        // A start point that passes is iteration 0: one evaluation per run.
        let start = [run(1, 8, at(0, 0, true)), run(90, 8, None)];
        let refs: Vec<&RunResult> = start.iter().collect();
        let (_, _, counts) = first_solution(&refs, 10).unwrap();
        assert_eq!((counts.neat_style, counts.evaluations), (11, 12));
    }
}
