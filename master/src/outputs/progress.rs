//! How far the running generation has come, for a person and for a log: a progress bar
//! on a terminal (indicatif: units ended of the generation, evaluations per second, ETA),
//! or, when standard error is no terminal or logs are JSON, a `progress` event every
//! `--progress-every` seconds carrying the same numbers. Log lines and the bar share
//! standard error: [`LogWriter`] lifts the bar while a line is written.

use std::io::Write;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use eant_common::driver::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Whether a bar may be drawn: standard error is a terminal and logs are text.
static BAR_ALLOWED: AtomicBool = AtomicBool::new(false);
/// The bar on screen, if any, for [`LogWriter`] to lift.
static ACTIVE_BAR: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// Says once, when logging is set up, whether a bar may be drawn.
pub fn allow_bar(allowed: bool) {
    BAR_ALLOWED.store(allowed, Ordering::Relaxed);
}

fn active_bar() -> std::sync::MutexGuard<'static, Option<ProgressBar>> {
    ACTIVE_BAR
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Standard error for log events, with the bar lifted while a line is written; a line
/// that cannot be written is dropped.
#[derive(Clone, Copy, Debug, Default)]
pub struct LogWriter;

impl Write for LogWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.write_all(buf).map(|()| buf.len())
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        let bar = active_bar().clone();
        match bar {
            Some(bar) => bar.suspend(|| eant_worker::logs::write_stderr(buf)),
            None => eant_worker::logs::write_stderr(buf),
        }
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LogWriter {
    type Writer = LogWriter;

    fn make_writer(&'a self) -> Self::Writer {
        LogWriter
    }
}

/// The numbers of one moment of a generation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// Evaluations per second since the generation started.
    pub evals_per_second: f64,
    /// Seconds left at the pace so far; none before any unit has ended.
    pub eta_seconds: Option<f64>,
}

impl Rates {
    /// The rates after `elapsed` of a generation that has come as far as `progress`.
    pub fn of(progress: &Progress, elapsed: Duration) -> Rates {
        let seconds = elapsed.as_secs_f64().max(1e-9);
        let eta_seconds = (progress.ended > 0).then(|| {
            seconds * (progress.total - progress.ended.min(progress.total)) as f64
                / progress.ended as f64
        });
        Rates {
            evals_per_second: progress.fevals as f64 / seconds,
            eta_seconds,
        }
    }
}

/// The progress of a run's generations, shown as the run's settings allow.
pub struct ProgressDisplay {
    run_id: String,
    every: Duration,
    generation: Option<(u32, Instant)>,
    /// When the coming generation's work began: the run's start, or the last one's end.
    next_start: Option<Instant>,
    last_event: Option<Instant>,
}

impl ProgressDisplay {
    /// Progress of run `run_id`; without a bar, an event at most every `every`.
    pub fn new(run_id: String, every: Duration) -> Self {
        ProgressDisplay {
            run_id,
            every,
            generation: None,
            next_start: None,
            last_event: None,
        }
    }

    /// The next generation's work begins now (the rates count from here).
    pub fn generation_begins(&mut self) {
        self.next_start = Some(Instant::now());
    }

    /// More of `generation`'s work has ended; returns the rates so far and the time since
    /// the generation's work began.
    pub fn update(&mut self, generation: u32, progress: &Progress) -> (Rates, Duration) {
        let now = Instant::now();
        let started = match self.generation {
            Some((g, started)) if g == generation => started,
            _ => {
                self.clear();
                let started = self.next_start.take().unwrap_or(now);
                self.generation = Some((generation, started));
                self.last_event = Some(started);
                started
            }
        };
        let elapsed = now - started;
        let rates = Rates::of(progress, elapsed);
        if BAR_ALLOWED.load(Ordering::Relaxed) {
            if !eant_worker::logs::stderr_lost() {
                self.draw(generation, progress, &rates);
                return (rates, elapsed);
            }
            // A terminal that went away gets no more drawing; the events go on (to the
            // run's log file).
            self.clear();
        }
        let due = self
            .last_event
            .is_none_or(|last| now.duration_since(last) >= self.every);
        if due || progress.ended == progress.total {
            self.last_event = Some(now);
            tracing::info!(
                run_id = self.run_id,
                generation,
                ended = progress.ended,
                total = progress.total,
                unit = progress.unit,
                fevals = progress.fevals,
                evals_per_second = rates.evals_per_second.round(),
                eta_seconds = rates.eta_seconds.map(f64::round),
                "progress"
            );
        }
        (rates, elapsed)
    }

    fn draw(&self, generation: u32, progress: &Progress, rates: &Rates) {
        let message = format!("{} · {:.0} evals/s", progress.unit, rates.evals_per_second);
        let mut active = active_bar();
        let bar = active.get_or_insert_with(|| {
            let bar = ProgressBar::with_draw_target(
                Some(progress.total as u64),
                ProgressDrawTarget::stderr(),
            );
            let style = ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} {msg} · {elapsed} · ETA {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("#> ");
            bar.set_style(style);
            bar.set_message(message.clone());
            bar.set_prefix(format!("generation {generation}"));
            // Ticks between updates, so that elapsed and ETA move.
            bar.enable_steady_tick(Duration::from_millis(500));
            bar
        });
        bar.set_message(message);
        bar.set_length(progress.total as u64);
        bar.set_position(progress.ended as u64);
    }

    /// Takes the bar off the screen (at a generation's end, or the run's).
    pub fn clear(&self) {
        if let Some(bar) = active_bar().take() {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_come_from_the_pace_so_far() {
        let half = Progress {
            ended: 5,
            total: 20,
            unit: "runs",
            fevals: 50_000,
        };
        let rates = Rates::of(&half, Duration::from_secs(10));
        assert_eq!(rates.evals_per_second, 5_000.0);
        assert_eq!(rates.eta_seconds, Some(30.0));
        let none = Progress { ended: 0, ..half };
        assert_eq!(Rates::of(&none, Duration::from_secs(3)).eta_seconds, None);
    }
}
