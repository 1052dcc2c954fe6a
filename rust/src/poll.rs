//! Cooperative interruption of long core loops (the continuations).
//!
//! The core never talks to Python: a caller hands in a check closure (the bindings pass one that
//! runs Python's signal handlers, so Ctrl-C becomes [`QzsError::Interrupted`](crate::QzsError)),
//! and the loops call [`Poll::tick`] once per corrector iteration or point. `tick` reads the
//! clock only (~20 ns) and calls the check when `interval` of wall time has passed since the
//! last call; an error from the check aborts the run and is returned unchanged.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::error::{QzsError, Result};

/// The interval the bindings use (as for the time integration).
pub const INTERVAL: Duration = Duration::from_millis(200);

/// A rate-limited check.
pub struct Poll<'a> {
    check: Option<&'a mut dyn FnMut() -> Result<()>>,
    interval: Duration,
    last: Instant,
}

impl<'a> Poll<'a> {
    /// Calls `check` at most once per `interval` of wall time (every tick if it is zero).
    pub fn new(interval: Duration, check: &'a mut dyn FnMut() -> Result<()>) -> Self {
        Poll {
            check: Some(check),
            interval,
            last: Instant::now(),
        }
    }

    /// Never checks (the plain `run` entry points).
    pub fn never() -> Poll<'static> {
        Poll {
            check: None,
            interval: Duration::MAX,
            last: Instant::now(),
        }
    }

    /// Runs the check if the interval has passed; its error stops the caller.
    #[inline]
    pub fn tick(&mut self) -> Result<()> {
        if let Some(check) = self.check.as_mut() {
            if self.last.elapsed() >= self.interval {
                check()?;
                self.last = Instant::now();
            }
        }
        Ok(())
    }
}

/// The check of a run that another thread cancels by setting `flag`: `Err(Interrupted)` once
/// it is set.
pub fn cancelled(flag: &AtomicBool) -> Result<()> {
    if flag.load(Ordering::Relaxed) {
        Err(QzsError::Interrupted)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_interval_checks_every_tick_and_passes_the_error_on() {
        let mut n = 0;
        let mut f = || {
            n += 1;
            if n >= 3 {
                Err(QzsError::Interrupted)
            } else {
                Ok(())
            }
        };
        {
            let mut p = Poll::new(Duration::ZERO, &mut f);
            assert!(p.tick().is_ok());
            assert!(p.tick().is_ok());
            assert!(matches!(p.tick(), Err(QzsError::Interrupted)));
        }
        assert_eq!(n, 3);
        let mut never = Poll::never();
        for _ in 0..1000 {
            assert!(never.tick().is_ok());
        }
    }

    #[test]
    fn long_interval_does_not_check() {
        let mut n = 0;
        let mut f = || {
            n += 1;
            Err(QzsError::Interrupted)
        };
        {
            let mut p = Poll::new(Duration::from_secs(3600), &mut f);
            for _ in 0..1000 {
                assert!(p.tick().is_ok());
            }
        }
        assert_eq!(n, 0);
    }
}
