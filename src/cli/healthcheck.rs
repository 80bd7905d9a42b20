//! `skycover healthcheck --url http://127.0.0.1:8080/healthz`: a dependency-free HTTP/1.1 GET
//! that succeeds only on a 2xx status, so a container image needs no curl for its
//! `HEALTHCHECK`. Plain `http://` only (the probe targets the container's own port).

use crate::io::http::get_status;
use anyhow::{bail, Result};
use std::time::Duration;

/// Succeed when `url` answers 2xx within `timeout`.
pub fn check(url: &str, timeout: Duration) -> Result<()> {
    let code = get_status(url, timeout)?;
    if !(200..300).contains(&code) {
        bail!("{url} answered HTTP {code}");
    }
    Ok(())
}
