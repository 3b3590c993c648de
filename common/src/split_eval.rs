//! One optimisation run's candidates evaluated on several threads: each helper thread
//! builds its own evaluator of the same structure and takes a contiguous share of every
//! iteration's candidates, so a run with cores to spare (one job, two cores) finishes
//! sooner. A candidate's error depends only on its weights, and the shares are put back
//! in order, so the errors — and the whole run — are the same whatever the thread count.

use std::sync::mpsc::{Receiver, Sender, channel};

use crate::genome::Genome;
use crate::optim::Candidates;
use crate::task::{Evaluator, SuccessRule, SuccessTest, Task, TaskError};

/// A share's errors, or the task's refusal of one of its candidates.
type ShareResult = Result<Vec<f64>, TaskError>;

/// Calls `body` with an evaluator of `genome` on `task` that spreads each iteration's
/// candidates over `threads` threads (the calling one included); with one thread it is
/// the task's own evaluator. The helper threads end when `body` returns.
pub fn with_evaluator<R>(
    task: &dyn Task,
    genome: &Genome,
    threads: usize,
    body: impl FnOnce(&mut dyn Evaluator) -> R,
) -> Result<R, TaskError> {
    let mut own = task.evaluator(genome)?;
    if threads <= 1 {
        return Ok(body(own.as_mut()));
    }
    Ok(std::thread::scope(|scope| {
        let helpers = (1..threads)
            .map(|_| {
                let (send_share, shares) = channel::<Vec<f64>>();
                let (send_errors, errors) = channel::<ShareResult>();
                scope.spawn(move || help(task, genome, shares, send_errors));
                Helper {
                    send: send_share,
                    receive: errors,
                }
            })
            .collect();
        let mut split = SplitEvaluator {
            own: own.as_mut(),
            helpers,
        };
        body(&mut split)
        // `split` drops here, closing the share channels: the helpers return.
    }))
}

/// A helper thread: evaluates each share it is sent until the channel closes.
fn help(task: &dyn Task, genome: &Genome, shares: Receiver<Vec<f64>>, reply: Sender<ShareResult>) {
    let mut evaluator = task.evaluator(genome);
    let mut errors = Vec::new();
    for points in shares {
        let result = match &mut evaluator {
            Ok(evaluator) => evaluate_share(evaluator.as_mut(), points, &mut errors),
            // The calling thread built the same evaluator, so this does not happen; if
            // it did, the share fails with the task's reason instead of hanging.
            Err(e) => Err(e.clone()),
        };
        if reply.send(result).is_err() {
            return;
        }
    }
}

fn evaluate_share(
    evaluator: &mut dyn Evaluator,
    points: Vec<f64>,
    errors: &mut Vec<f64>,
) -> ShareResult {
    let dim = evaluator.param_count();
    match Candidates::from_points(dim, points) {
        Some(candidates) => evaluator
            .errors(&candidates, errors)
            .map(|()| errors.clone()),
        // Shares are cut from candidates of the evaluator's own dimension.
        None => unreachable!("a share of whole candidates"),
    }
}

struct Helper {
    send: Sender<Vec<f64>>,
    receive: Receiver<ShareResult>,
}

/// The calling thread's evaluator and the helpers that share its work.
struct SplitEvaluator<'a> {
    own: &'a mut dyn Evaluator,
    helpers: Vec<Helper>,
}

impl Evaluator for SplitEvaluator<'_> {
    fn param_count(&self) -> usize {
        self.own.param_count()
    }

    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError> {
        self.own.error(params)
    }

    /// The candidates in contiguous shares, the first on this thread; the errors are put
    /// together as a one-by-one loop would have produced them: up to the first share
    /// that fails or, under [`SuccessRule::ZeroError`], up to the first error of 0.
    fn errors(&mut self, candidates: &Candidates, errors: &mut Vec<f64>) -> Result<(), TaskError> {
        let (count, dim) = (candidates.len(), candidates.dim());
        let parts = (self.helpers.len() + 1).min(count);
        if parts <= 1 || dim != self.param_count() {
            // One share, or candidates the evaluator refuses: its own path names the fault.
            return self.own.errors(candidates, errors);
        }
        let per_part = count.div_ceil(parts);
        // Share `part`'s candidates, laid end to end.
        let points = |part: usize| -> Vec<f64> {
            let start = part * per_part;
            (start..(start + per_part).min(count))
                .flat_map(|k| candidates.get(k).iter().copied())
                .collect()
        };
        let sent: Vec<bool> = (1..parts)
            .zip(&self.helpers)
            .map(|(part, helper)| helper.send.send(points(part)).is_ok())
            .collect();
        let mut results = vec![evaluate_share(self.own, points(0), errors)];
        for ((part, helper), was_sent) in (1..parts).zip(&self.helpers).zip(sent) {
            let received = was_sent.then(|| helper.receive.recv().ok()).flatten();
            // A helper that is gone (it panicked): its share is done here instead.
            results
                .push(received.unwrap_or_else(|| evaluate_share(self.own, points(part), errors)));
        }
        let stop_at_zero = self.success_rule() == SuccessRule::ZeroError;
        errors.clear();
        for result in results {
            let part = result?;
            errors.extend_from_slice(&part);
            if stop_at_zero && part.last() == Some(&0.0) {
                break;
            }
        }
        Ok(())
    }

    fn success_rule(&self) -> SuccessRule {
        self.own.success_rule()
    }

    fn success_test(&mut self, params: &[f64]) -> Result<Option<SuccessTest>, TaskError> {
        self.own.success_test(params)
    }
}
