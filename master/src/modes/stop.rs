//! A requested stop (Ctrl-C or SIGTERM): heard on a thread of its own from before the
//! run starts, so the run, in process or on the cluster, ends after its last finished
//! generation with its checkpoint, and the process exits with the shell's status for the
//! signal (130, 143): a stop, not an error (1), and not a finished run (0).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Which stop was asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT: Ctrl-C on a terminal.
    Interrupt,
    /// SIGTERM: a service manager's stop.
    Terminate,
}

impl StopSignal {
    /// The exit status of a run stopped so: 128 + the signal's number, as a shell
    /// reports a process the signal ended.
    pub fn exit_status(self) -> u8 {
        match self {
            StopSignal::Interrupt => 130,
            StopSignal::Terminate => 143,
        }
    }

    /// The signal's name, for the log.
    pub fn name(self) -> &'static str {
        match self {
            StopSignal::Interrupt => "SIGINT",
            StopSignal::Terminate => "SIGTERM",
        }
    }
}

/// The stop once asked for: a flag the in-process pool reads, and a channel the
/// cluster's runtime awaits.
#[derive(Clone)]
pub struct StopRequest {
    flag: Arc<AtomicBool>,
    asked: tokio::sync::watch::Receiver<Option<StopSignal>>,
}

impl StopRequest {
    /// Listens for Ctrl-C and SIGTERM from now on (the handlers are in place when this
    /// returns), for the rest of the process.
    pub fn listen() -> std::io::Result<StopRequest> {
        let flag = Arc::new(AtomicBool::new(false));
        let (sender, asked) = tokio::sync::watch::channel(None);
        let (ready, installed) = std::sync::mpsc::channel();
        let set = Arc::clone(&flag);
        std::thread::Builder::new()
            .name("stop-signals".into())
            .spawn(move || {
                let runtime = match tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                {
                    Ok(runtime) => runtime,
                    Err(err) => {
                        let _ = ready.send(Err(err));
                        return;
                    }
                };
                runtime.block_on(async move {
                    let mut signals = match Signals::install() {
                        Ok(signals) => {
                            let _ = ready.send(Ok(()));
                            signals
                        }
                        Err(err) => {
                            let _ = ready.send(Err(err));
                            return;
                        }
                    };
                    let signal = signals.next().await;
                    set.store(true, Ordering::SeqCst);
                    let _ = sender.send(Some(signal));
                    tracing::warn!(
                        signal = signal.name(),
                        "stopping after the runs in progress; a second Ctrl-C or SIGTERM ends \
                         the process at once (the last checkpoint stays)"
                    );
                    let again = signals.next().await;
                    std::process::exit(again.exit_status().into());
                });
            })?;
        installed
            .recv()
            .map_err(|_| std::io::Error::other("the signal thread ended"))??;
        Ok(StopRequest { flag, asked })
    }

    /// The flag the in-process pool reads.
    pub fn flag(&self) -> &AtomicBool {
        &self.flag
    }

    /// The stop, if one was asked for.
    pub fn signal(&self) -> Option<StopSignal> {
        *self.asked.borrow()
    }

    /// Resolves once a stop is asked for.
    pub async fn asked(&self) -> StopSignal {
        let mut asked = self.asked.clone();
        match asked.wait_for(Option::is_some).await {
            Ok(signal) => signal.expect("waited for one"),
            // The signal thread never ends; were it gone, no stop could come.
            Err(_) => std::future::pending().await,
        }
    }
}

#[cfg(unix)]
struct Signals {
    terminate: tokio::signal::unix::Signal,
    interrupt: tokio::signal::unix::Signal,
}

#[cfg(unix)]
impl Signals {
    fn install() -> std::io::Result<Signals> {
        use tokio::signal::unix::{SignalKind, signal};
        Ok(Signals {
            terminate: signal(SignalKind::terminate())?,
            interrupt: signal(SignalKind::interrupt())?,
        })
    }

    async fn next(&mut self) -> StopSignal {
        tokio::select! {
            _ = self.terminate.recv() => StopSignal::Terminate,
            _ = self.interrupt.recv() => StopSignal::Interrupt,
        }
    }
}

#[cfg(not(unix))]
struct Signals;

#[cfg(not(unix))]
impl Signals {
    fn install() -> std::io::Result<Signals> {
        Ok(Signals)
    }

    async fn next(&mut self) -> StopSignal {
        let _ = tokio::signal::ctrl_c().await;
        StopSignal::Interrupt
    }
}
