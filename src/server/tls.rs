//! TLS for the service (`--tls-cert FILE --tls-key FILE`, PEM): rustls with the ring provider,
//! HTTP/1.1 over it. The certificate is served through [`ReloadingCert`], so a renewed
//! certificate is taken up without a restart ([`ReloadingCert::reload`], on SIGHUP or when the
//! files change) and a broken renewal keeps the certificate in use.

use anyhow::{bail, Context, Result};
use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, PrivateKeyDer};
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};
use tokio_rustls::rustls;
use tokio_rustls::rustls::server::{ClientHello, ResolvesServerCert};
use tokio_rustls::rustls::sign::CertifiedKey;

/// ring: it builds with a C compiler alone (aws-lc-rs needs more). rustls marks it deprecated
/// because it lacks the post-quantum key exchange; the classical ones it offers are sound.
#[allow(deprecated)]
fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// Read a certificate chain and its private key (PEM) and check they belong together.
pub fn load_certified_key(cert: &Path, key: &Path) -> Result<CertifiedKey> {
    let cert_pem = std::fs::read(cert)
        .with_context(|| format!("cannot read the TLS certificate {}", cert.display()))?;
    let chain = CertificateDer::pem_slice_iter(&cert_pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("{}: not a PEM certificate chain ({e})", cert.display()))?;
    if chain.is_empty() {
        bail!(
            "{}: no CERTIFICATE block found (expected a PEM certificate chain)",
            cert.display()
        );
    }
    let key_pem =
        std::fs::read(key).with_context(|| format!("cannot read the TLS key {}", key.display()))?;
    let der = PrivateKeyDer::from_pem_slice(&key_pem).map_err(|e| {
        anyhow::anyhow!(
            "{}: no PEM private key found (PKCS#8, PKCS#1 or SEC1): {e}",
            key.display()
        )
    })?;
    let ck = CertifiedKey::from_der(chain, der, &provider()).map_err(|e| {
        anyhow::anyhow!(
            "{} and {}: the key cannot sign or does not match the certificate ({e})",
            cert.display(),
            key.display()
        )
    })?;
    Ok(ck)
}

/// The certificate the service presents, reloadable from its files.
#[derive(Debug)]
pub struct ReloadingCert {
    /// The certificate chain file (PEM).
    pub cert: PathBuf,
    /// The private key file (PEM).
    pub key: PathBuf,
    current: RwLock<Arc<CertifiedKey>>,
}

impl ReloadingCert {
    /// Load the files once; errors say which file is wrong.
    pub fn load(cert: &Path, key: &Path) -> Result<Arc<ReloadingCert>> {
        let ck = load_certified_key(cert, key)?;
        Ok(Arc::new(ReloadingCert {
            cert: cert.to_path_buf(),
            key: key.to_path_buf(),
            current: RwLock::new(Arc::new(ck)),
        }))
    }

    /// Read the files again; on error the certificate in use stays.
    pub fn reload(&self) -> Result<()> {
        let ck = load_certified_key(&self.cert, &self.key)?;
        *self.current.write().unwrap_or_else(|p| p.into_inner()) = Arc::new(ck);
        Ok(())
    }
}

impl ResolvesServerCert for ReloadingCert {
    fn resolve(&self, _hello: ClientHello<'_>) -> Option<Arc<CertifiedKey>> {
        Some(
            self.current
                .read()
                .unwrap_or_else(|p| p.into_inner())
                .clone(),
        )
    }
}

/// The acceptor for connections: TLS 1.2 and 1.3, no client certificates, HTTP/1.1.
pub fn acceptor(cert: Arc<ReloadingCert>) -> Result<tokio_rustls::TlsAcceptor> {
    let mut config = rustls::ServerConfig::builder_with_provider(provider())
        .with_safe_default_protocol_versions()
        .context("the TLS provider offers no protocol version")?
        .with_no_client_auth()
        .with_cert_resolver(cert);
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(tokio_rustls::TlsAcceptor::from(Arc::new(config)))
}
