//! Panics of the `mcap` crate on malformed input, contained: mcap 0.25's readers index past
//! short slices on some corrupt chunks (found by fuzzing, `tests/fuzz.rs`). [`contained`] turns
//! such a panic into `None` without the panic message a user would otherwise see before the
//! clean error; panics anywhere else are reported as before.

use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Once;

thread_local! {
    /// Whether this thread is inside [`contained`].
    static CONTAINING: Cell<bool> = const { Cell::new(false) };
}

/// Installs, once per process, a panic hook that stays silent inside [`contained`] and hands
/// every other panic to the hook that was there before.
fn install_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !CONTAINING.with(Cell::get) {
                previous(info);
            }
        }));
    });
}

/// Runs `f`; `None` if it panicked.
pub fn contained<R>(f: impl FnOnce() -> R) -> Option<R> {
    install_hook();
    let was = CONTAINING.with(|c| c.replace(true));
    let result = catch_unwind(AssertUnwindSafe(f));
    CONTAINING.with(|c| c.set(was));
    result.ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_none_and_a_value_passes() {
        assert_eq!(contained(|| 7), Some(7));
        let v: Vec<u8> = vec![1, 2];
        assert_eq!(contained(|| v[5]), None);
        assert!(!CONTAINING.with(Cell::get));
    }
}
