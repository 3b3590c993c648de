//! The dashboard's HTTP server: axum on the master's runtime. Beyond loopback every
//! route but `/healthz` asks for the run's token, as a bearer header or a `token` query
//! parameter (the page passes its own on to its requests).

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;

use anyhow::{Context, Result};
use axum::Router;
use axum::extract::{Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use tokio::net::TcpListener;
use tokio::task::JoinHandle;

use crate::dashboard::RunView;

/// The page, its script and style, compiled into the binary: it works offline.
const PAGE: &str = include_str!("page.html");

/// How the dashboard is served.
#[derive(Clone, Debug)]
pub struct DashboardOptions {
    /// Where it listens.
    pub listen: SocketAddr,
    /// The token every request but `/healthz` must carry (none: loopback only).
    pub token: Option<String>,
}

#[derive(Clone)]
struct App {
    view: Arc<RunView>,
    token: Option<Arc<str>>,
}

/// A serving dashboard, until [`Dashboard::stop`].
pub struct Dashboard {
    address: SocketAddr,
    stop: tokio::sync::watch::Sender<bool>,
    server: JoinHandle<std::io::Result<()>>,
}

impl Dashboard {
    /// Binds `options.listen` and serves `view` on the current runtime.
    pub async fn start(options: DashboardOptions, view: Arc<RunView>) -> Result<Self> {
        let listener = TcpListener::bind(options.listen)
            .await
            .with_context(|| format!("cannot listen on {} for the dashboard", options.listen))?;
        let address = listener.local_addr()?;
        let app = App {
            view,
            token: options.token.map(Arc::from),
        };
        let router = Router::new()
            .route("/", get(page))
            .route("/api/state", get(state))
            .route("/api/champion.svg", get(champion))
            .route("/metrics", get(metrics))
            .route("/healthz", get(|| async { "ok\n" }))
            .with_state(app);
        let (stop, mut stopped) = tokio::sync::watch::channel(false);
        let server = tokio::spawn(async move {
            axum::serve(listener, router)
                .with_graceful_shutdown(async move {
                    let _ = stopped.wait_for(|stop| *stop).await;
                })
                .await
        });
        Ok(Dashboard {
            address,
            stop,
            server,
        })
    }

    /// The address it listens on.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The page's URL.
    pub fn url(&self) -> String {
        format!("http://{}/", self.address)
    }

    /// Stops serving, after the requests in progress.
    pub async fn stop(self) -> Result<()> {
        let _ = self.stop.send(true);
        self.server
            .await
            .context("the dashboard's server task")?
            .context("the dashboard's server")
    }
}

type Params = Query<HashMap<String, String>>;

/// Whether the request carries the token, if one is required.
fn authorised(app: &App, headers: &HeaderMap, params: &HashMap<String, String>) -> bool {
    let Some(expected) = &app.token else {
        return true;
    };
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .or(params.get("token").map(String::as_str));
    given.is_some_and(|given| {
        eant_proto::auth::constant_time_eq(given.as_bytes(), expected.as_bytes())
    })
}

fn refused() -> Response {
    (
        StatusCode::UNAUTHORIZED,
        "this dashboard needs the run's token: open it with ?token=TOKEN\n",
    )
        .into_response()
}

async fn page(State(app): State<App>, headers: HeaderMap, Query(params): Params) -> Response {
    if !authorised(&app, &headers, &params) {
        return refused();
    }
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], PAGE).into_response()
}

async fn state(State(app): State<App>, headers: HeaderMap, Query(params): Params) -> Response {
    if !authorised(&app, &headers, &params) {
        return refused();
    }
    let body = app.view.state_body().as_str().to_owned();
    (
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body,
    )
        .into_response()
}

async fn champion(State(app): State<App>, headers: HeaderMap, Query(params): Params) -> Response {
    if !authorised(&app, &headers, &params) {
        return refused();
    }
    match app.view.champion_svg() {
        Some(svg) => (
            [
                (header::CONTENT_TYPE, "image/svg+xml"),
                (header::CACHE_CONTROL, "no-store"),
            ],
            svg,
        )
            .into_response(),
        None => (StatusCode::NOT_FOUND, "no generation has finished yet\n").into_response(),
    }
}

async fn metrics(State(app): State<App>, headers: HeaderMap, Query(params): Params) -> Response {
    if !authorised(&app, &headers, &params) {
        return refused();
    }
    (
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        app.view.metrics_text(),
    )
        .into_response()
}
