//! One module per subcommand; each has an `Args` (clap) and a `run`.

pub mod compare;
pub mod curve;
pub mod simulate;
