//! The remote copies' wake-up, off the loop: a helper thread that notifies the setpoint copy's
//! wake event ([`messages::ports::RemoteWake`]) after a tick published the remote copies, so a
//! bridge (`dujd-bridge --side arm`, or iceoryx2's tunnel with `--listener`) sends them on at
//! once instead of polling for them.
//!
//! Why a thread: the notify is a socket send, I/O the tick must not do. The tick only calls
//! [`RemoteWakeThread::signal`]: an atomic store and [`std::thread::Thread::unpark`], which
//! allocates nothing, locks nothing and, while the helper sleeps, makes one futex wake-up
//! system call that never blocks. Signals that come while the helper is busy coalesce into one
//! notify: a wake means "copies are waiting", and the bridge drains them all.
//!
//! Started in [`crate::run::Daemon::new`], before the loop's real-time settings, so pinning the
//! loop moves it off the loop's CPU like the logger; stopped and joined on drop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use anyhow::Context;
use messages::ports::{PortConfig, RemoteWake};

/// The helper thread and what the tick shares with it.
#[derive(Debug)]
pub struct RemoteWakeThread {
    shared: Arc<Shared>,
    thread: std::thread::Thread,
    handle: Option<JoinHandle<()>>,
}

#[derive(Debug, Default)]
struct Shared {
    /// Copies were published since the last notify.
    pending: AtomicBool,
    stop: AtomicBool,
}

impl RemoteWakeThread {
    /// Starts the thread, which opens the wake event `service` on a node of its own (named
    /// `cfg.node_name`, in `cfg.iceoryx_prefix`'s domain). Start-up only: fails with the
    /// opening error.
    pub fn start(cfg: &PortConfig, service: &str) -> anyhow::Result<Self> {
        let shared = Arc::new(Shared::default());
        let (ready_tx, ready_rx) = mpsc::channel();
        let (cfg, service, thread_shared) = (cfg.clone(), service.to_owned(), Arc::clone(&shared));
        let handle = std::thread::Builder::new()
            .name("remote-wake".into())
            .spawn(move || {
                let wake = match RemoteWake::open(&cfg, &service) {
                    Ok(w) => w,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(()));
                notify_loop(&wake, &thread_shared);
            })
            .context("starting the remote-wake thread")?;
        ready_rx
            .recv()
            .context("the remote-wake thread ended at start-up")?
            .context("opening the remote copies' wake event")?;
        Ok(Self { shared, thread: handle.thread().clone(), handle: Some(handle) })
    }

    /// From the tick, after it published remote copies: wakes the helper, which notifies.
    pub fn signal(&self) {
        self.shared.pending.store(true, Ordering::Release);
        self.thread.unpark();
    }
}

/// Notifies once per batch of signals until asked to stop. A failed notify is not retried: the
/// next tick signals again, and a bridge also polls.
fn notify_loop(wake: &RemoteWake, shared: &Shared) {
    while !shared.stop.load(Ordering::Acquire) {
        if shared.pending.swap(false, Ordering::AcqRel) {
            let _ = wake.notify();
        } else {
            std::thread::park();
        }
    }
}

impl Drop for RemoteWakeThread {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        self.thread.unpark();
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}
