//! `/metrics` over HTTP with hyper: `GET /metrics` answers the text exposition format,
//! anything else 404. A shared lab network may hold connections open without sending a
//! request, so the endpoint bounds what a client can take: at most
//! [`ScrapeLimits::max_connections`] connections at once (one more is closed at once, never
//! queued), a deadline for a request's headers (and a TLS handshake) and a lifetime for every
//! connection. With a [`ScrapeGuard`] it serves HTTPS and asks for a login.

use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use http_body_util::Full;
use hyper::body::{Bytes, Incoming};
use hyper::{Method, Request, Response, StatusCode, header};
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tokio::task::JoinHandle;

use super::security::ScrapeGuard;
use crate::Metrics;

/// Errors of the metrics endpoint.
#[derive(Debug, thiserror::Error)]
pub enum MetricsError {
    /// The address could not be bound.
    #[error(
        "cannot serve metrics on {addr}: {source}; pick a free port (for example --metrics 0.0.0.0:9100)"
    )]
    Bind {
        /// The address asked for.
        addr: String,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// What one client may take from the endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScrapeLimits {
    /// Connections served at once; one more is accepted and closed at once (counted in
    /// `garla_scrape_connections_refused_total`), so idle clients never hold file
    /// descriptors beyond this.
    pub max_connections: usize,
    /// Time a client has to send a request's headers, on a new or a kept-alive connection.
    pub header_read_timeout: Duration,
    /// Longest a connection stays open, whatever it does (a client that stops reading the
    /// response is cut here).
    pub connection_lifetime: Duration,
}

impl Default for ScrapeLimits {
    /// 64 connections (a Prometheus server uses one per target), 5 s for the headers, 60 s
    /// per connection (4 scrapes at Prometheus's default 15 s interval).
    fn default() -> Self {
        ScrapeLimits {
            max_connections: 64,
            header_read_timeout: Duration::from_secs(5),
            connection_lifetime: Duration::from_secs(60),
        }
    }
}

/// A running metrics endpoint; dropping it stops the server.
#[derive(Debug)]
pub struct MetricsServer {
    addr: SocketAddr,
    task: JoinHandle<()>,
}

impl MetricsServer {
    /// The address the server listens on (with the real port when port 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for MetricsServer {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// Serves `metrics` at `http://<addr>/metrics` with the default [`ScrapeLimits`], plain
/// HTTP and no login, until the returned server is dropped. Must be called inside a tokio
/// runtime.
pub async fn serve_metrics(addr: &str, metrics: Metrics) -> Result<MetricsServer, MetricsError> {
    serve_metrics_with(addr, metrics, ScrapeLimits::default(), ScrapeGuard::open()).await
}

/// [`serve_metrics`] with explicit limits and the HTTPS and login checks of `guard` (built
/// by [`crate::ScrapeSecurity::load`]).
pub async fn serve_metrics_with(
    addr: &str,
    metrics: Metrics,
    limits: ScrapeLimits,
    guard: ScrapeGuard,
) -> Result<MetricsServer, MetricsError> {
    let bind_error = |source| MetricsError::Bind {
        addr: addr.to_string(),
        source,
    };
    let listener = TcpListener::bind(addr).await.map_err(bind_error)?;
    let local = listener.local_addr().map_err(bind_error)?;
    tracing::info!(%local, ?limits, ?guard, "serving Prometheus metrics at /metrics");
    let task = tokio::spawn(accept_loop(listener, metrics, limits, guard));
    Ok(MetricsServer { addr: local, task })
}

async fn accept_loop(
    listener: TcpListener,
    metrics: Metrics,
    limits: ScrapeLimits,
    guard: ScrapeGuard,
) {
    let slots = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout)
        .max_buf_size(16 * 1024);
    loop {
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            Err(e) => {
                // EMFILE and kin: back off instead of spinning on a failing accept.
                tracing::warn!(error = %e, "metrics endpoint could not accept a connection");
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        let Ok(slot) = slots.clone().try_acquire_owned() else {
            metrics.scrape_connections_refused.inc();
            drop(stream);
            continue;
        };
        let (metrics, builder, guard) = (metrics.clone(), builder.clone(), guard.clone());
        tokio::spawn(async move {
            // A connection past its lifetime is dropped here (that closes it), handshake
            // included.
            let served = tokio::time::timeout(
                limits.connection_lifetime,
                serve_connection(stream, builder, metrics, guard, limits),
            );
            let _ = served.await;
            drop(slot);
        });
    }
}

/// Serves one accepted connection: the TLS handshake first when the guard asks for HTTPS
/// (within the header deadline), then HTTP/1.1 requests until the client closes.
async fn serve_connection(
    stream: TcpStream,
    builder: hyper::server::conn::http1::Builder,
    metrics: Metrics,
    guard: ScrapeGuard,
    limits: ScrapeLimits,
) {
    let service = hyper::service::service_fn(|request| {
        let (metrics, auth) = (metrics.clone(), guard.auth.clone());
        async move {
            let header = request
                .headers()
                .get(header::AUTHORIZATION)
                .and_then(|v| v.to_str().ok());
            let allowed = match &auth {
                None => true,
                Some(auth) => auth.allows(header).await,
            };
            if !allowed {
                metrics.scrape_unauthorized.inc();
                return Ok::<_, Infallible>(unauthorized());
            }
            Ok::<_, Infallible>(answer(&request, &metrics))
        }
    });
    let result = match &guard.tls {
        None => {
            builder
                .serve_connection(TokioIo::new(stream), service)
                .await
        }
        Some(acceptor) => {
            let handshake =
                tokio::time::timeout(limits.header_read_timeout, acceptor.accept(stream));
            match handshake.await {
                Ok(Ok(tls)) => builder.serve_connection(TokioIo::new(tls), service).await,
                failed => {
                    metrics.scrape_tls_failures.inc();
                    if let Ok(Err(e)) = failed {
                        tracing::debug!(error = %e, "metrics TLS handshake failed");
                    }
                    return;
                }
            }
        }
    };
    if let Err(e) = result {
        tracing::debug!(error = %e, "metrics connection failed");
    }
}

/// The answer to a request without a valid login.
fn unauthorized() -> Response<Full<Bytes>> {
    Response::builder()
        .status(StatusCode::UNAUTHORIZED)
        .header(
            header::WWW_AUTHENTICATE,
            "Basic realm=\"garla metrics\", charset=\"UTF-8\"",
        )
        .header(header::CONTENT_TYPE, "text/plain; charset=utf-8")
        .body(Full::new(Bytes::from_static(
            b"garla's /metrics asks for a login ([scrape] basic_auth_users)\n",
        )))
        .expect("static headers are valid")
}

/// The response to one request.
fn answer(request: &Request<Incoming>, metrics: &Metrics) -> Response<Full<Bytes>> {
    let (status, content_type, body) =
        if request.method() == Method::GET && request.uri().path() == "/metrics" {
            (
                StatusCode::OK,
                "text/plain; version=0.0.4; charset=utf-8",
                metrics.render(),
            )
        } else {
            (
                StatusCode::NOT_FOUND,
                "text/plain; charset=utf-8",
                "garla serves only GET /metrics\n".to_string(),
            )
        };
    Response::builder()
        .status(status)
        .header(header::CONTENT_TYPE, content_type)
        .body(Full::new(Bytes::from(body)))
        .expect("static headers are valid")
}
