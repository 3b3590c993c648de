//! Where log events and a command's words go, so that losing a reader never stops the
//! work: a write to standard output or standard error that fails (a closed pipe, a full
//! disk, a terminal that went away) drops that text, and nothing else happens. Beside
//! standard error, every event can also go to a file of JSON lines (the events of
//! `--log-format json`): a run's own `log.jsonl` in its folder, a worker's `--log-file`.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

use tracing_subscriber::Layer;
use tracing_subscriber::fmt::MakeWriter;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;

/// A run folder's log: every event of the process while the run went on, as JSON lines.
pub const RUN_LOG_FILE: &str = "log.jsonl";

/// Set once a write to standard error has failed: its reader is gone.
static STDERR_LOST: AtomicBool = AtomicBool::new(false);

/// Whether a write to standard error has failed (the progress bar then stops drawing).
pub fn stderr_lost() -> bool {
    STDERR_LOST.load(Ordering::Relaxed)
}

/// Writes `bytes` to standard error whole; a failure drops them and is remembered.
pub fn write_stderr(bytes: &[u8]) {
    if std::io::stderr().write_all(bytes).is_err() {
        STDERR_LOST.store(true, Ordering::Relaxed);
    }
}

/// A line of a command's output on standard output; dropped if nobody reads it.
pub fn say(line: impl std::fmt::Display) {
    let _ = writeln!(std::io::stdout(), "{line}");
}

/// A line for a person on standard error (an error's words); dropped if nobody reads it.
pub fn complain(line: impl std::fmt::Display) {
    write_stderr(format!("{line}\n").as_bytes());
}

/// Standard error for log events: a line that cannot be written is dropped.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stderr;

impl Write for Stderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        write_stderr(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

impl<'a> MakeWriter<'a> for Stderr {
    type Writer = Stderr;

    fn make_writer(&'a self) -> Stderr {
        Stderr
    }
}

/// Events kept for a log file that is not open yet, at most this many bytes (a run's
/// first events, before its folder exists, are a few kilobytes).
const KEPT_BYTES: usize = 8 << 20;

enum Sink {
    /// No log file: events go to standard error only.
    Off,
    /// Kept until [`LogFileGuard::write_to`] opens the file.
    Kept(Vec<u8>),
    File(std::fs::File),
}

static LOG_FILE: Mutex<Sink> = Mutex::new(Sink::Off);

fn sink() -> MutexGuard<'static, Sink> {
    LOG_FILE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The log file's writer: each event is one write of one JSON line, whole.
#[derive(Clone, Copy, Debug, Default)]
pub struct LogFile;

impl Write for LogFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut *sink() {
            Sink::Off => {}
            Sink::Kept(kept) => {
                if kept.len() + buf.len() <= KEPT_BYTES {
                    kept.extend_from_slice(buf);
                }
            }
            // A full disk loses log lines, never the run.
            Sink::File(file) => {
                let _ = file.write_all(buf);
            }
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> MakeWriter<'a> for LogFile {
    type Writer = LogFile;

    fn make_writer(&'a self) -> LogFile {
        LogFile
    }
}

/// While held, events go to the log file (or are kept for it); dropped, they stop.
#[must_use = "the log file stops when this is dropped"]
#[derive(Debug)]
pub struct LogFileGuard(());

impl Drop for LogFileGuard {
    fn drop(&mut self) {
        *sink() = Sink::Off;
    }
}

/// Keeps every event from now on for a log file opened later by
/// [`LogFileGuard::write_to`] (a run keeps the events from before its folder exists).
pub fn keep_events() -> LogFileGuard {
    let mut sink = sink();
    if matches!(*sink, Sink::Off) {
        *sink = Sink::Kept(Vec::new());
    }
    LogFileGuard(())
}

impl LogFileGuard {
    /// Opens the log file at `path` (appending to it, or replacing it) and writes there
    /// the events kept so far, then every later one, until the guard is dropped.
    pub fn write_to(&self, path: &Path, append: bool) -> std::io::Result<()> {
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(append)
            .write(true)
            .truncate(!append)
            .open(path)?;
        let mut sink = sink();
        if let Sink::Kept(kept) = &*sink {
            file.write_all(kept)?;
        }
        *sink = Sink::File(file);
        Ok(())
    }
}

/// Sets up this process's logging, once (a host that runs several commands in one
/// process keeps the first one's): events at `RUST_LOG`'s level (default `info`) to
/// `stderr`, as text (coloured on a terminal) or JSON lines, and as JSON lines to the log
/// file while one is open. A failed write never reports itself (which would write again).
pub fn install<W>(json: bool, stderr: W)
where
    W: for<'a> MakeWriter<'a> + Send + Sync + 'static,
{
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let text = tracing_subscriber::fmt::layer()
        .with_writer(stderr)
        .with_ansi(terminal)
        .log_internal_errors(false);
    let to_stderr = if json {
        text.json().boxed()
    } else {
        text.boxed()
    };
    let to_file = tracing_subscriber::fmt::layer()
        .json()
        .with_ansi(false)
        .with_writer(LogFile)
        .log_internal_errors(false);
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(to_stderr)
        .with(to_file)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_events_reach_the_file_once_it_opens_and_stop_with_the_guard() {
        let dir = std::env::temp_dir().join(format!("eant-logs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(RUN_LOG_FILE);
        std::fs::write(&path, "an earlier run's line\n").unwrap();
        let log = keep_events();
        LogFile.write_all(b"before\n").unwrap();
        log.write_to(&path, false).unwrap();
        LogFile.write_all(b"after\n").unwrap();
        drop(log);
        LogFile.write_all(b"dropped\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "before\nafter\n");
        let again = keep_events();
        again.write_to(&path, true).unwrap();
        LogFile.write_all(b"resumed\n").unwrap();
        drop(again);
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "before\nafter\nresumed\n"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
