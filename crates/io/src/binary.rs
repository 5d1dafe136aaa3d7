//! The `main` every garm binary shares: Ctrl-C handling and SIGPIPE set up before any
//! thread exists, then the command, then one error line and the exit code.

use std::fmt::Display;
use std::process::ExitCode;

use crate::interrupt;

/// Runs a binary's command: installs the Ctrl-C handler ([`interrupt::install`]) and the
/// default SIGPIPE disposition first, then `command`. On error it prints `error: {err:#}`
/// to stderr (for an `anyhow::Error` the whole chain of causes, `: `-separated) and
/// returns failure (1); a failure caused by Ctrl-C removing an output exits 130 quietly.
pub fn run_main<E: Display>(command: impl FnOnce() -> Result<(), E>) -> ExitCode {
    interrupt::install();
    restore_default_sigpipe();
    match command() {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            interrupt::exit_if_interrupted();
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

/// Dies quietly on a closed pipe (`garm ... | head`), as command-line tools do, instead of
/// panicking in `println!`: Rust ignores SIGPIPE by default.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called by `run_main` before the command starts any thread; SIG_DFL is a
    // valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
