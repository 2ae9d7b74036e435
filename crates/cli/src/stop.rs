//! SIGTERM and Ctrl-C as a flag that a run polls at every step: it stops there, writes its
//! checkpoint and ends `interrupted`, so that a batch system's time limit, `kill` or Ctrl-C cost
//! no work. (`sweep run` has its own handler: it also reports, and a second Ctrl-C quits.)

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The flag, set by the first SIGTERM or SIGINT the process receives; the handler lives on `rt`.
pub fn on_signal(rt: &tokio::runtime::Runtime) -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let set = flag.clone();
    rt.spawn(async move {
        use tokio::signal::unix::{signal, SignalKind};
        if let Ok(mut term) = signal(SignalKind::terminate()) {
            tokio::select! {
                _ = term.recv() => {}
                _ = tokio::signal::ctrl_c() => {}
            }
            set.store(true, Ordering::SeqCst);
            eprintln!("stopping at the next step: the checkpoint is written, and the same command resumes it");
        }
    });
    flag
}

/// A runtime for [`on_signal`] alone: one worker thread beside the run's own.
pub fn runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
}
