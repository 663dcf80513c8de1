//! The dashboard's files (`web/dist`, built by `npm run build` in `web/`),
//! embedded in release builds so `datcos-server` alone serves it at the
//! field; debug builds read them from disk. Without a build, `/` says how
//! to make one and links the API.

use axum::extract::Path;
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use rust_embed::RustEmbed;

#[derive(RustEmbed)]
#[folder = "$CARGO_MANIFEST_DIR/../web/dist"]
#[allow_missing = true]
struct Assets;

const NOT_BUILT: &str = concat!(
    "<!doctype html><title>datcos-server</title>",
    "<h1>datcos-server</h1><p>The dashboard is not built into this binary: ",
    "run <code>npm ci &amp;&amp; npm run build</code> in <code>web/</code>, then build ",
    "the server again (the README's commands do both).</p><p>Team traction health: ",
    "<a href=\"/api/v1/team\">/api/v1/team</a>; recordings: ",
    "<a href=\"/api/v1/recordings\">/api/v1/recordings</a>.</p>"
);

fn serve(path: &str) -> Option<Response> {
    let file = Assets::get(path)?;
    let mime = file.metadata.mimetype().to_owned();
    // Built names carry a content hash: they may be cached for good.
    let cache = if path.starts_with("assets/") {
        "public, max-age=31536000, immutable"
    } else {
        "no-cache"
    };
    Some(
        (
            [
                (header::CONTENT_TYPE, mime),
                (header::CACHE_CONTROL, cache.to_owned()),
            ],
            file.data,
        )
            .into_response(),
    )
}

/// `GET /`: the dashboard's page.
pub async fn index() -> Response {
    serve("index.html").unwrap_or_else(|| Html(NOT_BUILT).into_response())
}

/// `GET /assets/{*file}`: its scripts and styles.
pub async fn asset(Path(file): Path<String>) -> Response {
    serve(&format!("assets/{file}")).unwrap_or_else(|| StatusCode::NOT_FOUND.into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_outside_the_assets_are_not_served() {
        // web/package.json is there, beside web/dist: reachable by `..`
        // if nothing stopped it (debug builds read from disk).
        let beside = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../web/package.json");
        assert!(beside.is_file());
        assert!(serve("../package.json").is_none());
        assert!(serve("assets/../../package.json").is_none());
    }
}
