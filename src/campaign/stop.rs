//! SIGINT and SIGTERM as a flag that the campaign loop polls between lane groups, so that
//! an interrupted campaign keeps what is complete and says how to resume.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

/// The stop flag set by SIGINT and SIGTERM (registered once per process, on first use).
/// A second signal exits the process at once with `second_signal_exit` (the command's
/// interrupted exit code); what is complete stays.
pub fn stop_flag(second_signal_exit: u8) -> &'static Arc<AtomicBool> {
    static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    STOP.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // The first signal sets the flag; a second, with the flag set, exits.
            // Registration fails only for a forbidden signal; these two are allowed.
            let _ = signal_hook::flag::register_conditional_shutdown(
                signal,
                i32::from(second_signal_exit),
                Arc::clone(&flag),
            );
            let _ = signal_hook::flag::register(signal, Arc::clone(&flag));
        }
        flag
    })
}

/// Why a campaign stopped before its end.
#[derive(Debug)]
pub struct Interrupted {
    pub complete_runs: u64,
    pub total_runs: u64,
    /// the command that continues it, ready to paste
    pub resume: String,
}
