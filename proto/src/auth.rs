//! The shared bearer token (docs/protocol.md, section 5): the worker sends `authorization: Bearer
//! <token>` on every call; the master compares it in constant time.

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::Interceptor;
use tonic::{Request, Status};

/// Equal-length byte strings compared without an early exit (only the length leaks).
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The token from `--token` (or `EANT_TOKEN`) or from `--token-file` (one line; surrounding
/// whitespace ignored). Both at once, or an empty token, is an error.
pub fn resolve_token(
    token: Option<String>,
    file: Option<&std::path::Path>,
) -> Result<Option<String>, String> {
    let token = match (token, file) {
        (Some(_), Some(_)) => {
            return Err("give the token once: --token/EANT_TOKEN or --token-file".into());
        }
        (Some(t), None) => Some(t),
        (None, Some(path)) => Some(
            std::fs::read_to_string(path)
                .map_err(|e| format!("cannot read the token file {}: {e}", path.display()))?
                .trim()
                .to_string(),
        ),
        (None, None) => None,
    };
    if token.as_deref().is_some_and(str::is_empty) {
        return Err("the token is empty".into());
    }
    Ok(token)
}

/// The client side: adds the token, if any, to every request.
#[derive(Clone, Debug, Default)]
pub struct Bearer(Option<MetadataValue<Ascii>>);

impl Bearer {
    /// `None` sends no token; a token that is not valid header text is an error.
    pub fn new(token: Option<&str>) -> Result<Self, String> {
        token
            .map(|t| {
                format!("Bearer {t}")
                    .parse()
                    .map_err(|_| "the token must be printable ASCII".to_string())
            })
            .transpose()
            .map(Bearer)
    }
}

impl Interceptor for Bearer {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(value) = &self.0 {
            request
                .metadata_mut()
                .insert("authorization", value.clone());
        }
        Ok(request)
    }
}

/// The server side: refuses a request without the expected token, and logs refusals
/// (peer address and cause, never the token) at warning level, at most one line per
/// [`RefusalLog::QUIET`] with the count of those it held back.
#[derive(Clone, Debug)]
pub struct RequireToken {
    expected: Option<String>,
    refusals: std::sync::Arc<std::sync::Mutex<RefusalLog>>,
}

impl RequireToken {
    /// `None`: every request passes (loopback-only masters).
    pub fn new(token: Option<String>) -> Self {
        RequireToken {
            expected: token.map(|t| format!("Bearer {t}")),
            refusals: Default::default(),
        }
    }
}

/// Rate-limits the log of refused credentials: a peer retrying a wrong token in a loop
/// must not flood the master's log.
#[derive(Debug, Default)]
pub struct RefusalLog {
    last_logged: Option<std::time::Instant>,
    held_back: u64,
}

impl RefusalLog {
    /// At most one refusal line per this long.
    pub const QUIET: std::time::Duration = std::time::Duration::from_secs(10);

    /// A refusal at `now`: the count of refusals held back since the last line, if this
    /// one is to be logged, or None if it is held back.
    pub fn refused(&mut self, now: std::time::Instant) -> Option<u64> {
        match self.last_logged {
            Some(last) if now.duration_since(last) < Self::QUIET => {
                self.held_back += 1;
                None
            }
            _ => {
                self.last_logged = Some(now);
                Some(std::mem::take(&mut self.held_back))
            }
        }
    }
}

impl Interceptor for RequireToken {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        let Some(expected) = &self.expected else {
            return Ok(request);
        };
        let cause = match request.metadata().get("authorization") {
            Some(given) if constant_time_eq(given.as_bytes(), expected.as_bytes()) => {
                return Ok(request);
            }
            Some(_) => "wrong token",
            None => "no token",
        };
        let logged = self
            .refusals
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .refused(std::time::Instant::now());
        if let Some(held_back) = logged {
            let peer = request
                .remote_addr()
                .map_or_else(|| "unknown".to_string(), |a| a.to_string());
            tracing::warn!(
                peer,
                cause,
                held_back,
                "refused a request: {cause} (held back: {held_back} more refusals since the last such line)"
            );
        }
        match cause {
            "wrong token" => Err(Status::unauthenticated("wrong token")),
            _ => Err(Status::unauthenticated(
                "this master requires a token (authorization: Bearer …)",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_logged_at_most_once_per_quiet_spell_with_the_count_held_back() {
        let mut log = RefusalLog::default();
        let t0 = std::time::Instant::now();
        let at = |ms: u64| t0 + std::time::Duration::from_millis(ms);
        assert_eq!(log.refused(at(0)), Some(0));
        assert_eq!(log.refused(at(10)), None);
        assert_eq!(log.refused(at(9_999)), None);
        assert_eq!(log.refused(at(10_000)), Some(2));
        assert_eq!(log.refused(at(10_001)), None);
        assert_eq!(log.refused(at(30_000)), Some(1));
    }

    #[test]
    fn tokens_are_checked() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
        let mut server = RequireToken::new(Some("s3cret".into()));
        let mut good = Bearer::new(Some("s3cret")).unwrap();
        let mut bad = Bearer::new(Some("guess")).unwrap();
        let request = |client: &mut Bearer| client.call(Request::new(())).unwrap();
        assert!(server.call(request(&mut good)).is_ok());
        let wrong = server.call(request(&mut bad)).unwrap_err();
        assert_eq!(wrong.code(), tonic::Code::Unauthenticated);
        let missing = server.call(Request::new(())).unwrap_err();
        assert!(missing.message().contains("requires a token"));
        assert!(RequireToken::new(None).call(Request::new(())).is_ok());
        assert!(Bearer::new(Some("line\nbreak")).is_err());
    }
}
