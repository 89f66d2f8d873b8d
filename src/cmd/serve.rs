//! `linksmith serve`: the web app (draw a curve, watch it synthesise, download the linkage)
//! on a local address; the server itself is `linksmith-server`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

use linksmith_app::retrievers::{Mode, Retrievers};
use linksmith_server::{Config, Server};

use crate::progress::open_atlas;
use crate::util::cancel_flag;

#[derive(clap::Args)]
pub struct Args {
    /// Address to listen on (port 0: any free port, printed at start).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Atlas directory (default: the cached default atlas, built on first use).
    #[arg(long)]
    pub atlas: Option<PathBuf>,
    /// Mechanisms in the default atlas when it has to be built.
    #[arg(long, default_value_t = linksmith_app::atlas::DEFAULT_ATLAS_SIZE)]
    pub atlas_size: usize,
    /// Jobs that run at once (each already uses every core).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub workers: u16,
    /// Jobs that may wait for a worker; beyond, submissions get 429 with Retry-After.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u16).range(0..=10000))]
    pub queue: u16,
    /// Seconds a job may run before it is cancelled.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..=86400))]
    pub job_time_limit: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let atlas = open_atlas(args.atlas.as_deref(), args.atlas_size)?;
    let retrievers = Retrievers::new(Mode::Auto, None, None, args.atlas.is_none());
    let config = Config {
        workers: usize::from(args.workers),
        queue: usize::from(args.queue),
        job_time_limit: Duration::from_secs(args.job_time_limit),
        ..Config::default()
    };
    let server = Server::new(atlas, retrievers, config)?;
    let stop = cancel_flag();
    linksmith_server::run(
        args.addr,
        server,
        move || stop.load(Ordering::SeqCst),
        |addr| eprintln!("listening on http://{addr}/ (Ctrl-C to stop)"),
    )
}
