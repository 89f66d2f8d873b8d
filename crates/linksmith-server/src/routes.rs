//! The HTTP surface: the page, the JSON API, the event stream and the files. Handlers only
//! translate between HTTP and the job manager; errors are `{"error": ..., "field": ...}`.

use std::convert::Infallible;
use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, Path, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use futures_util::Stream;
use serde_json::json;

use crate::files::FileError;
use crate::jobs::{Job, Jobs, Refused, Watcher, lock};
use crate::request::{Invalid, parse_job, parse_upload};

/// The page: one file, inline CSS and script, nothing fetched from elsewhere.
const PAGE: &str = include_str!("page.html");

#[derive(Clone)]
struct App {
    jobs: Arc<Jobs>,
    /// Serialised once: they never change.
    presets: Arc<str>,
    examples: Arc<str>,
}

pub(crate) fn router(jobs: Arc<Jobs>) -> Router {
    let presets = json!({
        "default": jobs.config.presets[0].name,
        "presets": jobs.config.presets.iter().map(|p| json!({
            "name": p.name, "help": p.help, "options": p.options,
        })).collect::<Vec<_>>(),
        "limits": {
            "min_points": crate::MIN_POINTS,
            "max_points": crate::MAX_POINTS,
            "max_solutions": crate::MAX_SOLUTIONS,
            "max_body_bytes": jobs.config.max_body_bytes,
        },
    });
    let examples = serde_json::to_string(&crate::examples::examples()).unwrap_or_default();
    let limit = jobs.config.max_body_bytes;
    let app = App {
        jobs,
        presets: presets.to_string().into(),
        examples: examples.into(),
    };
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/api/server", get(server))
        .route(
            "/api/presets",
            get(|State(app): State<App>| async move { json_text(&app.presets) }),
        )
        .route(
            "/api/examples",
            get(|State(app): State<App>| async move { json_text(&app.examples) }),
        )
        .route("/api/parse", post(parse))
        .route("/api/jobs", post(submit))
        .route("/api/jobs/{id}", get(status).delete(cancel))
        .route("/api/jobs/{id}/events", get(events))
        .route("/api/jobs/{id}/files/{*name}", get(file))
        .fallback(|| async { ApiError::new(StatusCode::NOT_FOUND, "no such page or API route") })
        .layer(DefaultBodyLimit::max(limit))
        .with_state(app)
}

/// An error answer.
struct ApiError {
    status: StatusCode,
    message: String,
    field: Option<String>,
    retry_after_s: Option<u64>,
}

impl ApiError {
    fn new(status: StatusCode, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            message: message.into(),
            field: None,
            retry_after_s: None,
        }
    }

    fn no_job(id: &str) -> ApiError {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no job {id:?} (finished jobs are forgotten after a while)"),
        )
    }
}

impl From<Invalid> for ApiError {
    fn from(invalid: Invalid) -> ApiError {
        ApiError {
            status: StatusCode::from_u16(invalid.status).unwrap_or(StatusCode::BAD_REQUEST),
            message: invalid.message,
            field: invalid.field,
            retry_after_s: None,
        }
    }
}

impl From<BytesRejection> for ApiError {
    fn from(rejection: BytesRejection) -> ApiError {
        ApiError::new(rejection.status(), rejection.body_text())
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut body = json!({"error": self.message});
        if let Some(field) = self.field {
            body["field"] = json!(field);
        }
        let mut response = (self.status, axum::Json(body)).into_response();
        if let Some(seconds) = self.retry_after_s {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(seconds));
        }
        response
    }
}

fn json_text(text: &str) -> Response {
    (
        [(header::CONTENT_TYPE, "application/json")],
        text.to_string(),
    )
        .into_response()
}

fn job(app: &App, id: &str) -> Result<Arc<Job>, ApiError> {
    app.jobs.get(id).ok_or_else(|| ApiError::no_job(id))
}

async fn server(State(app): State<App>) -> Response {
    axum::Json(app.jobs.summary()).into_response()
}

async fn parse(body: Result<Bytes, BytesRejection>) -> Result<Response, ApiError> {
    let parsed = parse_upload(&body?)?;
    Ok(axum::Json(parsed).into_response())
}

async fn submit(
    State(app): State<App>,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let body = body?;
    // Preparing the target resamples and smooths it: quick, but not for the async threads.
    let presets = app.jobs.config.presets.clone();
    let request = tokio::task::spawn_blocking(move || parse_job(&body, &presets))
        .await
        .map_err(|_| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "the request panicked"))??;
    let job = app.jobs.submit(request).map_err(|refused| match refused {
        Refused::QueueFull { retry_after_s } => ApiError {
            status: StatusCode::TOO_MANY_REQUESTS,
            message: format!(
                "every worker is busy and the queue is full ({} waiting): try again later",
                app.jobs.config.queue
            ),
            field: None,
            retry_after_s: Some(retry_after_s),
        },
        Refused::ShuttingDown => ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "the server is shutting down",
        ),
    })?;
    let location = format!("/api/jobs/{}", job.id);
    let body = json!({
        "id": job.id,
        "status": "queued",
        "status_url": location,
        "events_url": format!("{location}/events"),
    });
    let mut response = (StatusCode::CREATED, axum::Json(body)).into_response();
    if let Ok(value) = HeaderValue::from_str(&location) {
        response.headers_mut().insert(header::LOCATION, value);
    }
    Ok(response)
}

async fn status(State(app): State<App>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let job = job(&app, &id)?;
    job.polled();
    let position = app.jobs.queue_position(&job);
    Ok(json_text(&job.status_json(position)))
}

async fn cancel(State(app): State<App>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let job = job(&app, &id)?;
    if app.jobs.cancel(&job, "cancelled by request") {
        let position = app.jobs.queue_position(&job);
        let mut response = json_text(&job.status_json(position));
        *response.status_mut() = StatusCode::ACCEPTED;
        return Ok(response);
    }
    // Already over: forget it and its files.
    app.jobs.remove(&id);
    let status = lock(&job.state).status.as_str();
    Ok(axum::Json(json!({"id": id, "status": status, "deleted": true})).into_response())
}

/// One event stream's position in its job's log.
struct Cursor {
    job: Arc<Job>,
    changed: tokio::sync::watch::Receiver<u64>,
    next: usize,
    ended: bool,
    _watcher: Watcher,
}

async fn events(
    State(app): State<App>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, ApiError> {
    let job = job(&app, &id)?;
    // A reconnecting EventSource says what it saw last; replay from there, not the start.
    let next = headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<usize>().ok())
        .map_or(0, |seen| seen + 1);
    let cursor = Cursor {
        changed: job.subscribe(),
        _watcher: job.watch(),
        job,
        next,
        ended: false,
    };
    let stream = futures_util::stream::unfold(cursor, |mut cursor| async move {
        if cursor.ended {
            return None;
        }
        loop {
            cursor.changed.borrow_and_update();
            let step = {
                let state = lock(&cursor.job.state);
                if cursor.next < state.events.len() {
                    let last = cursor.next + 1 == state.events.len() && state.status.is_terminal();
                    Some((state.events[cursor.next].clone(), last))
                } else if state.status.is_terminal() {
                    return None;
                } else {
                    None
                }
            };
            match step {
                Some((text, last)) => {
                    let event = Event::default().id(cursor.next.to_string()).data(&*text);
                    cursor.next += 1;
                    cursor.ended = last;
                    return Some((Ok(event), cursor));
                }
                None => {
                    if cursor.changed.changed().await.is_err() {
                        return None;
                    }
                }
            }
        }
    });
    Ok(Sse::new(stream).keep_alive(KeepAlive::new().interval(app.jobs.config.keep_alive)))
}

async fn file(
    State(app): State<App>,
    Path((id, name)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let job = job(&app, &id)?;
    let (status, outcome) = {
        let state = lock(&job.state);
        (state.status, state.outcome.clone())
    };
    let Some(outcome) = outcome else {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            format!(
                "job {id} is {}: files exist once it is done",
                status.as_str()
            ),
        ));
    };
    let wanted = name.clone();
    // Animations, builds and reports take a moment: off the async threads.
    let made = tokio::task::spawn_blocking(move || outcome.files.get(&outcome, &wanted))
        .await
        .map_err(|_| {
            ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                "making the file panicked",
            )
        })?;
    match made {
        Ok(file) => Ok((
            [
                (header::CONTENT_TYPE, file.content_type),
                (header::CACHE_CONTROL, "private, max-age=3600"),
            ],
            file.bytes,
        )
            .into_response()),
        Err(FileError::NotFound) => Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("job {id} has no file {name:?}"),
        )),
        Err(FileError::Failed(message)) => {
            Err(ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, message))
        }
    }
}
