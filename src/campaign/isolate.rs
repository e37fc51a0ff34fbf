//! Panic isolation and fault injection: one run's panic is recorded as its status and
//! never aborts a campaign; environment variables make a chosen run or group panic, for
//! the failure-isolation tests.

use crate::control::ControllerSpec;
use crate::sim::{RunRecord, RunStatus};

thread_local! {
    /// Set while this thread flies a lane group whose panic will be flown again run by run.
    static QUIET_PANICS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// While alive, a panic on this thread is not printed by the panic hook (the run that
/// panics is flown again on its own and prints it then, once). Installs, on first use, a
/// process-wide hook that defers to the previous one unless this thread's flag is set;
/// dropping restores the flag it found, so guards nest.
pub(super) struct QuietPanics {
    was: bool,
}

impl QuietPanics {
    pub(super) fn new() -> Self {
        static HOOK: std::sync::Once = std::sync::Once::new();
        HOOK.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if !QUIET_PANICS.with(std::cell::Cell::get) {
                    previous(info);
                }
            }));
        });
        Self { was: QUIET_PANICS.with(|q| q.replace(true)) }
    }
}

impl Drop for QuietPanics {
    fn drop(&mut self) {
        QUIET_PANICS.with(|q| q.set(self.was));
    }
}

/// Run `flight` (run `run` with `spec`), catching a panic as status `panicked` with its
/// message.
pub fn isolated(run: u64, spec: &ControllerSpec, flight: impl FnOnce() -> RunRecord) -> RunRecord {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(flight)).unwrap_or_else(|payload| RunRecord {
        run,
        controller: spec.kind(),
        status: RunStatus::Panicked { reason: panic_message(payload.as_ref()) },
        metrics: None,
    })
}

/// The text of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a panic with a non-text payload".into())
}

/// Fault injection for the failure-isolation tests: with `PROX_MC_FAULT_PANIC_RUN=N` in
/// the environment, run `N` panics inside its flight (every controller). Read once.
pub(super) fn fault_panic_run() -> Option<u64> {
    static RUN: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    fault_run(&RUN, "PROX_MC_FAULT_PANIC_RUN")
}

/// Fault injection: with `PROX_MC_FAULT_PANIC_GROUP=N`, the lane group holding run `N`
/// panics, and run `N` flown alone does not. Read once.
pub(super) fn fault_panic_group() -> Option<u64> {
    static RUN: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    fault_run(&RUN, "PROX_MC_FAULT_PANIC_GROUP")
}

/// The run number in environment variable `var`, read into `cell` once.
fn fault_run(cell: &std::sync::OnceLock<Option<u64>>, var: &str) -> Option<u64> {
    *cell.get_or_init(|| std::env::var(var).ok().and_then(|v| v.parse().ok()))
}
