//! Lines on stdout that never panic. When the reader has gone (`tgrasp status | head -3`,
//! `tgrasp experiment | head -c0`), the rest is dropped quietly and the work goes on: the
//! results are in files, and a launcher that died of a closed pipe would leave its trials
//! undone.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static GONE: AtomicBool = AtomicBool::new(false);

/// Writes one line to stdout; false once its reader is gone (then nothing more is tried).
pub fn line(text: std::fmt::Arguments) -> bool {
    if GONE.load(Ordering::Relaxed) {
        return false;
    }
    let mut out = std::io::stdout().lock();
    let written = out
        .write_fmt(text)
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush());
    if written.is_err() {
        GONE.store(true, Ordering::Relaxed);
    }
    written.is_ok()
}

/// `println!` that survives a closed stdout (see [`line`]).
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::stdout::line(format_args!($($arg)*))
    };
}
pub(crate) use say;
