//! What the binaries print: lines on stdout that do not fail when the reader has gone
//! (`kestrel-sim | head -1`), and progress on stderr, a bar on a terminal and periodic
//! lines otherwise (CI logs, batch schedulers).

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// Prints `text` and a newline on stdout. A closed pipe or any other write error is
/// ignored: the run goes on and still writes its files.
pub fn line(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{text}");
    let _ = out.flush();
}

/// Prints `text` and a newline on stderr, ignoring write errors.
pub fn note(text: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{text}");
}

/// Progress of a batch of flights: an indicatif bar when stderr is a terminal, else a
/// line on stderr at most every `every` (and at the end).
#[derive(Debug)]
pub struct Progress {
    what: String,
    bar: Option<ProgressBar>,
    started: Instant,
    every: Duration,
    last: Mutex<Option<Instant>>,
}

impl Progress {
    /// Progress of `what`, lines every `every` without a terminal.
    pub fn new(what: &str, every: Duration) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(0);
            let style = ProgressStyle::with_template(
                "{msg} [{bar:40}] {pos}/{len} flights, {elapsed_precise} elapsed, about {eta} left",
            )
            .map(|s| s.progress_chars("=> "))
            .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar.set_message(what.to_string());
            bar.enable_steady_tick(Duration::from_millis(500));
            bar
        });
        Self {
            what: what.to_string(),
            bar,
            started: Instant::now(),
            every,
            last: Mutex::new(None),
        }
    }

    /// `done` of `total` flights finished.
    pub fn update(&self, done: u64, total: u64) {
        if let Some(bar) = &self.bar {
            if bar.length() != Some(total) {
                bar.set_length(total);
            }
            bar.set_position(done);
            return;
        }
        let now = Instant::now();
        let Ok(mut last) = self.last.lock() else {
            return;
        };
        let due = match *last {
            None => true,
            Some(at) => now.duration_since(at) >= self.every,
        };
        if due || done == total {
            *last = Some(now);
            note(&progress_line(
                &self.what,
                done,
                total,
                now.duration_since(self.started),
            ));
        }
    }

    /// Removes the bar (a terminal) or does nothing.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// `what: done/total flights (p %), N s elapsed, about M s left`.
pub fn progress_line(what: &str, done: u64, total: u64, elapsed: Duration) -> String {
    let secs = elapsed.as_secs_f64();
    let share = if total > 0 {
        done as f64 / total as f64
    } else {
        1.0
    };
    let left = if done > 0 && done < total {
        format!(
            ", about {:.0} s left",
            secs * (total - done) as f64 / done as f64
        )
    } else {
        String::new()
    };
    format!(
        "{what}: {done}/{total} flights ({:.0} %), {secs:.0} s elapsed{left}",
        100.0 * share
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_lines_say_how_far_and_how_long() {
        let l = progress_line("sweep", 25, 100, Duration::from_secs(10));
        assert_eq!(
            l,
            "sweep: 25/100 flights (25 %), 10 s elapsed, about 30 s left"
        );
        let l = progress_line("sweep", 100, 100, Duration::from_secs(40));
        assert_eq!(l, "sweep: 100/100 flights (100 %), 40 s elapsed");
    }
}
