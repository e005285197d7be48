//! Ctrl-C, SIGTERM and SIGHUP for cnnslam's commands.
//!
//! A long command (`run`, `synth`, `predict`, `bench`, training) calls [`install`] with
//! [`Stop::Graceful`] and polls [`requested`] between frames: the first signal asks it to stop
//! there and write what it has, the second ends the process at once with [`EXIT_CODE`]. A short
//! command installs [`Stop::Immediate`]: the first signal ends it. Either way files are written
//! under temporary names and renamed when complete, so an interrupt never leaves a half file
//! under its final name.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The exit status of an interrupted command (128 + SIGINT, what shells report).
pub const EXIT_CODE: u8 = 130;

static REQUESTED: AtomicBool = AtomicBool::new(false);
static SIGNALS: AtomicUsize = AtomicUsize::new(0);

/// What the first signal does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// Set [`requested`]; the command stops at its next frame. A second signal exits.
    Graceful,
    /// Exit at once: the command has nothing half done worth keeping.
    Immediate,
}

/// Installs the handler for the whole process (once; a second call is an error).
///
/// # Errors
/// When the handler cannot be installed (already installed, or the OS refuses).
pub fn install(stop: Stop) -> Result<(), String> {
    ctrlc::set_handler(move || on_signal(stop))
        .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))
}

fn on_signal(stop: Stop) {
    let seen = SIGNALS.fetch_add(1, Ordering::SeqCst);
    if stop == Stop::Immediate || seen > 0 {
        eprintln!("\ninterrupted");
        std::process::exit(i32::from(EXIT_CODE));
    }
    REQUESTED.store(true, Ordering::SeqCst);
    eprintln!("\ninterrupted: stopping after the current frame and writing what is done (interrupt again to quit at once)");
}

/// Whether a stop was asked for (by a signal, or by [`request`]).
#[must_use]
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// Asks for a stop as the first signal would (for a command that stops itself, and tests).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// The error a command returns when it stopped early on request; `main` turns it into
/// [`EXIT_CODE`].
#[derive(Debug)]
pub struct Interrupted {
    /// What was kept, for the last line the user sees.
    pub kept: String,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted; {}", self.kept)
    }
}

impl std::error::Error for Interrupted {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_is_seen_and_the_error_says_what_was_kept() {
        assert!(!requested());
        request();
        assert!(requested());
        let e = Interrupted {
            kept: "the run folder out/ has frames 0–41".into(),
        };
        assert_eq!(
            e.to_string(),
            "interrupted; the run folder out/ has frames 0–41"
        );
    }
}
