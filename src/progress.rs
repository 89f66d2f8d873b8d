//! Draws the library's progress events on stderr: one indicatif bar per stage, notes as
//! lines.

use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressStyle};
use linksmith_app::Progress;

/// The bars of one command; dropping it clears the last bar.
#[derive(Default)]
pub struct Bars {
    current: Mutex<Option<ProgressBar>>,
}

impl Bars {
    /// Draws one event.
    pub fn draw(&self, event: Progress) {
        let mut current = self.current.lock().unwrap_or_else(|e| e.into_inner());
        match event {
            Progress::Stage { name, total } => {
                if let Some(old) = current.take() {
                    old.finish_and_clear();
                }
                let bar = ProgressBar::new(total as u64);
                bar.set_style(
                    ProgressStyle::with_template(
                        "{spinner} {prefix:<9} [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})",
                    )
                    .expect("the bar template is valid")
                    .progress_chars("=> "),
                );
                bar.set_prefix(name);
                *current = Some(bar);
            }
            Progress::Advance(n) => {
                if let Some(bar) = current.as_ref() {
                    bar.inc(n as u64);
                }
            }
            Progress::Value { name, value } => {
                if let Some(bar) = current.as_ref() {
                    bar.set_message(format!("{name} {}", linksmith_viz::significant(value)));
                }
            }
            Progress::Verified { checked, verified } => {
                if let Some(bar) = current.as_ref() {
                    bar.set_message(format!("{verified} of {checked} verified"));
                }
            }
            // Pictures for a live view; a terminal bar has no room for them.
            Progress::Candidates { .. } => {}
            Progress::Best {
                elapsed_s,
                solution,
                ..
            } => {
                let line = format!(
                    "best so far at {elapsed_s:.1} s: CD {}, OD {} ({} joints, {:.1} deg transmission, {:.2}x extent)",
                    linksmith_viz::significant(solution.cd),
                    linksmith_viz::significant(solution.od),
                    solution.joints,
                    solution.min_transmission_deg,
                    solution.extent_ratio,
                );
                match current.as_ref() {
                    Some(bar) => bar.suspend(|| eprintln!("{line}")),
                    None => eprintln!("{line}"),
                }
            }
            Progress::Note(message) => match current.as_ref() {
                Some(bar) => bar.suspend(|| eprintln!("note: {message}")),
                None => eprintln!("note: {message}"),
            },
        }
    }

    /// Runs `f` (which prints) with the bar hidden, so lines and bar do not mix.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        let current = self.current.lock().unwrap_or_else(|e| e.into_inner());
        match current.as_ref() {
            Some(bar) => bar.suspend(f),
            None => f(),
        }
    }

    /// Clears the bar of the last stage.
    pub fn finish(&self) {
        if let Some(bar) = self
            .current
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
        {
            bar.finish_and_clear();
        }
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Opens `dir`, or the default atlas (building it on first use, with progress bars).
pub fn open_atlas(
    dir: Option<&std::path::Path>,
    size: usize,
) -> anyhow::Result<linksmith_atlas::Atlas> {
    let bars = Bars::default();
    linksmith_app::atlas::open_or_build_default_atlas(
        dir,
        size,
        &|event| bars.draw(event),
        crate::util::cancel_flag(),
    )
}
