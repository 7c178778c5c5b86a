//! `tracing` subscriber: `RUST_LOG` honoured, `info` by default, logs on stderr, each log
//! statement rate-limited (`mavins::daemon::log_limit`).
use tracing_subscriber::EnvFilter;

pub fn init() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(mavins::daemon::log_limit::LimitedStderr::default())
        .try_init();
}
