//! The service's error answers: a status and `{"error": {"code", "message"}}` (the contract in
//! docs/SERVE.md). Every failure a handler meets becomes one of these; nothing panics on input.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

/// The error codes of the service (the `code` of the JSON body), one per kind of problem, so
/// that a client can act on the code and show the message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Code {
    /// The body is neither `multipart/form-data` nor `application/json` (415).
    BadContentType,
    /// A required multipart part or JSON key (`depth`, `camera`) is absent (400).
    MissingPart,
    /// The request is malformed otherwise: broken multipart framing, invalid JSON, an unknown
    /// part or key, a duplicated part (400).
    BadRequest,
    /// The depth image cannot be used: not a PNG or .npy, corrupt, wrong type, wrong size for
    /// the camera, too many pixels, all NaN (400).
    BadDepth,
    /// The camera JSON is malformed or has a bad field (400).
    BadCamera,
    /// An option is unknown, has the wrong type, or is out of range (400).
    BadOptions,
    /// The depth image shows no object: no valid pixel, or nothing left after table removal
    /// (422).
    NoObject,
    /// The input was read but the pipeline cannot work with it (e.g. an empty completion where
    /// a surface is needed) (422).
    Unprocessable,
    /// The body is larger than the limit (413).
    TooLarge,
    /// The work queue is full; retry after `Retry-After` seconds (503).
    Busy,
    /// The request did not finish within the per-request timeout (504).
    Timeout,
    /// No or a wrong bearer token (401).
    Unauthorized,
    /// No such route (404).
    NotFound,
    /// The route exists but not for this method (405).
    MethodNotAllowed,
    /// A bug or an unexpected failure on the server (500); logged with the request id.
    Internal,
    /// The server is shutting down (503).
    ShuttingDown,
}

impl Code {
    /// The snake_case name in the JSON body.
    pub fn as_str(self) -> &'static str {
        match self {
            Code::BadContentType => "bad_content_type",
            Code::MissingPart => "missing_part",
            Code::BadRequest => "bad_request",
            Code::BadDepth => "bad_depth",
            Code::BadCamera => "bad_camera",
            Code::BadOptions => "bad_options",
            Code::NoObject => "no_object",
            Code::Unprocessable => "unprocessable",
            Code::TooLarge => "too_large",
            Code::Busy => "busy",
            Code::Timeout => "timeout",
            Code::Unauthorized => "unauthorized",
            Code::NotFound => "not_found",
            Code::MethodNotAllowed => "method_not_allowed",
            Code::Internal => "internal",
            Code::ShuttingDown => "shutting_down",
        }
    }

    /// The HTTP status of the code.
    pub fn status(self) -> StatusCode {
        match self {
            Code::BadContentType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Code::MissingPart | Code::BadRequest | Code::BadDepth | Code::BadCamera | Code::BadOptions => {
                StatusCode::BAD_REQUEST
            }
            Code::NoObject | Code::Unprocessable => StatusCode::UNPROCESSABLE_ENTITY,
            Code::TooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            Code::Busy | Code::ShuttingDown => StatusCode::SERVICE_UNAVAILABLE,
            Code::Timeout => StatusCode::GATEWAY_TIMEOUT,
            Code::Unauthorized => StatusCode::UNAUTHORIZED,
            Code::NotFound => StatusCode::NOT_FOUND,
            Code::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            Code::Internal => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// Every code, for the documentation test.
    pub const ALL: [Code; 16] = [
        Code::BadContentType,
        Code::MissingPart,
        Code::BadRequest,
        Code::BadDepth,
        Code::BadCamera,
        Code::BadOptions,
        Code::NoObject,
        Code::Unprocessable,
        Code::TooLarge,
        Code::Busy,
        Code::Timeout,
        Code::Unauthorized,
        Code::NotFound,
        Code::MethodNotAllowed,
        Code::Internal,
        Code::ShuttingDown,
    ];
}

/// An error answer: a code and a message naming the problem.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}: {message}", code.as_str())]
pub struct ApiError {
    /// What kind of problem.
    pub code: Code,
    /// What is wrong, for a person (names the part, field or limit).
    pub message: String,
    /// Seconds for `Retry-After` (busy answers).
    pub retry_after_s: Option<u32>,
}

impl ApiError {
    /// An error with `code` and `message`.
    pub fn new(code: Code, message: impl Into<String>) -> Self {
        Self { code, message: message.into(), retry_after_s: None }
    }

    /// The JSON body.
    pub fn body(&self) -> serde_json::Value {
        serde_json::json!({"error": {"code": self.code.as_str(), "message": self.message}})
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut r =
            (self.code.status(), [(header::CONTENT_TYPE, "application/json")], self.body().to_string())
                .into_response();
        if let Some(s) = self.retry_after_s {
            r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        if self.code == Code::Unauthorized {
            r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        r
    }
}

/// Shorthand: `Err(ApiError::new(code, format!(...)))`.
macro_rules! fail {
    ($code:expr, $($t:tt)*) => { return Err($crate::error::ApiError::new($code, format!($($t)*))) };
}
pub(crate) use fail;
