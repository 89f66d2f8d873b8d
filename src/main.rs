//! The `linksmith` command line: parses arguments, calls the library crates, prints results.
//!
//! Exit codes: 0 success, 1 a failure (bad input, a locked mechanism where one was not
//! allowed, an I/O error), 2 a usage error (reported by clap).

use clap::{Parser, Subcommand};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[macro_use]
mod util;
mod cmd;
mod progress;

/// Design planar one-degree-of-freedom linkages that trace a target path.
#[derive(Parser)]
#[command(name = "linksmith", version, about, propagate_version = true)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true, value_parser = util::parse_threads)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Design mechanisms whose chosen joint traces a target curve.
    #[command(after_help = "Examples:
  linksmith synth --target examples/heart.csv
      best five solutions within the default limits (5x the target's box, 10 degrees
      from a dead centre); pictures and mechanism files in linksmith-out/heart/
  linksmith synth --target drawing.svg --path-id guide --front --report run.html
      the SVG element with id \"guide\"; also the best four-bar, six-bar, ...; an HTML report
  linksmith synth --target stroke.csv --open --max-joints 7 --units mm --json > out.json
      an open stroke, six-bars at most, in millimetres, machine-readable")]
    Synth(cmd::synth::Args),
    /// Run synthesis on every curve of a benchmark suite and print the paper-style table.
    #[command(after_help = "Examples:
  linksmith eval --suite benchmarks/shapes
      the shipped suite (ten curves), one row per curve and the mean CD/OD
  linksmith eval --suite benchmarks/shapes --runs 5 --max-joints 7 --max-joints 20 --json
      the paper's protocol (best of 5 runs), once per joint limit, as JSON lines")]
    Eval(cmd::eval::Args),
    /// Simulate a mechanism through its crank rotation and write every joint's path.
    #[command(after_help = "Examples:
  linksmith simulate examples/fourbar.json
      does it turn all the way round? (or where it locks), and the target joint's box
  linksmith simulate examples/jansen.json --steps 720 --angles 0:2pi --csv paths.csv --svg m.svg")]
    Simulate(cmd::simulate::Args),
    /// Compare two curves: Chamfer and ordered distance, and the best registration.
    Compare(cmd::compare::Args),
    /// Inspect a target curve.
    Curve(cmd::curve::Args),
    /// Build, inspect and sample mechanism atlases.
    Atlas(cmd::atlas::Args),
    /// Assign links to layers so the mechanism can be built without collisions.
    #[command(after_help = "Example:
  linksmith layers examples/jansen.json --max-layers 6 --json")]
    Layers(cmd::layers::Args),
    /// Write what is needed to build a mechanism: layer table, 3-D view, cutting sheets.
    #[command(after_help = "Example:
  linksmith build examples/jansen.json --out jansen-build --mm-per-unit 2 --hole 4 --bar-width 10
      cutting sheets (SVG, DXF), a 3-D view and the layer table in jansen-build/")]
    Build(cmd::build::Args),
    /// Animate a mechanism (SVG, GIF or PNG).
    #[command(after_help = "Examples:
  linksmith animate examples/jansen.json --out jansen.gif
  linksmith animate linksmith-out/heart/solution-1.json --target examples/heart.csv --out heart.svg")]
    Animate(cmd::animate::Args),
    /// Serve the web app: draw a curve, watch it synthesise, download the linkage.
    #[command(after_help = "Examples:
  linksmith serve
      http://127.0.0.1:8080/ with the default atlas, one job at a time, eight waiting
  linksmith serve --addr 0.0.0.0:8080 --workers 2 --queue 16 --job-time-limit 600")]
    Serve(cmd::serve::Args),
    /// Train the learned retrieval model (contrastive, GHop) on an atlas.
    Train(cmd::train::Args),
    /// Precompute the learned model's embedding index of an atlas.
    Index(cmd::index::Args),
    /// Run a benchmark and print its figures (JSON lines with --json).
    Bench(cmd::bench::Args),
    /// Print a shell completion script: `linksmith completions bash > ~/.local/share/bash-completion/completions/linksmith`.
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff): `linksmith man > linksmith.1`.
    Man,
}

fn main() {
    let cli = Cli::parse();
    if let Some(threads) = cli.threads
        && let Err(error) = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
    {
        eprintln!("error: could not start {threads} worker threads: {error}");
        std::process::exit(1);
    }
    let result = match cli.command {
        Command::Synth(args) => cmd::synth::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::Simulate(args) => cmd::simulate::run(args),
        Command::Compare(args) => cmd::compare::run(args),
        Command::Curve(args) => cmd::curve::run(args),
        Command::Atlas(args) => cmd::atlas::run(args),
        Command::Layers(args) => cmd::layers::run(args),
        Command::Build(args) => cmd::build::run(args),
        Command::Animate(args) => cmd::animate::run(args),
        Command::Serve(args) => cmd::serve::run(args),
        Command::Train(args) => cmd::train::run(args),
        Command::Index(args) => cmd::index::run(args),
        Command::Bench(args) => cmd::bench::run(args),
        Command::Completions { shell } => cmd::docs::completions::<Cli>(shell),
        Command::Man => cmd::docs::man::<Cli>(),
    };
    if let Err(error) = result {
        if error.chain().any(|cause| cause.is::<util::ClosedPipe>()) {
            return;
        }
        util::report_error(&error);
        std::process::exit(1);
    }
}
