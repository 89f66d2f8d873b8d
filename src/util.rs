//! Small helpers shared by the subcommands: error printing, standard output that survives a
//! closed pipe, bounded numeric arguments, the Ctrl-C flag.

use std::io::Write;

/// Prints an error and its chain of causes to stderr, skipping causes whose text the
/// message above already contains (library errors often quote their source).
pub fn report_error(error: &anyhow::Error) {
    let mut shown = error.to_string();
    eprintln!("error: {shown}");
    // The library names its option; the user typed a flag.
    if let Some(linksmith_synth::Error::Options { option, .. }) =
        error.chain().find_map(|cause| cause.downcast_ref())
    {
        eprintln!("  (the flag --{})", option.replace('_', "-"));
    }
    for cause in error.chain().skip(1) {
        let text = cause.to_string();
        if !shown.contains(&text) {
            eprintln!("  caused by: {text}");
            shown = text;
        }
    }
}

/// The one atomic writer lives in the library; subcommands use it from here.
pub use linksmith_app::write_atomic;

/// The reader of standard output went away (`linksmith layers M | head`): not a failure, so
/// `main` exits 0 without a message; any other write error is reported.
#[derive(Debug)]
pub struct ClosedPipe;

impl std::fmt::Display for ClosedPipe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("standard output was closed")
    }
}

impl std::error::Error for ClosedPipe {}

/// Writes to standard output. A closed pipe becomes [`ClosedPipe`]; another failure (a full
/// disk behind `> /dev/full`) an error naming standard output. Use through [`outln!`] and
/// [`out!`], never `println!` (which panics on both).
pub fn write_stdout(args: std::fmt::Arguments<'_>) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    match lock.write_fmt(args).and_then(|()| lock.flush()) {
        Ok(()) => Ok(()),
        Err(error) if error.kind() == std::io::ErrorKind::BrokenPipe => Err(ClosedPipe.into()),
        Err(error) => Err(anyhow::Error::new(error).context("cannot write to standard output")),
    }
}

/// `println!` that returns `anyhow::Result<()>` instead of panicking (see [`write_stdout`]).
#[macro_export]
macro_rules! outln {
    () => {
        $crate::util::write_stdout(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::util::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that returns `anyhow::Result<()>` instead of panicking (see [`write_stdout`]).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::util::write_stdout(format_args!($($arg)*))
    };
}

/// Prints one JSON value on its own line to stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    let text = linksmith_app::to_json_text(value)?;
    outln!("{text}")
}

/// Most crank angles `simulate`, `layers` and `build` accept: a 20-joint mechanism's paths
/// at this many angles take about 320 MB.
pub const MAX_STEPS: usize = 1_000_000;

/// Parses a crank-angle count in `1..=MAX_STEPS`.
pub fn parse_steps(text: &str) -> Result<usize, String> {
    parse_count(text, MAX_STEPS)
}

/// Most worker threads `--threads` accepts (beyond the cores, threads only add overhead; tens
/// of thousands take minutes to start).
pub const MAX_THREADS: usize = 1024;

/// Parses a worker thread count in `1..=MAX_THREADS`.
pub fn parse_threads(text: &str) -> Result<usize, String> {
    parse_count(text, MAX_THREADS)
}

/// A whole number in `1..=max`, or a message naming the range and the text given.
fn parse_count(text: &str, max: usize) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(count) if (1..=max).contains(&count) => Ok(count),
        _ => Err(format!("must be a whole number in 1..={max}, got {text:?}")),
    }
}

/// A flag set when the user presses Ctrl-C (the handler is installed on first use), so long
/// work can stop cleanly and leave no half-written output.
pub fn cancel_flag() -> &'static std::sync::atomic::AtomicBool {
    static FLAG: std::sync::OnceLock<&'static std::sync::atomic::AtomicBool> =
        std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag: &'static std::sync::atomic::AtomicBool =
            Box::leak(Box::new(std::sync::atomic::AtomicBool::new(false)));
        // A second Ctrl-C while stopping exits at once.
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, std::sync::atomic::Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\nstopping (Ctrl-C again to quit now)...");
        });
        flag
    })
}

/// `--open` / `--closed` (clap makes them exclusive): `None` when neither, so it is detected.
pub fn closed_flag(open: bool, closed: bool) -> Option<bool> {
    if open {
        Some(false)
    } else if closed {
        Some(true)
    } else {
        None
    }
}
