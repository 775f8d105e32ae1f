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
        let _ = set_mask(libc::SIG_UNBLOCK);
    });
}

fn set_mask(how: libc::c_int) -> std::io::Result<()> {
    // SAFETY: plain libc calls on a local, initialised signal set; sigprocmask is async-signal-safe
    // (block_in_child calls this between fork and exec).
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
        if libc::sigprocmask(how, &set, std::ptr::null_mut()) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// Start `cmd`'s process with SIGINT and SIGTERM blocked, so that one sent before its handler is
/// installed waits for it instead of killing the process without a checkpoint.
pub fn block_in_child(cmd: &mut std::process::Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure only calls sigprocmask, which is async-signal-safe after fork.
    unsafe {
        cmd.pre_exec(|| set_mask(libc::SIG_BLOCK));
    }
}

/// Whether an interrupt has been requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}
