//! Ctrl-C for long commands: the first interrupt asks the work to stop at its next safe point (a
//! checkpoint, the end of a batch), the second exits at once.
//!
//! A parent that must not lose its signal to a child still starting up (`orchestrator study` at its
//! deadline, a test) starts the child with SIGINT and SIGTERM blocked ([`block_in_child`]): a signal
//! that comes before [`install`] then waits, and is handled as soon as the handler is in place.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Install the handler once; `first` is printed on the first interrupt (what will be kept).
pub fn install(first: &'static str) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(move || {
            if REQUESTED.swap(true, Ordering::SeqCst) {
                eprintln!("\nsecond interrupt: exiting now");
                std::process::exit(130);
            }
            eprintln!("\ninterrupt: {first} (Ctrl-C again to quit now)");
        });
        // The handler is in place: a signal held back since the start (block_in_child) arrives now.
        // pthread_sigmask: this process has threads by now (sigprocmask's effect there is unspecified);
        // threads started later inherit the unblocked mask.
        // SAFETY: plain libc calls on a local, initialised signal set.
        unsafe {
            let set = signal_set();
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    });
}

/// SIGINT and SIGTERM.
unsafe fn signal_set() -> libc::sigset_t {
    let mut set: libc::sigset_t = std::mem::zeroed();
    libc::sigemptyset(&mut set);
    libc::sigaddset(&mut set, libc::SIGINT);
    libc::sigaddset(&mut set, libc::SIGTERM);
    set
}

/// Start `cmd`'s process with SIGINT and SIGTERM blocked, so that one sent before its handler is
/// installed waits for it instead of killing the process without a checkpoint.
pub fn block_in_child(cmd: &mut std::process::Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: between fork and exec the child has one thread; the closure only builds a signal set
    // and calls sigprocmask, both async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            let set = signal_set();
            if libc::sigprocmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// Whether an interrupt has been requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}
