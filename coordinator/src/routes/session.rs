//! Signing the dashboard in and out (`/v1/session`).

use axum::Json;
use axum::body::Body;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::json;

use super::body;
use crate::auth::{ClientAuth, Principal, Role};
use crate::error::ApiError;
use crate::session;
use crate::state::{AppState, now};
use crate::store::Session;
use crate::store::credential;

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SignIn {
    token: String,
}

fn answer(s: &Session) -> serde_json::Value {
    json!({ "role": "client", "csrf": s.csrf, "expires": s.expires })
}

/// `POST /v1/session {"token": …}`: the client token starts a session.
#[utoipa::path(
    post,
    path = "/v1/session",
    tag = "dashboard",
    security(()),
    request_body = SignIn,
    responses(
        (status = 200, description = "Signed in: the session, and its cookie in Set-Cookie", body = crate::routes::openapi::schemas::Session),
        (status = 400, description = "A malformed or wrong-typed body", body = crate::routes::openapi::schemas::Error),
        (status = 401, description = "An unknown token", body = crate::routes::openapi::schemas::Error),
        (status = 403, description = "The worker token cannot sign in", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn sign_in(
    State(state): State<AppState>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Response, ApiError> {
    let body: SignIn = body::json(&headers, raw_body, 4 << 10).await?;
    let token = body.token.trim();
    let who = state.tokens.principal(token, &*state.store).await?;
    let named = match who {
        Some(Principal {
            role: Role::Client,
            name,
        }) => name.is_some(),
        Some(Principal {
            role: Role::Worker, ..
        }) => {
            return Err(ApiError::Forbidden(
                "the worker token cannot sign in: use the client token",
            ));
        }
        None => return Err(ApiError::Unauthorized("unknown or revoked token")),
    };
    let t = now();
    // A person's own token: the session is theirs while the token lives.
    let (cookie, session) = session::start(t, named.then(|| credential::hash(token)));
    state.store.create_session(&session).await?;
    let secure = state.settings.secure_cookies;
    Ok((
        [(
            header::SET_COOKIE,
            session::set_cookie(&cookie, session.expires - t, secure),
        )],
        Json(answer(&session)),
    )
        .into_response())
}

/// `GET /v1/session`: the live session's CSRF token and expiry.
#[utoipa::path(
    get,
    path = "/v1/session",
    tag = "dashboard",
    security(("dashboard_session" = [])),
    responses(
        (status = 200, description = "The live session", body = crate::routes::openapi::schemas::Session),
        (status = 401, description = "No live session", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn show(
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Result<Json<serde_json::Value>, ApiError> {
    let cookie = session::cookie_of(&headers).ok_or(ApiError::Unauthorized("not signed in"))?;
    let live = state
        .store
        .session(&session::id_of(cookie), now())
        .await?
        .ok_or(ApiError::Unauthorized(
            "the dashboard session has expired or ended: sign in again",
        ))?;
    crate::auth::session_principal(&live, &state).await?;
    Ok(Json(answer(&live)))
}

/// `DELETE /v1/session`: ends the session and clears the cookie.
#[utoipa::path(
    delete,
    path = "/v1/session",
    tag = "dashboard",
    security(("dashboard_session" = [])),
    responses((status = 204, description = "Signed out, the cookie cleared")),
)]
pub async fn sign_out(
    _: ClientAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    if let Some(cookie) = session::cookie_of(&headers) {
        state.store.delete_session(&session::id_of(cookie)).await?;
    }
    let secure = state.settings.secure_cookies;
    Ok((
        StatusCode::NO_CONTENT,
        [(header::SET_COOKIE, session::clear_cookie(secure))],
    )
        .into_response())
}
