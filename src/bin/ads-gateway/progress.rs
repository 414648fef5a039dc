//! A progress bar on stderr while a long command reads a file: drawn only
//! when stderr is a terminal (nothing in pipes, logs or CI), advanced by the
//! bytes read so it costs nothing per frame.

use std::fs::File;
use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over the bytes of `file`, hidden unless stderr is a terminal.
pub fn reading(file: &File, label: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let length = file.metadata().map(|m| m.len()).unwrap_or(0);
    let bar = ProgressBar::new(length);
    if let Ok(style) = ProgressStyle::with_template(
        "{msg} [{bar:40}] {percent:>3}% {binary_bytes}/{binary_total_bytes} {elapsed}/{duration}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(label.to_string());
    bar
}
