//! Logs of `skycover serve`: one line per request (written by [`super::telemetry::track`]) and
//! the service's warnings, on standard error, as text or as JSON (one object a line).
//!
//! The filter is `--log-level` when given, else `RUST_LOG`, else `info`; both take
//! tracing-subscriber's directives (`warn`, `skycover=debug`, `skycover::request=off`, ...).

use anyhow::Context;
use tracing_subscriber::EnvFilter;

/// The target of the per-request lines (`RUST_LOG=skycover::request=off` silences them).
pub const REQUEST_TARGET: &str = "skycover::request";

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// `2026-12-14T00:52:08.123Z  INFO skycover::request: request method="POST" ...`
    Text,
    /// `{"timestamp": ..., "level": "INFO", "target": "skycover::request", "method": "POST", ...}`
    Json,
}

/// The filter of `--log-level` (when given) or `RUST_LOG` (when set), else `info`.
pub fn filter(level: Option<&str>) -> anyhow::Result<EnvFilter> {
    match level {
        Some(l) => EnvFilter::try_new(l).with_context(|| {
            format!("--log-level {l:?}: expected a level (error, warn, info, debug, trace, off) or directives such as skycover=debug")
        }),
        None => match std::env::var("RUST_LOG") {
            Ok(v) if !v.trim().is_empty() => EnvFilter::try_new(&v).with_context(|| {
                format!("RUST_LOG={v:?}: expected a level (error, warn, info, debug, trace, off) or directives such as skycover=debug")
            }),
            _ => Ok(EnvFilter::new("info")),
        },
    }
}

/// The subscriber of `format` writing the lines `filter` lets through to `writer`.
pub fn subscriber<W>(
    filter: EnvFilter,
    format: LogFormat,
    writer: W,
) -> Box<dyn tracing::Subscriber + Send + Sync>
where
    W: for<'a> tracing_subscriber::fmt::MakeWriter<'a> + Send + Sync + 'static,
{
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(writer);
    match format {
        LogFormat::Text => Box::new(builder.with_ansi(false).finish()),
        LogFormat::Json => Box::new(
            builder
                .json()
                .flatten_event(true)
                .with_current_span(false)
                .finish(),
        ),
    }
}

/// Install the process-wide subscriber, writing to standard error.
pub fn init(level: Option<&str>, format: LogFormat) -> anyhow::Result<()> {
    let sub = subscriber(filter(level)?, format, std::io::stderr);
    tracing::subscriber::set_global_default(sub)
        .map_err(|e| anyhow::anyhow!("cannot install the logger: {e}"))
}
