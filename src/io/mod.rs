//! The floor every shell stands on: what the service, the batch runner and the training and
//! evaluation commands share, none of which is specific to one of them. The shells import this
//! floor and the library below it, never each other; only the CLI (`cli` and `main.rs`) calls
//! into the service and the batch runner.
//!
//! - [`files`]: finding scenarios by bundled name or path, bounded reads of regular files,
//!   policy listings, atomic writes.
//! - [`http`]: a small HTTP/1.1 client (GET a status, POST JSON) over plain TCP.
//! - [`plot`]: line colours and the SVG line chart.
//! - [`progress`]: progress bars for long jobs.

pub mod files;
pub mod http;
pub mod plot;
pub mod progress;

/// `n` and the word, plural unless n is 1: "1 episode", "3 episodes".
pub fn plural(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}
