//! The master's job book-keeping for one generation (docs/protocol.md, section 3): a queue of jobs,
//! leases held by workers until a deadline, renewal, a reaper that puts expired jobs back
//! with attempt + 1, and idempotent completion. Pure logic with the time passed in, so
//! that tests can drive it without a clock or a network.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::time::{Duration, Instant};

use eant_common::exploit::{ExploitJob, RunResult};

#[derive(Clone, Debug, PartialEq)]
enum State {
    Queued,
    Leased {
        worker: u64,
        deadline: Instant,
    },
    Done(Vec<RunResult>),
    /// Attempts exhausted: the individual contributes no result to selection.
    Failed,
}

#[derive(Clone, Debug)]
struct Entry {
    job: ExploitJob,
    attempt: u32,
    state: State,
    /// When it last entered the queue, and when it was last leased: for the metrics
    /// only, no decision reads them.
    queued_at: Instant,
    leased_at: Option<Instant>,
}

/// The generation's jobs by state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct JobCounts {
    /// Waiting for a worker.
    pub waiting: usize,
    /// Leased to a worker now.
    pub leased: usize,
    /// With accepted results.
    pub done: usize,
    /// Given up after their attempts.
    pub given_up: usize,
}

/// A lease a worker holds, as the dashboard shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct LeaseView {
    /// The job.
    pub job_id: u64,
    /// The individual it optimises.
    pub individual: u64,
    /// Its attempt.
    pub attempt: u32,
    /// Until the lease runs out without a renewal.
    pub remaining: Duration,
    /// Since the lease began.
    pub held: Duration,
}

/// What became of a completion attempt.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Completion {
    /// The job is leased to this worker with this attempt: verify the results, then call
    /// `accept` or `reject`.
    Current,
    /// The job already has its results (a duplicate, or a re-run finished first).
    AlreadyDone,
    /// The attempt is not the current one, or the job is not leased to this worker.
    Stale,
    /// No such job in this generation.
    Unknown,
}

/// A lease that ran out, or a job taken back from a worker that left.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Requeued {
    /// The job taken back.
    pub job_id: u64,
    /// The generation the job belongs to.
    pub generation: u32,
    /// The worker that held the lease.
    pub worker: u64,
    /// The attempt the job will run as next; none when attempts are exhausted.
    pub next_attempt: Option<u32>,
}

/// One generation's jobs: the queue, the leases workers hold, and each job's attempt and state.
#[derive(Debug)]
pub struct Scheduler {
    ttl: Duration,
    max_attempts: u32,
    next_job_id: u64,
    queue: VecDeque<u64>,
    jobs: BTreeMap<u64, Entry>,
    /// Each worker's leased jobs, so that its calls need not scan the generation.
    leases: BTreeMap<u64, BTreeSet<u64>>,
    /// Jobs done or failed, so that progress is not a scan either.
    ended: usize,
    /// Jobs accepted since `take_newly_done` last ran, for the run's journal.
    newly_done: Vec<u64>,
    /// Evaluations of the generation's jobs done so far.
    fevals_done: u64,
}

/// Forgets `worker`'s lease on `id`, if the state says it has one.
fn end_lease(leases: &mut BTreeMap<u64, BTreeSet<u64>>, state: &State, id: u64) {
    if let State::Leased { worker, .. } = state
        && let Some(held) = leases.get_mut(worker)
    {
        held.remove(&id);
        if held.is_empty() {
            leases.remove(worker);
        }
    }
}

impl Scheduler {
    /// An empty book: each lease lasts `ttl`, and each job gets `max_attempts` attempts
    /// (at least 1).
    pub fn new(ttl: Duration, max_attempts: u32) -> Self {
        Scheduler {
            ttl,
            max_attempts: max_attempts.max(1),
            next_job_id: 1,
            queue: VecDeque::new(),
            jobs: BTreeMap::new(),
            leases: BTreeMap::new(),
            ended: 0,
            newly_done: Vec::new(),
            fevals_done: 0,
        }
    }

    /// Numbers jobs from `first` on (a master process numbers its jobs apart from an
    /// earlier one's, so that a worker's late word on an old job cannot match a new one).
    pub fn numbering_from(mut self, first: u64) -> Self {
        self.next_job_id = first;
        self
    }

    /// Replaces the book with a new generation's jobs, all queued at attempt 0, the
    /// largest structures first: the longest jobs start first, so the generation's last
    /// jobs are short and the workers finish together (results are merged by id, so the
    /// order changes no result).
    pub fn start_generation(&mut self, jobs: Vec<ExploitJob>) {
        self.queue.clear();
        self.jobs.clear();
        self.leases.clear();
        self.ended = 0;
        self.newly_done.clear();
        self.fevals_done = 0;
        let mut jobs = jobs;
        jobs.sort_by_key(|job| std::cmp::Reverse(job.genome.weight_count()));
        for job in jobs {
            let id = self.next_job_id;
            self.next_job_id += 1;
            self.queue.push_back(id);
            self.jobs.insert(
                id,
                Entry {
                    job,
                    attempt: 0,
                    state: State::Queued,
                    queued_at: Instant::now(),
                    leased_at: None,
                },
            );
        }
    }

    /// Leases up to `max` queued jobs to `worker` until `now` + TTL.
    pub fn lease(&mut self, worker: u64, max: usize, now: Instant) -> Vec<(u64, u32, ExploitJob)> {
        let mut leased = Vec::new();
        while leased.len() < max {
            let Some(id) = self.queue.pop_front() else {
                break;
            };
            let entry = self.jobs.get_mut(&id).expect("queued jobs exist");
            entry.state = State::Leased {
                worker,
                deadline: now + self.ttl,
            };
            entry.leased_at = Some(now);
            self.leases.entry(worker).or_default().insert(id);
            leased.push((id, entry.attempt, entry.job.clone()));
        }
        leased
    }

    /// Extends `worker`'s leases on `running`; returns the ids among them the worker
    /// should cancel (not, or no longer, its jobs).
    pub fn renew(&mut self, worker: u64, running: &[u64], now: Instant) -> Vec<u64> {
        let mut cancel = Vec::new();
        for id in running {
            match self.jobs.get_mut(id).map(|e| &mut e.state) {
                Some(State::Leased {
                    worker: w,
                    deadline,
                }) if *w == worker => {
                    *deadline = now + self.ttl;
                }
                _ => cancel.push(*id),
            }
        }
        cancel
    }

    /// Extends every lease `worker` holds (its `NextJob` call shows it is alive).
    pub fn renew_all(&mut self, worker: u64, now: Instant) {
        for id in self.leases.get(&worker).into_iter().flatten() {
            if let Some(Entry {
                state: State::Leased { deadline, .. },
                ..
            }) = self.jobs.get_mut(id)
            {
                *deadline = now + self.ttl;
            }
        }
    }

    fn requeue(&mut self, id: u64, worker: u64) -> Requeued {
        let entry = self.jobs.get_mut(&id).expect("requeued jobs exist");
        end_lease(&mut self.leases, &entry.state, id);
        entry.attempt += 1;
        let next_attempt = if entry.attempt < self.max_attempts {
            entry.state = State::Queued;
            entry.queued_at = Instant::now();
            self.queue.push_back(id);
            Some(entry.attempt)
        } else {
            entry.state = State::Failed;
            self.ended += 1;
            None
        };
        Requeued {
            job_id: id,
            generation: entry.job.generation,
            worker,
            next_attempt,
        }
    }

    /// Takes back every lease whose deadline has passed.
    pub fn reap(&mut self, now: Instant) -> Vec<Requeued> {
        let expired: Vec<(u64, u64)> = self
            .jobs
            .iter()
            .filter_map(|(&id, e)| match e.state {
                State::Leased { worker, deadline } if deadline <= now => Some((id, worker)),
                _ => None,
            })
            .collect();
        expired
            .into_iter()
            .map(|(id, worker)| self.requeue(id, worker))
            .collect()
    }

    /// Takes back every lease of a worker that left or was lost.
    pub fn release_worker(&mut self, worker: u64) -> Vec<Requeued> {
        let held = self.leases.get(&worker).cloned().unwrap_or_default();
        held.into_iter()
            .map(|id| self.requeue(id, worker))
            .collect()
    }

    /// Whether `worker`'s results for (`job_id`, `attempt`) are the ones awaited.
    pub fn check_completion(&self, job_id: u64, attempt: u32, worker: u64) -> Completion {
        match self.jobs.get(&job_id) {
            None => Completion::Unknown,
            Some(Entry {
                state: State::Done(_),
                ..
            }) => Completion::AlreadyDone,
            Some(Entry {
                state: State::Leased { worker: w, .. },
                attempt: a,
                ..
            }) if *w == worker && *a == attempt => Completion::Current,
            Some(_) => Completion::Stale,
        }
    }

    /// The job being completed, for verification.
    pub fn job(&self, job_id: u64) -> Option<&ExploitJob> {
        self.jobs.get(&job_id).map(|e| &e.job)
    }

    /// Records verified results; the first valid result wins.
    pub fn accept(&mut self, job_id: u64, results: Vec<RunResult>) {
        if let Some(entry) = self.jobs.get_mut(&job_id)
            && !matches!(entry.state, State::Done(_) | State::Failed)
        {
            end_lease(&mut self.leases, &entry.state, job_id);
            self.fevals_done += results.iter().map(|r| r.fevals).sum::<u64>();
            entry.state = State::Done(results);
            self.ended += 1;
            self.newly_done.push(job_id);
        }
    }

    /// The jobs accepted since the last call, with their results, in acceptance order.
    pub fn take_newly_done(&mut self) -> Vec<(ExploitJob, Vec<RunResult>)> {
        std::mem::take(&mut self.newly_done)
            .into_iter()
            .filter_map(|id| match self.jobs.get(&id) {
                Some(Entry {
                    job,
                    state: State::Done(results),
                    ..
                }) => Some((job.clone(), results.clone())),
                _ => None,
            })
            .collect()
    }

    /// Results that failed verification: the job runs again (with attempt + 1).
    pub fn reject(&mut self, job_id: u64, worker: u64) -> Requeued {
        self.requeue(job_id, worker)
    }

    /// The number of jobs waiting for a worker.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    /// The number of jobs leased to workers now.
    pub fn running(&self) -> usize {
        self.leases.values().map(BTreeSet::len).sum()
    }

    /// The number of jobs leased to `worker` now.
    pub fn running_for(&self, worker: u64) -> usize {
        self.leases.get(&worker).map_or(0, BTreeSet::len)
    }

    /// The generation's jobs by state.
    pub fn counts(&self) -> JobCounts {
        let given_up = self
            .jobs
            .values()
            .filter(|e| matches!(e.state, State::Failed))
            .count();
        JobCounts {
            waiting: self.queue.len(),
            leased: self.running(),
            done: self.ended - given_up,
            given_up,
        }
    }

    /// How long job `id` waited in the queue before its current lease, and how long it
    /// has been leased, at `now`.
    pub fn timing(&self, id: u64, now: Instant) -> Option<(Duration, Duration)> {
        let entry = self.jobs.get(&id)?;
        let leased = entry.leased_at?;
        Some((
            leased.saturating_duration_since(entry.queued_at),
            now.saturating_duration_since(leased),
        ))
    }

    /// The leases `worker` holds, at `now`.
    pub fn leases_of(&self, worker: u64, now: Instant) -> Vec<LeaseView> {
        self.leases
            .get(&worker)
            .into_iter()
            .flatten()
            .filter_map(|id| {
                let entry = self.jobs.get(id)?;
                let State::Leased { deadline, .. } = entry.state else {
                    return None;
                };
                Some(LeaseView {
                    job_id: *id,
                    individual: entry.job.individual,
                    attempt: entry.attempt,
                    remaining: deadline.saturating_duration_since(now),
                    held: entry
                        .leased_at
                        .map_or(Duration::ZERO, |at| now.saturating_duration_since(at)),
                })
            })
            .collect()
    }

    /// Jobs of the generation that have their results or have exhausted their attempts,
    /// and all of its jobs.
    pub fn progress(&self) -> (usize, usize) {
        (self.ended, self.jobs.len())
    }

    /// Evaluations of the generation's jobs done so far.
    pub fn fevals_done(&self) -> u64 {
        self.fevals_done
    }

    /// Every job has its results or has exhausted its attempts.
    pub fn generation_done(&self) -> bool {
        self.ended == self.jobs.len()
    }

    /// The generation's outcome, by individual id: results, or none for a failed job.
    pub fn take_outcomes(&mut self) -> Vec<(u64, Option<Vec<RunResult>>)> {
        let jobs = std::mem::take(&mut self.jobs);
        self.queue.clear();
        self.leases.clear();
        self.ended = 0;
        self.newly_done.clear();
        self.fevals_done = 0;
        jobs.into_values()
            .map(|e| {
                let results = match e.state {
                    State::Done(results) => Some(results),
                    _ => None,
                };
                (e.job.individual, results)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eant_common::config::RunConfig;
    use eant_common::exploit::ExploitSettings;
    use eant_common::genome::Genome;
    use eant_common::optim::Termination;

    fn job(individual: u64) -> ExploitJob {
        ExploitJob {
            generation: 1,
            individual,
            parent: None,
            genome: Genome::minimal(2, 1).unwrap(),
            settings: ExploitSettings::from_config(&RunConfig::default()),
            run_seed: 1,
            start: None,
        }
    }

    fn results() -> Vec<RunResult> {
        vec![RunResult {
            run: 0,
            weights: vec![0.0, 0.0],
            error: 1.0,
            fevals: 1,
            iterations: 0,
            termination: Termination::MaxFevals,
            lambda: 1,
            solved: None,
            tests: Default::default(),
            best_iteration: 0,
            best_index: 0,
            trace: Vec::new(),
            search: None,
        }]
    }

    const TTL: Duration = Duration::from_secs(10);

    #[test]
    fn leases_expire_and_requeue_until_attempts_run_out() {
        let t0 = Instant::now();
        let mut s = Scheduler::new(TTL, 2);
        s.start_generation(vec![job(7), job(8)]);
        let leased = s.lease(1, 5, t0);
        assert_eq!(
            leased.iter().map(|l| (l.0, l.1)).collect::<Vec<_>>(),
            vec![(1, 0), (2, 0)]
        );
        assert_eq!((s.queued(), s.running()), (0, 2));
        // Renewal keeps job 1 alive; job 2's lease runs out.
        assert!(s.renew(1, &[1], t0 + Duration::from_secs(8)).is_empty());
        let reaped = s.reap(t0 + Duration::from_secs(11));
        assert_eq!(
            reaped,
            vec![Requeued {
                job_id: 2,
                generation: 1,
                worker: 1,
                next_attempt: Some(1)
            }]
        );
        // A late completion of the expired attempt is stale; the re-run is current.
        assert_eq!(s.check_completion(2, 0, 1), Completion::Stale);
        let again = s.lease(2, 1, t0 + Duration::from_secs(11));
        assert_eq!((again[0].0, again[0].1), (2, 1));
        assert_eq!(s.check_completion(2, 1, 2), Completion::Current);
        // The second expiry exhausts the attempts: the job fails, the generation can end.
        let reaped = s.reap(t0 + Duration::from_secs(30));
        assert!(reaped.contains(&Requeued {
            job_id: 2,
            generation: 1,
            worker: 2,
            next_attempt: None
        }));
        assert_eq!(s.check_completion(3, 0, 1), Completion::Unknown);
        assert!(!s.generation_done());
        assert_eq!(s.progress(), (1, 2), "the failed job counts as ended");
        s.accept(1, results());
        assert!(s.generation_done());
        assert_eq!(s.progress(), (2, 2));
        let outcomes = s.take_outcomes();
        assert_eq!(outcomes, vec![(7, Some(results())), (8, None)]);
    }

    #[test]
    fn the_largest_structures_are_leased_first() {
        let sized = |individual, inputs| ExploitJob {
            genome: Genome::minimal(inputs, 1).unwrap(),
            ..job(individual)
        };
        let mut s = Scheduler::new(TTL, 4);
        s.start_generation(vec![sized(1, 2), sized(2, 5), sized(3, 3), sized(4, 5)]);
        let order: Vec<u64> = s
            .lease(1, 4, Instant::now())
            .iter()
            .map(|l| l.2.individual)
            .collect();
        // Largest first; equal sizes keep their order.
        assert_eq!(order, vec![2, 4, 3, 1]);
    }

    #[test]
    fn completion_is_idempotent_and_rejection_reruns() {
        let t0 = Instant::now();
        let mut s = Scheduler::new(TTL, 4);
        s.start_generation(vec![job(3)]);
        let id = s.lease(1, 1, t0)[0].0;
        assert_eq!(
            s.check_completion(id, 0, 9),
            Completion::Stale,
            "not this worker's job"
        );
        assert_eq!(s.check_completion(id, 0, 1), Completion::Current);
        let requeued = s.reject(id, 1);
        assert_eq!(requeued.next_attempt, Some(1));
        assert_eq!(s.queued(), 1);
        let (id, attempt, _) = s.lease(2, 1, t0).remove(0);
        assert_eq!(s.check_completion(id, attempt, 2), Completion::Current);
        s.accept(id, results());
        assert_eq!(s.check_completion(id, attempt, 2), Completion::AlreadyDone);
        // A worker that leaves gives its leases back; renewing an unknown job cancels it.
        s.start_generation(vec![job(4), job(5)]);
        s.lease(3, 2, t0);
        assert_eq!(s.renew(3, &[99], t0), vec![99]);
        assert_eq!(s.running_for(3), 2);
        assert_eq!(s.release_worker(3).len(), 2);
        assert_eq!((s.queued(), s.running()), (2, 0));
    }

    /// The lease index and the ended count against a scan of every job's state.
    fn assert_books_agree(s: &Scheduler) {
        let mut leased: BTreeMap<u64, BTreeSet<u64>> = BTreeMap::new();
        let mut ended = 0;
        for (&id, entry) in &s.jobs {
            match entry.state {
                State::Leased { worker, .. } => {
                    leased.entry(worker).or_default().insert(id);
                }
                State::Done(_) | State::Failed => ended += 1,
                State::Queued => {}
            }
        }
        assert_eq!(s.leases, leased);
        assert_eq!(s.ended, ended);
        let queued = s.jobs.values().filter(|e| e.state == State::Queued).count();
        assert_eq!(s.queued(), queued);
    }

    #[test]
    fn the_indexes_match_the_states_through_any_sequence_of_events() {
        // A fixed xorshift stream: many interleavings, the same ones every run.
        let mut x = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move |n: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x % n
        };
        let t0 = Instant::now();
        let mut s = Scheduler::new(TTL, 3);
        let (mut accepted, mut rejected, mut without_results) = (0, 0, 0);
        for round in 0..20 {
            s.start_generation((0..12).map(job).collect());
            let mut now = t0 + Duration::from_secs(100 * round);
            for _ in 0..200 {
                let worker = 1 + next(4);
                match next(7) {
                    0 | 1 => drop(s.lease(worker, 1 + next(3) as usize, now)),
                    2 => s.renew_all(worker, now),
                    3 => drop(s.reap(now)),
                    4 => drop(s.release_worker(worker)),
                    _ => {
                        let job_id = s.next_job_id - 1 - next(12);
                        if let Some(attempt) = s.jobs.get(&job_id).map(|e| e.attempt)
                            && s.check_completion(job_id, attempt, worker) == Completion::Current
                        {
                            if next(4) == 0 {
                                s.reject(job_id, worker);
                                rejected += 1;
                            } else {
                                s.accept(job_id, results());
                                accepted += 1;
                            }
                        }
                    }
                }
                now += Duration::from_secs(next(4));
                assert_books_agree(&s);
            }
            let (ended, total) = s.progress();
            assert_eq!(s.generation_done(), ended == total);
            without_results += s.take_outcomes().iter().filter(|o| o.1.is_none()).count();
            assert_books_agree(&s);
        }
        // The stream reaches every transition, not just the easy ones.
        assert!(
            accepted > 20 && rejected > 5 && without_results > 5,
            "{accepted} {rejected} {without_results}"
        );
    }
}
