//! The job manager: a bounded queue in front of a fixed pool of worker threads, each job's
//! event log and status, cancellation (by request, time limit, abandoned watchers, shutdown)
//! and the expiry of finished jobs.
//!
//! Locks are taken in one order, the table before a job's state, and never held across a
//! call into the facade.

use std::collections::{HashMap, VecDeque};
use std::hash::{BuildHasher, Hasher};
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use linksmith_app::retrievers::Retrievers;
use linksmith_app::{Design, Progress};
use linksmith_atlas::Atlas;
use serde_json::json;
use tokio::sync::watch;

use crate::Config;
use crate::files::Files;
use crate::request::JobRequest;

/// Events kept per job; beyond, `advance` events are dropped (counts then lag, stages,
/// figures, pictures and the final status still arrive).
const MAX_EVENTS: usize = 50_000;

/// A poisoned lock only means a panic elsewhere (caught and reported); the data is intact.
pub(crate) fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(|e| e.into_inner())
}

/// Where a job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Status {
    Queued,
    Running,
    Done,
    Failed,
    Cancelled,
}

impl Status {
    pub(crate) fn as_str(self) -> &'static str {
        match self {
            Status::Queued => "queued",
            Status::Running => "running",
            Status::Done => "done",
            Status::Failed => "failed",
            Status::Cancelled => "cancelled",
        }
    }

    pub(crate) fn is_terminal(self) -> bool {
        matches!(self, Status::Done | Status::Failed | Status::Cancelled)
    }
}

/// A finished design and what is made from it.
pub(crate) struct Outcome {
    pub design: Design,
    pub request: JobRequest,
    /// `design.to_json()`, serialised once.
    pub json: String,
    pub files: Files,
}

pub(crate) struct JobState {
    pub status: Status,
    /// Serialised progress and status events, in order; a watcher's position is an index.
    pub events: Vec<Arc<str>>,
    pub error: Option<String>,
    cancel_reason: Option<String>,
    started: Option<Instant>,
    finished: Option<Instant>,
    pub outcome: Option<Arc<Outcome>>,
    watchers: usize,
    had_watchers: bool,
    last_watcher_left: Option<Instant>,
    last_poll: Option<Instant>,
}

/// One submitted job.
pub(crate) struct Job {
    pub id: String,
    pub name: String,
    preset: String,
    request: Mutex<Option<JobRequest>>,
    pub cancel: AtomicBool,
    pub state: Mutex<JobState>,
    /// Bumped after every change of `state`, so that event streams wake up.
    changed: watch::Sender<u64>,
    created: Instant,
}

impl Job {
    fn new(id: String, request: JobRequest) -> Job {
        let name = request.target.name.clone();
        let job = Job {
            id,
            name,
            preset: request.preset.clone(),
            request: Mutex::new(Some(request)),
            cancel: AtomicBool::new(false),
            state: Mutex::new(JobState {
                status: Status::Queued,
                events: Vec::new(),
                error: None,
                cancel_reason: None,
                started: None,
                finished: None,
                outcome: None,
                watchers: 0,
                had_watchers: false,
                last_watcher_left: None,
                last_poll: None,
            }),
            changed: watch::Sender::new(0),
            created: Instant::now(),
        };
        job.push_status(&mut lock(&job.state), Status::Queued);
        job
    }

    fn notify(&self) {
        self.changed.send_modify(|version| *version += 1);
    }

    /// A receiver that wakes after every change.
    pub(crate) fn subscribe(&self) -> watch::Receiver<u64> {
        self.changed.subscribe()
    }

    /// Seconds since the job was submitted, to the millisecond: every event carries it
    /// (`"t"`), so a watcher who joins late can still plot figures against time.
    fn seconds(&self) -> f64 {
        (self.created.elapsed().as_secs_f64() * 1000.0).round() / 1000.0
    }

    fn push_status(&self, state: &mut JobState, status: Status) {
        state.status = status;
        let mut event = json!({"type": "status", "status": status.as_str(), "t": self.seconds()});
        if let Some(error) = &state.error {
            event["error"] = json!(error);
        }
        state.events.push(event.to_string().into());
    }

    fn push_progress(&self, event: &Progress) {
        let Ok(mut value) = serde_json::to_value(event) else {
            return;
        };
        {
            let mut state = lock(&self.state);
            if state.events.len() >= MAX_EVENTS && matches!(event, Progress::Advance(_)) {
                return;
            }
            // Stamped under the lock: the pipeline reports from several threads at once, and
            // a stamp taken before waiting for the lock could land after a later one.
            value["t"] = json!(self.seconds());
            state.events.push(value.to_string().into());
        }
        self.notify();
    }

    fn finish(&self, status: Status, error: Option<String>, outcome: Option<Arc<Outcome>>) {
        {
            let mut state = lock(&self.state);
            if state.status.is_terminal() {
                return;
            }
            state.error = error;
            state.outcome = outcome;
            state.finished = Some(Instant::now());
            self.push_status(&mut state, status);
        }
        self.notify();
    }

    /// An event stream started watching.
    pub(crate) fn watch(self: &Arc<Self>) -> Watcher {
        let mut state = lock(&self.state);
        state.watchers += 1;
        state.had_watchers = true;
        Watcher { job: self.clone() }
    }

    /// Someone asked for the status (a page polling instead of, or beside, watching).
    pub(crate) fn polled(&self) {
        lock(&self.state).last_poll = Some(Instant::now());
    }

    /// Whether everyone who watched has gone and nobody polled for `grace`.
    fn abandoned(state: &JobState, now: Instant, grace: Duration) -> bool {
        let gone_for = |t: Option<Instant>| t.is_none_or(|t| now.duration_since(t) >= grace);
        state.had_watchers
            && state.watchers == 0
            && gone_for(state.last_watcher_left)
            && gone_for(state.last_poll)
    }

    /// The status object of `GET /api/jobs/{id}` (with the result when done), serialised.
    pub(crate) fn status_json(&self, queue_position: Option<usize>) -> String {
        let state = lock(&self.state);
        let mut value = json!({
            "id": self.id,
            "name": self.name,
            "preset": self.preset,
            "status": state.status.as_str(),
            "events": state.events.len(),
            "age_s": self.created.elapsed().as_secs_f64(),
        });
        if let (Some(position), Status::Queued) = (queue_position, state.status) {
            value["queue_position"] = json!(position);
        }
        if let Some(started) = state.started {
            let end = state.finished.unwrap_or_else(Instant::now);
            value["elapsed_s"] = json!(end.duration_since(started).as_secs_f64());
        }
        if let Some(error) = &state.error {
            value["error"] = json!(error);
        }
        if let (Some(reason), Status::Running) = (&state.cancel_reason, state.status) {
            // Asked to stop; the worker ends at its next cancellation check.
            value["cancelling"] = json!(reason);
        }
        match &state.outcome {
            Some(outcome) => {
                value["files"] = json!(outcome.files.names());
                // The result is kept serialised: splice it in rather than parse it again.
                let head = value.to_string();
                format!("{},\"result\":{}}}", &head[..head.len() - 1], outcome.json)
            }
            None => value.to_string(),
        }
    }
}

/// One event stream watching a job; dropping it (the client went away) is noted.
pub(crate) struct Watcher {
    job: Arc<Job>,
}

impl Drop for Watcher {
    fn drop(&mut self) {
        let mut state = lock(&self.job.state);
        state.watchers -= 1;
        if state.watchers == 0 {
            state.last_watcher_left = Some(Instant::now());
        }
    }
}

/// Why a submission was refused.
pub(crate) enum Refused {
    /// Every worker is busy and the queue is full: try again after this many seconds.
    QueueFull {
        retry_after_s: u64,
    },
    ShuttingDown,
}

struct Table {
    jobs: HashMap<String, Arc<Job>>,
    waiting: VecDeque<Arc<Job>>,
    running: usize,
    shutting_down: bool,
    /// Mean seconds of recent finished jobs, for Retry-After.
    mean_job_s: f64,
    /// Jobs submitted so far (ids are made from it).
    submitted: u64,
}

/// The job manager.
pub(crate) struct Jobs {
    pub config: Config,
    atlas: Atlas,
    retrievers: Retrievers,
    table: Mutex<Table>,
    wake: Condvar,
    workers: Mutex<Vec<std::thread::JoinHandle<()>>>,
    /// Bytes of generated files held over all jobs.
    pub cache_bytes: Arc<AtomicUsize>,
    ids: std::collections::hash_map::RandomState,
}

impl Jobs {
    pub(crate) fn start(atlas: Atlas, retrievers: Retrievers, config: Config) -> Arc<Jobs> {
        let jobs = Arc::new(Jobs {
            config,
            atlas,
            retrievers,
            table: Mutex::new(Table {
                jobs: HashMap::new(),
                waiting: VecDeque::new(),
                running: 0,
                shutting_down: false,
                mean_job_s: 30.0,
                submitted: 0,
            }),
            wake: Condvar::new(),
            workers: Mutex::new(Vec::new()),
            cache_bytes: Arc::new(AtomicUsize::new(0)),
            ids: Default::default(),
        });
        let handles = (0..jobs.config.workers)
            .map(|k| {
                let jobs = jobs.clone();
                std::thread::Builder::new()
                    .name(format!("linksmith-job-{k}"))
                    .spawn(move || {
                        while let Some(job) = jobs.next_job() {
                            jobs.run_job(&job);
                        }
                    })
                    .expect("a worker thread starts")
            })
            .collect();
        *lock(&jobs.workers) = handles;
        jobs
    }

    /// Queues a job, or refuses it when every worker is busy and the queue is full.
    pub(crate) fn submit(&self, request: JobRequest) -> Result<Arc<Job>, Refused> {
        let mut table = lock(&self.table);
        if table.shutting_down {
            return Err(Refused::ShuttingDown);
        }
        let idle = self.config.workers.saturating_sub(table.running);
        if table.waiting.len() >= self.config.queue + idle {
            let rounds = (table.waiting.len() + 1).div_ceil(self.config.workers) as f64;
            let retry_after_s = (table.mean_job_s * rounds).ceil().clamp(1.0, 600.0) as u64;
            return Err(Refused::QueueFull { retry_after_s });
        }
        let id = loop {
            // Randomly keyed per server, so ids are not guessable from one another.
            table.submitted += 1;
            let mut hasher = self.ids.build_hasher();
            hasher.write_u64(table.submitted);
            let id = format!("{:016x}", hasher.finish());
            if !table.jobs.contains_key(&id) {
                break id;
            }
        };
        let job = Arc::new(Job::new(id.clone(), request));
        table.jobs.insert(id, job.clone());
        table.waiting.push_back(job.clone());
        self.wake.notify_one();
        Ok(job)
    }

    pub(crate) fn get(&self, id: &str) -> Option<Arc<Job>> {
        lock(&self.table).jobs.get(id).cloned()
    }

    /// Position in the queue (0: next), if waiting.
    pub(crate) fn queue_position(&self, job: &Arc<Job>) -> Option<usize> {
        lock(&self.table)
            .waiting
            .iter()
            .position(|j| Arc::ptr_eq(j, job))
    }

    /// Forgets a finished job (`DELETE` of a job that is over).
    pub(crate) fn remove(&self, id: &str) {
        lock(&self.table).jobs.remove(id);
    }

    /// The counts `GET /api/server` reports.
    pub(crate) fn summary(&self) -> serde_json::Value {
        let table = lock(&self.table);
        json!({
            "workers": self.config.workers,
            "queue": self.config.queue,
            "running": table.running,
            "queued": table.waiting.len(),
            "jobs": table.jobs.len(),
            "atlas_size": self.atlas.len(),
            "job_time_limit_s": self.config.job_time_limit.as_secs_f64(),
        })
    }

    /// Cancels a queued or running job; false when it is already over.
    pub(crate) fn cancel(&self, job: &Arc<Job>, reason: &str) -> bool {
        let was_waiting = {
            let mut table = lock(&self.table);
            match table.waiting.iter().position(|j| Arc::ptr_eq(j, job)) {
                Some(position) => {
                    table.waiting.remove(position);
                    true
                }
                None => false,
            }
        };
        job.cancel.store(true, Ordering::SeqCst);
        if was_waiting {
            job.finish(Status::Cancelled, Some(reason.to_string()), None);
            return true;
        }
        let mut state = lock(&job.state);
        if state.status.is_terminal() {
            return false;
        }
        // Running (or about to start): the worker sees the flag and reports the reason.
        state
            .cancel_reason
            .get_or_insert_with(|| reason.to_string());
        true
    }

    fn next_job(&self) -> Option<Arc<Job>> {
        let mut table = lock(&self.table);
        loop {
            if let Some(job) = table.waiting.pop_front() {
                table.running += 1;
                return Some(job);
            }
            if table.shutting_down {
                return None;
            }
            table = self.wake.wait(table).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn run_job(&self, job: &Arc<Job>) {
        let request = lock(&job.request).take();
        let started = Instant::now();
        let cancelled_reason = || {
            lock(&job.state)
                .cancel_reason
                .clone()
                .unwrap_or_else(|| "cancelled".into())
        };
        match request {
            None => {}
            Some(_) if job.cancel.load(Ordering::SeqCst) => {
                job.finish(Status::Cancelled, Some(cancelled_reason()), None)
            }
            Some(request) => {
                {
                    let mut state = lock(&job.state);
                    state.started = Some(started);
                    job.push_status(&mut state, Status::Running);
                }
                job.notify();
                let progress = |event: Progress| job.push_progress(&event);
                // Refinement stops at 80 % of the job's time limit, so that a long job returns
                // its best verified solutions instead of being cancelled with nothing.
                let mut options = request.options.clone();
                let budget = (0.8 * self.config.job_time_limit.as_secs_f64())
                    .min(linksmith_synth::MAX_TIME_LIMIT_S);
                options.synthesis.time_limit_s = Some(
                    options
                        .synthesis
                        .time_limit_s
                        .map_or(budget, |asked| asked.min(budget)),
                );
                // A panic is a bug, but one bad job must not take the server down with it.
                let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
                    linksmith_app::design(
                        &request.target,
                        &self.atlas,
                        &self.retrievers,
                        &options,
                        &progress,
                        &job.cancel,
                    )
                }));
                match outcome {
                    Ok(Ok(design)) => match linksmith_app::to_json_text(&design.to_json()) {
                        Ok(json) => {
                            let files = Files::new(
                                &design,
                                self.cache_bytes.clone(),
                                self.config.file_cache_bytes,
                            );
                            let outcome = Outcome {
                                design,
                                request,
                                json,
                                files,
                            };
                            job.finish(Status::Done, None, Some(Arc::new(outcome)));
                        }
                        Err(error) => job.finish(
                            Status::Failed,
                            Some(format!("cannot serialise the result: {error}")),
                            None,
                        ),
                    },
                    Ok(Err(_)) if job.cancel.load(Ordering::SeqCst) => {
                        job.finish(Status::Cancelled, Some(cancelled_reason()), None)
                    }
                    Ok(Err(error)) => job.finish(Status::Failed, Some(format!("{error:#}")), None),
                    Err(panic) => {
                        let message = panic
                            .downcast_ref::<String>()
                            .map(String::as_str)
                            .or_else(|| panic.downcast_ref::<&str>().copied())
                            .unwrap_or("no message");
                        job.finish(
                            Status::Failed,
                            Some(format!("internal error (please report it): {message}")),
                            None,
                        )
                    }
                }
            }
        }
        let mut table = lock(&self.table);
        table.running -= 1;
        table.mean_job_s = 0.7 * table.mean_job_s + 0.3 * started.elapsed().as_secs_f64();
    }

    /// Cancels jobs past their time limit or abandoned by their watchers, and forgets old
    /// finished jobs.
    pub(crate) fn sweep(&self, now: Instant) {
        let all: Vec<Arc<Job>> = lock(&self.table).jobs.values().cloned().collect();
        let limit = self.config.job_time_limit;
        let mut finished = Vec::new();
        for job in all {
            let verdict = {
                let state = lock(&job.state);
                if state.status.is_terminal() {
                    finished.push((state.finished.unwrap_or(now), job.id.clone()));
                    None
                } else if state
                    .started
                    .is_some_and(|t| now.duration_since(t) >= limit)
                {
                    Some(format!(
                        "cancelled: the job ran past the time limit of {} s",
                        limit.as_secs_f64()
                    ))
                } else if Job::abandoned(&state, now, self.config.watcher_grace) {
                    Some("cancelled: every watcher of the job disconnected".to_string())
                } else {
                    None
                }
            };
            if let Some(reason) = verdict {
                self.cancel(&job, &reason);
            }
        }
        finished.sort();
        let excess = finished.len().saturating_sub(self.config.max_finished);
        let mut table = lock(&self.table);
        for (k, (at, id)) in finished.iter().enumerate() {
            if k < excess || now.duration_since(*at) >= self.config.keep_finished {
                table.jobs.remove(id);
            }
        }
    }

    /// Refuses new jobs, cancels every queued and running one, and lets the workers end.
    pub(crate) fn shut_down(&self) {
        let all: Vec<Arc<Job>> = {
            let mut table = lock(&self.table);
            table.shutting_down = true;
            table.jobs.values().cloned().collect()
        };
        for job in all {
            self.cancel(&job, "cancelled: the server is shutting down");
        }
        self.wake.notify_all();
    }

    /// Waits for every worker thread to end (after [`Jobs::shut_down`]).
    pub(crate) fn join_workers(&self) {
        let handles = std::mem::take(&mut *lock(&self.workers));
        for handle in handles {
            let _ = handle.join();
        }
    }
}

/// Runs [`Jobs::sweep`] every `config.tick`.
pub(crate) async fn janitor(jobs: Arc<Jobs>) {
    let mut tick = tokio::time::interval(jobs.config.tick);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        jobs.sweep(Instant::now());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_from_many_threads_keep_their_times_in_order() {
        // Regression: the API test saw `t` go 1.638, 1.633 on a busy machine (progress from
        // the pipeline's parallel check, stamped before the lock).
        let body = serde_json::json!({"points": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0],
            [-0.5, 0.5], [0.2, -0.4]]});
        let request =
            crate::request::parse_job(body.to_string().as_bytes(), &crate::Preset::library())
                .unwrap();
        let job = Job::new("j".into(), request);
        std::thread::scope(|scope| {
            for _ in 0..4 {
                scope.spawn(|| {
                    for _ in 0..20_000 {
                        job.push_progress(&Progress::Advance(1));
                    }
                });
            }
        });
        let state = lock(&job.state);
        let times: Vec<f64> = state
            .events
            .iter()
            .map(|e| {
                serde_json::from_str::<serde_json::Value>(e).unwrap()["t"]
                    .as_f64()
                    .unwrap()
            })
            .collect();
        assert!(times.len() > 1000);
        assert!(times.windows(2).all(|w| w[0] <= w[1]));
    }
}
