//! LinkSmith's web app: an HTTP API over the library facade (`linksmith-app`) and the one
//! page that uses it (draw or upload a curve, watch it synthesise, download the linkage).
//!
//! It owns only what a server adds to the facade:
//! - [`Config`] and [`Preset`]: the limits (workers, queue, time per job, how long finished
//!   jobs are kept) and the effort presets offered;
//! - `jobs`: the job manager (a bounded queue, a pool of worker threads that each call
//!   [`linksmith_app::design`], cancellation, the event log every watcher replays, expiry);
//! - `request`: the JSON body of `POST /api/jobs` checked field by field, so that a 400
//!   names the field;
//! - `files`: the files of a finished job, made on first request with the facade
//!   (mechanism JSON, animated SVG and GIF, build files and their zip, the HTML report);
//! - `routes`: the router, the server-sent event stream and the embedded page
//!   (`page.html`, no network needed);
//! - [`Server::serve`] and [`run`]: serving until a stop signal, then cancelling every job.
//!
//! The synthesis itself is the CLI's: the same facade call with the same options, so a job's
//! `result` is the object `linksmith synth --json` prints.

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use linksmith_app::retrievers::Retrievers;
use linksmith_atlas::Atlas;
use linksmith_synth::SynthesisOptions;

mod examples;
mod files;
mod jobs;
mod request;
#[cfg(test)]
mod request_fuzz;
mod routes;

pub use request::{MAX_COORDINATE, MAX_POINTS, MAX_SOLUTIONS, MIN_POINTS};

/// A named effort level the API's `"preset"` field picks.
#[derive(Debug, Clone)]
pub struct Preset {
    pub name: String,
    /// One line saying what it is for (shown by the page).
    pub help: String,
    pub options: SynthesisOptions,
}

impl Preset {
    /// The library's presets ([`SynthesisOptions::PRESETS`]), in its order (the first is the
    /// default).
    pub fn library() -> Vec<Preset> {
        SynthesisOptions::PRESETS
            .iter()
            .filter_map(|(name, help)| {
                Some(Preset {
                    name: name.to_string(),
                    help: help.to_string(),
                    options: SynthesisOptions::preset(name)?,
                })
            })
            .collect()
    }
}

/// The server's limits and offer.
#[derive(Debug, Clone)]
pub struct Config {
    /// Jobs that run at once (each already uses every core through rayon).
    pub workers: usize,
    /// Jobs that may wait for a worker; beyond, `POST /api/jobs` answers 429.
    pub queue: usize,
    /// A running job is cancelled after this long.
    pub job_time_limit: Duration,
    /// Finished jobs (and their files) are forgotten after this long...
    pub keep_finished: Duration,
    /// ...and beyond this many, oldest first.
    pub max_finished: usize,
    /// A job whose event-stream watchers have all gone, and which nobody polled, is
    /// cancelled after this long (a closed tab should not keep the cores busy).
    pub watcher_grace: Duration,
    /// Largest request body.
    pub max_body_bytes: usize,
    /// Bytes of generated files kept in memory over all jobs (beyond, files are made again
    /// on each request).
    pub file_cache_bytes: usize,
    /// How often time limits, watchers and expiry are checked.
    pub tick: Duration,
    /// Comment lines on idle event streams, so proxies keep them open and a gone client is
    /// noticed.
    pub keep_alive: Duration,
    /// The effort presets offered; the first is the default.
    pub presets: Vec<Preset>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            workers: 1,
            queue: 8,
            job_time_limit: Duration::from_secs(300),
            keep_finished: Duration::from_secs(3600),
            max_finished: 100,
            watcher_grace: Duration::from_secs(10),
            max_body_bytes: 1 << 20,
            file_cache_bytes: 256 << 20,
            tick: Duration::from_millis(500),
            keep_alive: Duration::from_secs(5),
            presets: Preset::library(),
        }
    }
}

impl Config {
    /// Refuses limits the server cannot work with.
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            (1..=64).contains(&self.workers),
            "workers must be in 1..=64, got {}",
            self.workers
        );
        anyhow::ensure!(
            self.queue <= 10_000,
            "queue must be at most 10000, got {}",
            self.queue
        );
        anyhow::ensure!(!self.presets.is_empty(), "at least one preset is needed");
        anyhow::ensure!(
            !self.job_time_limit.is_zero() && !self.tick.is_zero() && !self.keep_alive.is_zero(),
            "the job time limit, tick and keep-alive must be positive"
        );
        for preset in &self.presets {
            preset
                .options
                .validate()
                .map_err(|e| anyhow::anyhow!("preset {}: {e}", preset.name))?;
        }
        Ok(())
    }
}

/// The web app: its job manager (worker threads start here) and its router.
pub struct Server {
    jobs: Arc<jobs::Jobs>,
}

impl Server {
    /// Starts `config.workers` worker threads designing with `atlas` and `retrievers`.
    pub fn new(atlas: Atlas, retrievers: Retrievers, config: Config) -> anyhow::Result<Server> {
        config.validate()?;
        Ok(Server {
            jobs: jobs::Jobs::start(atlas, retrievers, config),
        })
    }

    /// The router (API and page), for serving or for driving in-process.
    pub fn router(&self) -> axum::Router {
        routes::router(self.jobs.clone())
    }

    /// Serves on `listener` until `stop` completes, then cancels every job, lets the event
    /// streams end, and waits for the workers.
    pub async fn serve(
        self,
        listener: tokio::net::TcpListener,
        stop: impl Future<Output = ()> + Send + 'static,
    ) -> std::io::Result<()> {
        let jobs = self.jobs.clone();
        let janitor = tokio::spawn(jobs::janitor(self.jobs.clone()));
        let shutdown = async move {
            stop.await;
            // Every job ends, so every event stream ends and the graceful shutdown can finish.
            jobs.shut_down();
        };
        let served = axum::serve(listener, self.router())
            .with_graceful_shutdown(shutdown)
            .await;
        janitor.abort();
        let jobs = self.jobs.clone();
        let _ = tokio::task::spawn_blocking(move || jobs.join_workers()).await;
        served
    }
}

/// Serves `server` on `addr` (a runtime of its own; blocks) until `stop()` turns true,
/// checked ten times a second. `listening` hears the bound address (port 0 picks one).
pub fn run(
    addr: SocketAddr,
    server: Server,
    stop: impl Fn() -> bool + Send + 'static,
    listening: impl FnOnce(SocketAddr),
) -> anyhow::Result<()> {
    // Synthesis runs on the worker threads and rayon's pool; the runtime only moves bytes.
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("linksmith-http")
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = listen(addr).map_err(|e| anyhow::anyhow!("cannot listen on {addr}: {e}"))?;
        listening(listener.local_addr()?);
        let stop = async move {
            while !stop() {
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        };
        server.serve(listener, stop).await?;
        Ok(())
    })
}

/// A listener with a deep accept queue: the default backlog (128) overflows when a burst of
/// clients arrives while synthesis holds every core, and each dropped connection waits a
/// second for its SYN to be sent again (measured: p90 of 200 concurrent status fetches 1.0 s
/// instead of 22 ms).
fn listen(addr: SocketAddr) -> std::io::Result<tokio::net::TcpListener> {
    let socket = if addr.is_ipv4() {
        tokio::net::TcpSocket::new_v4()?
    } else {
        tokio::net::TcpSocket::new_v6()?
    };
    socket.set_reuseaddr(true)?;
    socket.bind(addr)?;
    socket.listen(1024)
}
