//! A dependency-free HTTP/1.1 client over a plain TCP socket, for the shells that call a
//! service: the container's healthcheck (`skycover healthcheck`) and the MAVLink bridge when it
//! plans through a running service (`skycover mavlink --service`). Plain `http://` only.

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

/// A TCP connection to the URL's host, with read and write timeouts.
fn connect(u: &HttpUrl, timeout: Duration) -> Result<TcpStream> {
    let host = u.host.trim_start_matches('[').trim_end_matches(']');
    let addrs: Vec<_> = (host, u.port)
        .to_socket_addrs()
        .with_context(|| format!("cannot resolve {}", u.host))?
        .collect();
    let mut last = None;
    for a in addrs {
        match TcpStream::connect_timeout(&a, timeout) {
            Ok(s) => {
                s.set_read_timeout(Some(timeout))?;
                s.set_write_timeout(Some(timeout))?;
                return Ok(s);
            }
            Err(e) => last = Some(e),
        }
    }
    bail!(
        "cannot connect to {}:{}: {}",
        u.host,
        u.port,
        last.map(|e| e.to_string())
            .unwrap_or_else(|| "no address".into())
    )
}

/// The status code of an HTTP/1.x status line.
fn status_of(line: &str) -> Result<u16> {
    let mut parts = line.split_whitespace();
    match (
        parts.next(),
        parts.next().and_then(|c| c.parse::<u16>().ok()),
    ) {
        (Some(v), Some(code)) if v.starts_with("HTTP/1.") => Ok(code),
        _ => bail!("not an HTTP response: {line:?}"),
    }
}

/// POST a JSON body to `url` (with a bearer token when given); the status and the response
/// body (read to its Content-Length, or to the end; at most `max_body` bytes).
pub fn post_json(
    url: &str,
    body: &[u8],
    token: Option<&str>,
    timeout: Duration,
    max_body: usize,
) -> Result<(u16, Vec<u8>)> {
    let u = parse_url(url)?;
    let mut s = connect(&u, timeout)?;
    let auth = token
        .map(|t| format!("Authorization: Bearer {t}\r\n"))
        .unwrap_or_default();
    let head = format!(
        "POST {} HTTP/1.1\r\nHost: {}:{}\r\nUser-Agent: skycover\r\nContent-Type: application/json\r\nContent-Length: {}\r\n{auth}Connection: close\r\n\r\n",
        u.path,
        u.host,
        u.port,
        body.len()
    );
    s.write_all(head.as_bytes())
        .and_then(|_| s.write_all(body))
        .with_context(|| format!("cannot send the request to {url}"))?;
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    let (header_end, length) = loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&buf[..i]).into_owned();
            let length = head.lines().find_map(|l| {
                let (k, v) = l.split_once(':')?;
                k.trim()
                    .eq_ignore_ascii_case("content-length")
                    .then(|| v.trim().parse::<usize>().ok())?
            });
            break (i + 4, length);
        }
        if buf.len() > 64 * 1024 {
            bail!("{url}: the response headers are over 64 KiB");
        }
        let k = s
            .read(&mut chunk)
            .with_context(|| format!("no response from {url}"))?;
        if k == 0 {
            bail!("{url} closed the connection before answering");
        }
        buf.extend_from_slice(&chunk[..k]);
    };
    let status = status_of(
        String::from_utf8_lossy(&buf[..header_end])
            .lines()
            .next()
            .unwrap_or(""),
    )?;
    if length.is_some_and(|n| n > max_body) {
        bail!("{url}: the response is over {max_body} bytes");
    }
    let want = length.unwrap_or(max_body);
    while buf.len() - header_end < want {
        let k = s
            .read(&mut chunk)
            .with_context(|| format!("{url}: the response was cut off"))?;
        if k == 0 {
            break;
        }
        buf.extend_from_slice(&chunk[..k]);
    }
    let mut body = buf.split_off(header_end);
    body.truncate(want);
    Ok((status, body))
}

/// GET `url`; the HTTP status on any response.
pub fn get_status(url: &str, timeout: Duration) -> Result<u16> {
    let u = parse_url(url)?;
    let mut s = connect(&u, timeout)?;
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
    status_of(text.lines().next().unwrap_or(""))
}
