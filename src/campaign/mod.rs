//! The campaign engine: every run's scenario drawn from its keyed streams and flown with
//! every controller (paired, common random numbers), chunk after chunk, each complete
//! chunk handed in run order to a closure. The engine knows nothing of files: `cmd::run`
//! gives the chunks to `output::RunsWriter`.

mod chunks;
mod fly;
mod isolate;
mod outcome;
mod spec;
mod stop;
mod traces;

pub use chunks::{CHUNK_RUNS, Shard, chunk_count, chunk_runs, fly_chunks};
pub use fly::{
    RunRow, fly_group, fly_nominal, fly_one, fly_one_group, fly_replay, fly_replay_every, fly_replay_group, fly_run,
    sample_failed,
};
pub use isolate::{isolated, panic_message};
pub use outcome::{Flown, RunOutcome, StatusCounts};
pub use spec::{Campaign, Keep, MAX_TRACED_RUNS, NoNominal, TraceSpec};
pub use stop::{Interrupted, stop_flag};
pub use traces::{Band, TracedRun, band, error_norm, evenly_spaced, fly_traces, kept_runs};
