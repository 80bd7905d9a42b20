//! `skycover healthcheck --url http://127.0.0.1:8080/healthz`: a dependency-free HTTP/1.1 GET
//! that succeeds only on a 2xx status, so a container image needs no curl for its
//! `HEALTHCHECK`. Plain `http://` only (the probe targets the container's own port).

use anyhow::{bail, Context, Result};
use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// The parts of an `http://host[:port][/path]` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HttpUrl {
    /// Host name or address (IPv6 in brackets as written).
    pub host: String,
    /// Port, default 80.
    pub port: u16,
    /// Path with query, default `/`.
    pub path: String,
}

/// Parse an `http://` URL.
pub fn parse_url(url: &str) -> Result<HttpUrl> {
    let Some(rest) = url.strip_prefix("http://") else {
        bail!("expected an http:// URL, got {url:?}");
    };
    let (authority, path) = match rest.find('/') {
        Some(i) => (&rest[..i], &rest[i..]),
        None => (rest, "/"),
    };
    let (host, port) = match authority.rsplit_once(':') {
        Some((h, p)) if !h.ends_with(']') || authority.starts_with('[') => {
            if h.is_empty() {
                bail!("no host in {url:?}");
            }
            (
                h,
                p.parse().with_context(|| format!("bad port in {url:?}"))?,
            )
        }
        _ => (authority, 80),
    };
    if host.is_empty() {
        bail!("no host in {url:?}");
    }
    Ok(HttpUrl {
        host: host.to_string(),
        port,
        path: path.to_string(),
    })
}

/// GET `url`; the HTTP status on any response.
pub fn get_status(url: &str, timeout: Duration) -> Result<u16> {
    let u = parse_url(url)?;
    let host = u.host.trim_start_matches('[').trim_end_matches(']');
    let addrs: Vec<_> = (host, u.port)
        .to_socket_addrs()
        .with_context(|| format!("cannot resolve {}", u.host))?
        .collect();
    let mut last = None;
    let mut stream = None;
    for a in addrs {
        match TcpStream::connect_timeout(&a, timeout) {
            Ok(s) => {
                stream = Some(s);
                break;
            }
            Err(e) => last = Some(e),
        }
    }
    let mut s = match stream {
        Some(s) => s,
        None => bail!(
            "cannot connect to {}:{}: {}",
            u.host,
            u.port,
            last.map(|e| e.to_string())
                .unwrap_or_else(|| "no address".into())
        ),
    };
    s.set_read_timeout(Some(timeout))?;
    s.set_write_timeout(Some(timeout))?;
    let request = format!(
        "GET {} HTTP/1.1\r\nHost: {}:{}\r\nUser-Agent: skycover-healthcheck\r\nConnection: close\r\n\r\n",
        u.path, u.host, u.port
    );
    // One write; a server that answers before reading it all may close early, so a failed write
    // is not yet a failure: the status line may already be there to read.
    let _ = s.write_all(request.as_bytes());
    let mut buf = Vec::new();
    let mut chunk = [0u8; 512];
    while !buf.windows(2).any(|w| w == b"\r\n") && buf.len() < 8192 {
        let k = s.read(&mut chunk).context("no response")?;
        if k == 0 {
            break;
        }
        buf.extend_from_slice(&chunk[..k]);
    }
    let text = String::from_utf8_lossy(&buf);
    let line = text.lines().next().unwrap_or("");
    let mut parts = line.split_whitespace();
    match (
        parts.next(),
        parts.next().and_then(|c| c.parse::<u16>().ok()),
    ) {
        (Some(v), Some(code)) if v.starts_with("HTTP/1.") => Ok(code),
        _ => bail!("not an HTTP response: {line:?}"),
    }
}

/// Succeed when `url` answers 2xx within `timeout`.
pub fn check(url: &str, timeout: Duration) -> Result<()> {
    let code = get_status(url, timeout)?;
    if !(200..300).contains(&code) {
        bail!("{url} answered HTTP {code}");
    }
    Ok(())
}
