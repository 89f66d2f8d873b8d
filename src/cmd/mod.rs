//! One module per subcommand; each has an `Args` (clap) and a `run`.

pub mod animate;
pub mod atlas;
pub mod bench;
pub mod build;
pub mod compare;
pub mod curve;
pub mod docs;
pub mod eval;
pub mod index;
pub mod knobs;
pub mod layers;
pub mod serve;
pub mod simulate;
pub mod synth;
pub mod train;
