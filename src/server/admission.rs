//! Admission: what a request must get through before it may compute, so a few slow or costly
//! clients cannot shut everyone else out.
//!
//! 1. [`read_body`] (middleware, outside the in-flight limit): the whole body is read, bounded in
//!    size ([`ServerConfig::body_limit`], 413) and time ([`ServerConfig::body_read_timeout`],
//!    408), before the request takes an in-flight slot. A client trickling its body holds a
//!    connection, never a slot. A `Content-Encoding` other than `identity` is refused (415).
//! 2. The handler estimates the request's work ([`crate::api::cost`]) and refuses it over
//!    [`ServerConfig::max_request_work`] (422 `scenario_too_large`, naming the budget).
//! 3. [`run_job`] runs the work inline on the async worker when it is tinier than a hop to
//!    another thread (hover, Lloyd and the DDPG policies at N = 20:
//!    [`crate::api::cost::INLINE_WORK`]), else in one
//!    of two lanes, each with its own threads (the costly lane's at a lower scheduling
//!    priority): **cheap**
//!    (hover and Lloyd within [`crate::api::cost::CHEAP_WORK`], evaluations, small field
//!    grids) and **costly** (everything else: convex, DDPG over the inline size, inline
//!    scenarios, unknown planners).
//!    The costly lane queues at most [`ServerConfig::costly_in_flight`] requests and sheds the
//!    rest at once (503 `overloaded`), so a saturated solver never fills the in-flight limit.
//! 4. Every job runs under a [`CancelFlag`] (a child of the service's shutdown flag) that is set
//!    when the request's deadline passes or its client is gone, and that the planning loops poll
//!    ([`crate::model::cancel`]): a timed-out request frees its thread in bounded time. A job
//!    on a lane also watches its client's socket ([`with_client_socket`]): a connection closed
//!    (FIN) or reset (RST) while the job computes cancels it, as nginx treats a client that
//!    closes before its answer (hyper itself notices nothing while the answer is pending, since
//!    the service keeps serving half-closed clients whose answers are quick).
//!
//! [`ServerConfig::body_limit`]: super::ServerConfig::body_limit
//! [`ServerConfig::body_read_timeout`]: super::ServerConfig::body_read_timeout
//! [`ServerConfig::max_request_work`]: super::ServerConfig::max_request_work
//! [`ServerConfig::costly_in_flight`]: super::ServerConfig::costly_in_flight

use super::error::ApiError;
use super::state::AppState;
use crate::model::cancel::{self, CancelFlag};
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use http_body_util::BodyExt;
use std::sync::Arc;

pub use crate::api::cost::Lane;

tokio::task_local! {
    /// The socket of the connection the current request came on (see [`with_client_socket`]).
    static CLIENT_SOCKET: std::os::fd::RawFd;
}

/// Serve one request's future with its connection's socket known to [`run_job`], which watches
/// it for the client going away. The connection's task owns the socket for as long as any of its
/// request futures lives, so the descriptor stays valid while the watch runs.
pub async fn with_client_socket<F: std::future::Future>(fd: std::os::fd::RawFd, f: F) -> F::Output {
    CLIENT_SOCKET.scope(fd, f).await
}

/// How often a job on a lane checks whether its client is still there.
const CLIENT_POLL: std::time::Duration = std::time::Duration::from_millis(20);

/// Resolves once the current request's client has closed its connection (a read of the socket
/// would end: FIN) or reset it (RST, or any error other than "no data yet"); never for a request
/// served without a socket (the router called directly, as the tests do). The check peeks, so
/// bytes a client has already sent (a pipelined request) stay for hyper to read.
async fn client_gone() {
    let Ok(fd) = CLIENT_SOCKET.try_with(|fd| *fd) else {
        return std::future::pending().await;
    };
    loop {
        tokio::time::sleep(CLIENT_POLL).await;
        let mut byte = 0u8;
        // SAFETY: `fd` is the open socket of this request's connection (see
        // `with_client_socket`); a one-byte MSG_PEEK | MSG_DONTWAIT receive into a local neither
        // blocks nor consumes anything.
        let n = unsafe {
            libc::recv(
                fd,
                (&mut byte as *mut u8).cast(),
                1,
                libc::MSG_PEEK | libc::MSG_DONTWAIT,
            )
        };
        if n == 0 {
            return;
        }
        if n < 0 {
            let e = std::io::Error::last_os_error().raw_os_error();
            if !matches!(e, Some(libc::EAGAIN) | Some(libc::EINTR)) {
                return;
            }
        }
    }
}

/// `job` to its end, cancelling it through `flag` when the client goes away first (it still
/// runs until it next polls the flag, so its thread and slots are given back only when it has
/// stopped). The second value says whether the client went away.
async fn unless_client_leaves<T>(
    flag: &CancelFlag,
    job: impl std::future::Future<Output = T>,
) -> (T, bool) {
    tokio::pin!(job);
    let gone = client_gone();
    tokio::pin!(gone);
    tokio::select! {
        r = &mut job => (r, false),
        _ = &mut gone => {
            flag.cancel();
            (job.await, true)
        }
    }
}

/// Sets its flag when dropped: a request future dropped by the timeout (or by a client that went
/// away) cancels its job.
struct CancelOnDrop(CancelFlag);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

/// Run `f` in `lane` (on this task for [`Lane::Inline`], else on a thread of the lane), under a
/// cancel flag that is set when the request is
/// dropped (its deadline passed) or the service shuts down. A panic inside is resumed on this
/// task so the panic layer answers a JSON 500.
pub async fn run_job<T: Send + 'static>(
    st: &AppState,
    lane: Lane,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, ApiError> {
    let queued = match lane {
        Lane::Inline | Lane::Cheap => None,
        Lane::Costly => Some(
            Arc::clone(&st.costly_waiting)
                .try_acquire_owned()
                .map_err(|_| ApiError::overloaded_lane())?,
        ),
    };
    let flag = st.shutdown.child();
    let _cancel_on_drop = CancelOnDrop(flag.clone());
    let job_flag = flag.clone();
    let joined = match lane {
        Lane::Inline => {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| cancel::scope(&job_flag, f)))
        }
        Lane::Cheap => {
            let permit = Arc::clone(&st.cheap_planning)
                .acquire_owned()
                .await
                .map_err(|_| ApiError::internal("the planning pool is closed"))?;
            let job = tokio::task::spawn_blocking(move || {
                let _held = permit;
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    cancel::scope(&job_flag, f)
                }))
            });
            let (joined, left) = unless_client_leaves(&flag, job).await;
            if left {
                return Err(ApiError::client_closed());
            }
            joined.map_err(|_| ApiError::internal("a planning task was lost"))?
        }
        Lane::Costly => {
            let (tx, rx) = tokio::sync::oneshot::channel();
            st.costly_pool.submit(Box::new(move || {
                // The queue place is held until the job really ends, cancelled or not, and given
                // back before the answer is: a client that sends its next request as soon as it
                // has the answer must find the place free.
                let held = queued;
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    cancel::scope(&job_flag, f)
                }));
                drop(held);
                let _ = tx.send(r);
            }))?;
            let (joined, left) = unless_client_leaves(&flag, rx).await;
            if left {
                return Err(ApiError::client_closed());
            }
            joined.map_err(|_| ApiError::internal("a planning task was lost"))?
        }
    };
    match joined {
        Ok(_) if flag.is_cancelled() => Err(ApiError::shutting_down()),
        Ok(v) => Ok(v),
        Err(panic) => std::panic::resume_unwind(panic),
    }
}

type Job = Box<dyn FnOnce() + Send>;

/// The costly lane's threads: `threads` of them, started at a lower scheduling priority
/// (nice +10 on Linux), so on a busy machine the cheap lane and the async workers run first.
/// They end when the pool is dropped.
pub struct CostlyPool {
    tx: std::sync::Mutex<std::sync::mpsc::Sender<Job>>,
}

impl std::fmt::Debug for CostlyPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CostlyPool")
    }
}

impl CostlyPool {
    /// Start `threads` (at least 1) worker threads.
    pub fn new(threads: usize) -> Self {
        let (tx, rx) = std::sync::mpsc::channel::<Job>();
        let rx = Arc::new(std::sync::Mutex::new(rx));
        for i in 0..threads.max(1) {
            let rx = Arc::clone(&rx);
            let spawned = std::thread::Builder::new()
                .name(format!("skycover-costly-{i}"))
                .spawn(move || {
                    lower_priority();
                    loop {
                        let job = rx.lock().unwrap_or_else(|p| p.into_inner()).recv();
                        match job {
                            Ok(job) => job(),
                            Err(_) => break,
                        }
                    }
                });
            if spawned.is_err() {
                break;
            }
        }
        CostlyPool {
            tx: std::sync::Mutex::new(tx),
        }
    }

    fn submit(&self, job: Job) -> Result<(), ApiError> {
        self.tx
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .send(job)
            .map_err(|_| ApiError::internal("the costly planning pool is closed"))
    }
}

/// Nice +10 for the calling thread (Linux threads have their own nice value); best effort.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: plain system calls on the calling thread's own id.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        let _ = libc::setpriority(libc::PRIO_PROCESS, tid, 10);
    }
}

/// Middleware: read the whole request body, bounded in size and time, before the request goes
/// on to the in-flight limit and its handler; refuse encoded bodies.
pub async fn read_body(State(st): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    if matches!(*req.method(), Method::GET | Method::HEAD) {
        return next.run(req).await;
    }
    if let Some(enc) = req.headers().get(header::CONTENT_ENCODING) {
        let enc = enc.to_str().unwrap_or("?").trim().to_ascii_lowercase();
        if enc != "identity" {
            return ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_content_encoding",
                format!(
                    "Content-Encoding {} is not accepted: send the body unencoded (identity)",
                    super::error::quote(&enc)
                ),
            )
            .into_response();
        }
    }
    let limit = st.config.body_limit;
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return with_close(ApiError::body_too_large(limit).into_response());
    }
    let (parts, body) = req.into_parts();
    let read = tokio::time::timeout(
        st.config.body_read_timeout,
        http_body_util::Limited::new(body, limit).collect(),
    )
    .await;
    let bytes = match read {
        Ok(Ok(collected)) => collected.to_bytes(),
        Ok(Err(e)) => {
            let resp = if e
                .downcast_ref::<http_body_util::LengthLimitError>()
                .is_some()
            {
                ApiError::body_too_large(limit)
            } else {
                ApiError::new(
                    StatusCode::BAD_REQUEST,
                    "unreadable_body",
                    "the request body could not be read (broken framing or a closed connection)",
                )
            };
            return with_close(resp.into_response());
        }
        Err(_) => {
            return with_close(
                ApiError::new(
                    StatusCode::REQUEST_TIMEOUT,
                    "body_timeout",
                    format!(
                        "the request body did not arrive within {} s; send it at once",
                        st.config.body_read_timeout.as_secs_f64()
                    ),
                )
                .into_response(),
            )
        }
    };
    next.run(Request::from_parts(parts, Body::from(bytes)))
        .await
}

/// The connection is closed after this response (the rest of a refused body is never read).
fn with_close(mut resp: Response) -> Response {
    resp.headers_mut()
        .insert(header::CONNECTION, HeaderValue::from_static("close"));
    resp
}
