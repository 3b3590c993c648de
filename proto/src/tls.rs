//! TLS on the wire (docs/protocol.md, section 5): the master's certificate and key, and the CA a
//! client trusts the master with. Files are read and checked here, so a wrong path or a
//! file that holds no PEM certificate fails at start with its name, not at the first call.

use std::path::{Path, PathBuf};

use tonic::transport::{Certificate, ClientTlsConfig, Endpoint, Identity, ServerTlsConfig};

/// Why TLS could not be set up: a file that cannot be read or holds no PEM block, or a
/// URL whose scheme does not agree with the TLS settings given.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A file could not be read.
    #[error("cannot read the {what} {}: {source}", path.display())]
    Read {
        /// What the file should hold, for the message (e.g. "TLS key").
        what: &'static str,
        /// The file's path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file holds no PEM block of the expected label.
    #[error("the {what} {} holds no PEM block `-----BEGIN {label}`", path.display())]
    NotPem {
        /// What the file should hold, for the message (e.g. "TLS key").
        what: &'static str,
        /// The file's path.
        path: PathBuf,
        /// The PEM label looked for, e.g. "CERTIFICATE".
        label: &'static str,
    },
    /// The URL does not parse as an endpoint.
    #[error("{0} is not a valid URL")]
    Url(String),
    /// The URL is `https://` but no CA was given.
    #[error("{url} is https: give the CA that signed the master's certificate (--tls-ca)")]
    HttpsWithoutCa {
        /// The master's URL.
        url: String,
    },
    /// A CA was given but the URL is not `https://`.
    #[error("--tls-ca is given but {url} is not https://")]
    CaWithoutHttps {
        /// The master's URL.
        url: String,
    },
    /// The endpoint refused the TLS settings.
    #[error("the TLS settings for {url}: {source}")]
    Config {
        /// The master's URL.
        url: String,
        /// The transport's error.
        source: tonic::transport::Error,
    },
}

fn read_pem(what: &'static str, path: &Path, label: &'static str) -> Result<Vec<u8>, TlsError> {
    let bytes = std::fs::read(path).map_err(|source| TlsError::Read {
        what,
        path: path.to_path_buf(),
        source,
    })?;
    let text = String::from_utf8_lossy(&bytes);
    let has_block = text
        .lines()
        .any(|line| line.starts_with("-----BEGIN ") && line.contains(label));
    if !has_block {
        return Err(TlsError::NotPem {
            what,
            path: path.to_path_buf(),
            label,
        });
    }
    Ok(bytes)
}

/// The master's identity: a certificate chain and its private key, both PEM.
#[derive(Clone)]
pub struct ServerTls {
    cert_pem: Vec<u8>,
    key_pem: Vec<u8>,
}

/// Never prints the key.
impl std::fmt::Debug for ServerTls {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServerTls")
            .field("cert_pem_bytes", &self.cert_pem.len())
            .finish_non_exhaustive()
    }
}

impl ServerTls {
    /// Reads the PEM certificate chain `cert` and private key `key`, checking each holds
    /// a PEM block of its kind.
    pub fn from_files(cert: &Path, key: &Path) -> Result<Self, TlsError> {
        Ok(ServerTls {
            cert_pem: read_pem("TLS certificate", cert, "CERTIFICATE")?,
            key_pem: read_pem("TLS key", key, "PRIVATE KEY")?,
        })
    }

    /// The server's TLS configuration with this identity.
    pub fn config(&self) -> ServerTlsConfig {
        ServerTlsConfig::new().identity(Identity::from_pem(&self.cert_pem, &self.key_pem))
    }
}

/// What a client trusts: the CA (PEM) that signed the master's certificate, and the name
/// to check it against when the URL's host is not in the certificate.
#[derive(Clone, Debug)]
pub struct ClientTls {
    ca_pem: Vec<u8>,
    domain: Option<String>,
}

impl ClientTls {
    /// Reads the PEM CA certificate `ca`; `domain`, if given, is the name to check the
    /// master's certificate against.
    pub fn from_file(ca: &Path, domain: Option<String>) -> Result<Self, TlsError> {
        Ok(ClientTls {
            ca_pem: read_pem("TLS CA", ca, "CERTIFICATE")?,
            domain,
        })
    }
}

/// An endpoint for `url`, with TLS when it is `https://`; the scheme and `tls` must agree.
pub fn endpoint(url: &str, tls: Option<&ClientTls>) -> Result<Endpoint, TlsError> {
    let endpoint =
        Endpoint::from_shared(url.to_string()).map_err(|_| TlsError::Url(url.to_string()))?;
    let https = endpoint.uri().scheme_str() == Some("https");
    match (https, tls) {
        (false, None) => Ok(endpoint),
        (true, None) => Err(TlsError::HttpsWithoutCa {
            url: url.to_string(),
        }),
        (false, Some(_)) => Err(TlsError::CaWithoutHttps {
            url: url.to_string(),
        }),
        (true, Some(tls)) => {
            let mut config =
                ClientTlsConfig::new().ca_certificate(Certificate::from_pem(&tls.ca_pem));
            if let Some(domain) = &tls.domain {
                config = config.domain_name(domain.clone());
            }
            endpoint
                .tls_config(config)
                .map_err(|source| TlsError::Config {
                    url: url.to_string(),
                    source,
                })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/fixtures/tls")
            .join(name)
    }

    #[test]
    fn scheme_and_ca_must_agree() {
        let ca = ClientTls::from_file(&fixture("ca.pem"), None).unwrap();
        assert!(endpoint("http://127.0.0.1:1", None).is_ok());
        assert!(endpoint("https://127.0.0.1:1", Some(&ca)).is_ok());
        let err = endpoint("https://127.0.0.1:1", None).unwrap_err();
        assert!(err.to_string().contains("--tls-ca"), "{err}");
        let err = endpoint("http://127.0.0.1:1", Some(&ca)).unwrap_err();
        assert!(err.to_string().contains("not https://"), "{err}");
        let err = endpoint("not a url", None).unwrap_err();
        assert!(matches!(err, TlsError::Url(_)), "{err}");
    }

    #[test]
    fn files_that_are_not_what_they_should_be_are_named() {
        let err = ClientTls::from_file(&fixture("server.key"), None).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("TLS CA") && text.contains("server.key"),
            "{text}"
        );
        let err = ServerTls::from_files(&fixture("server.pem"), &fixture("ca.pem")).unwrap_err();
        assert!(err.to_string().contains("TLS key"), "{err}");
        let err = ServerTls::from_files(&fixture("missing.pem"), &fixture("server.key"))
            .err()
            .unwrap();
        assert!(matches!(err, TlsError::Read { .. }), "{err}");
        assert!(ServerTls::from_files(&fixture("server.pem"), &fixture("server.key")).is_ok());
    }
}
