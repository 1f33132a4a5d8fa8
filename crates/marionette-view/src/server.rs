//! The HTTP server: the embedded page, the asset's description and geometry, its images,
//! the files policy, and one WebSocket per page holding that page's [`Session`].

use crate::asset::ViewAsset;
use crate::files::percent_decode;
use crate::session::{Reply, Session, MAX_MESSAGE_BYTES};
use crate::web;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::sync::Arc;

/// The router over one opened asset.
pub fn router(asset: Arc<ViewAsset>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { page(web::INDEX_HTML, "text/html; charset=utf-8") }),
        )
        .route(
            "/app.js",
            get(|| async { page(web::APP_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/gl.js",
            get(|| async { page(web::GL_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/style.css",
            get(|| async { page(web::STYLE_CSS, "text/css; charset=utf-8") }),
        )
        .route("/api/asset", get(description))
        .route("/api/geometry", get(geometry))
        .route("/api/image/{index}", get(image))
        .route("/files/{*name}", get(file))
        .route("/ws", get(socket))
        .fallback(|| async { not_found() })
        .with_state(asset)
}

fn page(body: &'static str, mime: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, mime),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body,
    )
        .into_response()
}

fn not_found() -> Response {
    (StatusCode::NOT_FOUND, "not found\n").into_response()
}

async fn description(State(asset): State<Arc<ViewAsset>>) -> Response {
    match serde_json::to_string(&asset.description) {
        Ok(json) => ([(header::CONTENT_TYPE, "application/json")], json).into_response(),
        Err(e) => (StatusCode::INTERNAL_SERVER_ERROR, e.to_string()).into_response(),
    }
}

async fn geometry(State(asset): State<Arc<ViewAsset>>) -> Response {
    (
        [(header::CONTENT_TYPE, "application/octet-stream")],
        asset.geometry.clone(),
    )
        .into_response()
}

async fn image(State(asset): State<Arc<ViewAsset>>, UrlPath(index): UrlPath<String>) -> Response {
    let found = index
        .parse::<usize>()
        .ok()
        .and_then(|i| asset.images.get(i))
        .and_then(Option::as_ref);
    match found {
        Some((mime, bytes)) => {
            let mime = if mime.is_empty() {
                "application/octet-stream".to_string()
            } else {
                mime.clone()
            };
            ([(header::CONTENT_TYPE, mime)], bytes.clone()).into_response()
        }
        None => not_found(),
    }
}

/// `/files/NAME`: the raw request path, percent-decoded once, must be one of the listed
/// names (see [`crate::files`]).
async fn file(State(asset): State<Arc<ViewAsset>>, uri: Uri) -> Response {
    let Some(raw) = uri.path().strip_prefix("/files/") else {
        return not_found();
    };
    let Some(name) = percent_decode(raw) else {
        return not_found();
    };
    match asset.files.get(&name) {
        Some(bytes) => {
            ([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response()
        }
        None => not_found(),
    }
}

async fn socket(State(asset): State<Arc<ViewAsset>>, ws: WebSocketUpgrade) -> Response {
    ws.max_message_size(MAX_MESSAGE_BYTES)
        .max_frame_size(MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| serve_socket(socket, asset))
}

async fn serve_socket(mut socket: WebSocket, asset: Arc<ViewAsset>) {
    let mut session = Session::new(asset);
    while let Some(Ok(message)) = socket.recv().await {
        let (replies, frame) = match &message {
            Message::Text(text) => session.handle(text.as_str()),
            Message::Binary(_) => (
                vec![Reply::Error {
                    message: "binary messages are not accepted; send JSON text".into(),
                }],
                None,
            ),
            Message::Close(_) => break,
            Message::Ping(_) | Message::Pong(_) => continue,
        };
        for reply in &replies {
            let Ok(json) = serde_json::to_string(reply) else {
                continue;
            };
            if socket.send(Message::Text(json.into())).await.is_err() {
                return;
            }
        }
        if let Some(bytes) = frame {
            let bytes = axum::body::Bytes::copy_from_slice(bytes);
            if socket.send(Message::Binary(bytes)).await.is_err() {
                return;
            }
        }
    }
}
