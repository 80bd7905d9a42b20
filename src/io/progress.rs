//! Progress bars for long jobs (training, evaluations), drawn on standard error.

/// The training progress bar (episodes `position`/`total`), or a hidden one when `show` is
/// false (then the shells print a line per checkpoint instead).
pub fn progress_bar(show: bool, total: u64, position: u64, prefix: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(total);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] ep {pos}/{len} | {msg} | {elapsed_precise} elapsed, {eta_precise} left",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    b.set_prefix(prefix.to_string());
    b.set_position(position);
    // The time left is estimated from this invocation's episodes only.
    b.reset_eta();
    b
}
