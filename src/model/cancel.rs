//! Cooperative cancellation of long computations, without a clock and without I/O.
//!
//! A shell that runs a job with a deadline (the service) creates a [`CancelFlag`], runs the job
//! inside [`scope`] on the job's thread, and sets the flag when the deadline passes or nobody
//! waits for the answer any more. The model's and planners' loops poll [`requested`] (one
//! thread-local read and one atomic load) and, once it is set, skip the rest of their work while
//! keeping the shapes of what they return (one position per UAV, one command per UAV), so no
//! caller indexes out of bounds. The values of a cancelled computation mean nothing: the shell
//! that cancelled it discards them. Outside a scope nothing is ever cancelled, so the CLI, batch
//! runs and training behave exactly as before.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A flag a shell sets to ask a job to stop; a child flag also stops when its parent is set (a
/// request's flag under the service's shutdown flag).
#[derive(Debug, Clone, Default)]
pub struct CancelFlag {
    own: Arc<AtomicBool>,
    parent: Option<Arc<AtomicBool>>,
}

impl CancelFlag {
    /// A flag that is not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new flag that also reads as set once `self` is set.
    pub fn child(&self) -> Self {
        CancelFlag {
            own: Arc::new(AtomicBool::new(false)),
            parent: Some(Arc::clone(&self.own)),
        }
    }

    /// Ask the job to stop.
    pub fn cancel(&self) {
        self.own.store(true, Ordering::Relaxed);
    }

    /// Whether this flag (or its parent) is set.
    pub fn is_cancelled(&self) -> bool {
        self.own.load(Ordering::Relaxed)
            || self
                .parent
                .as_ref()
                .is_some_and(|p| p.load(Ordering::Relaxed))
    }
}

thread_local! {
    static CURRENT: RefCell<Option<CancelFlag>> = const { RefCell::new(None) };
}

/// Run `f` on this thread with `flag` as the flag [`requested`] reads; the previous flag (if
/// any) is restored afterwards, also when `f` panics.
pub fn scope<T>(flag: &CancelFlag, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<CancelFlag>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let prev = self.0.take();
            CURRENT.with(|c| *c.borrow_mut() = prev);
        }
    }
    let prev = CURRENT.with(|c| c.borrow_mut().replace(flag.clone()));
    let _restore = Restore(prev);
    f()
}

/// The flag of the scope this thread runs in, if any (for a loop that polls often, or to hand
/// to a solver's callback).
pub fn current() -> Option<CancelFlag> {
    CURRENT.with(|c| c.borrow().clone())
}

/// Whether the job running on this thread has been asked to stop.
pub fn requested() -> bool {
    CURRENT.with(|c| c.borrow().as_ref().is_some_and(CancelFlag::is_cancelled))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_reaches_only_its_scope_and_its_children() {
        assert!(!requested(), "outside a scope nothing is cancelled");
        let root = CancelFlag::new();
        let child = root.child();
        scope(&child, || {
            assert!(!requested());
            root.cancel();
            assert!(requested(), "the parent's flag reaches the child");
        });
        assert!(!requested(), "the scope is left behind");
        let other = CancelFlag::new();
        scope(&other, || assert!(!requested()));
        let r = std::panic::catch_unwind(|| scope(&child, || panic!("job failed")));
        assert!(r.is_err());
        assert!(!requested(), "a panicking job restores the previous flag");
    }
}
