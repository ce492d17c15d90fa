//! TLS to a TAK server (`--cot tls://HOST:8089`), as real deployments connect: the
//! server asks for a client certificate, which TAK hands out as a PKCS#12 file
//! (`--cot-cert FILE.p12`), and its own certificate is signed by the deployment's CA
//! (`--cot-ca`: TAK's `truststore-root.p12`, or the CA as PEM or DER). Both files'
//! password comes from the environment ([`PASSWORD_ENV`]; TAK's own tools default to
//! `atakatak`, which is never assumed here). rustls with the *ring* provider; TLS 1.2
//! and 1.3; the server's certificate is checked against the CA and against the name
//! connected to (`--cot-server-name` where the certificate names the server otherwise,
//! for a server reached by an address its certificate does not list).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rustls::ClientConfig;
use rustls::pki_types::pem::PemObject as _;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, PrivatePkcs8KeyDer, ServerName};

/// The environment variable holding the password of `--cot-cert` (and of `--cot-ca`
/// where that is a PKCS#12 truststore).
pub const PASSWORD_ENV: &str = "SIGHTLINE_COT_CERT_PASSWORD";

/// What a TLS link needs: our certificate and key, the CAs trusted for the server.
#[derive(Clone)]
pub struct TlsClient {
    config: Arc<ClientConfig>,
    /// The name the server's certificate must carry, where not the host connected to.
    server_name: Option<ServerName<'static>>,
    /// The client certificate's subject, for messages.
    pub subject: String,
    /// Where it came from.
    pub cert_path: PathBuf,
}

impl std::fmt::Debug for TlsClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsClient")
            .field("subject", &self.subject)
            .field("cert_path", &self.cert_path)
            .finish_non_exhaustive()
    }
}

impl TlsClient {
    /// Load the client identity from `cert` (PKCS#12) and the trusted CAs from `ca`
    /// (PKCS#12 truststore, PEM, or DER), both opened with `password`. Every failure
    /// names the file and what is wrong with it (a wrong password included).
    pub fn load(
        cert: &Path,
        ca: &Path,
        password: &str,
        server_name: Option<&str>,
    ) -> Result<Self, String> {
        let bytes = std::fs::read(cert).map_err(|e| format!("{}: {e}", cert.display()))?;
        let store = p12_keystore::KeyStore::from_pkcs12(
            &bytes,
            password,
            p12_keystore::Pkcs12ImportPolicy::Strict,
        )
        .map_err(|e| format!("{}: not a PKCS#12 file this password opens ({e})", cert.display()))?;
        let (_, chain) = store.private_key_chain().ok_or_else(|| {
            format!("{}: no private key with its certificate in it", cert.display())
        })?;
        let subject = chain.certs().first().map(|c| c.subject().to_owned()).unwrap_or_default();
        let certs: Vec<CertificateDer<'static>> =
            chain.certs().iter().map(|c| CertificateDer::from(c.as_der().to_vec())).collect();
        let key = PrivateKeyDer::Pkcs8(PrivatePkcs8KeyDer::from(chain.key().as_der().to_vec()));

        let mut roots = rustls::RootCertStore::empty();
        for c in read_cas(ca, password)? {
            roots
                .add(c)
                .map_err(|e| format!("{}: a CA certificate rustls refuses: {e}", ca.display()))?;
        }
        let server_name = server_name
            .map(|n| {
                ServerName::try_from(n.to_owned())
                    .map_err(|_| format!("--cot-server-name {n:?}: not a DNS name or address"))
            })
            .transpose()?;
        // ring rather than aws-lc-rs (a C and assembly build, minutes cold): rustls marks
        // ring's provider deprecated for its lack of post-quantum key exchange, which TAK
        // servers (Java, TLS 1.2 and 1.3 with classical groups) do not offer either.
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        let config = ClientConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .map_err(|e| format!("TLS: {e}"))?
            .with_root_certificates(roots)
            .with_client_auth_cert(certs, key)
            .map_err(|e| format!("{}: its key and certificate do not work: {e}", cert.display()))?;
        Ok(Self { config: Arc::new(config), server_name, subject, cert_path: cert.to_owned() })
    }

    /// A connection to `host` (the certificate checked for `--cot-server-name` if given).
    pub(crate) fn connect(&self, host: &str) -> Result<rustls::ClientConnection, String> {
        let name = match &self.server_name {
            Some(n) => n.clone(),
            None => ServerName::try_from(host.to_owned()).map_err(|_| {
                format!("{host:?}: not a name a certificate can be checked against")
            })?,
        };
        rustls::ClientConnection::new(self.config.clone(), name).map_err(|e| format!("TLS: {e}"))
    }
}

/// The CA certificates in `path`: a PKCS#12 truststore (certificates only, or with a
/// key: its certificates are taken), PEM (any number of `CERTIFICATE` blocks), or one
/// DER certificate.
fn read_cas(path: &Path, password: &str) -> Result<Vec<CertificateDer<'static>>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let named = |what: String| format!("{}: {what}", path.display());
    if bytes.starts_with(b"-----BEGIN") || bytes.windows(11).any(|w| w == b"-----BEGIN ") {
        let certs: Vec<_> = CertificateDer::pem_slice_iter(&bytes)
            .collect::<Result<_, _>>()
            .map_err(|e| named(format!("PEM: {e}")))?;
        if certs.is_empty() {
            return Err(named("no CERTIFICATE in this PEM file".into()));
        }
        return Ok(certs);
    }
    // DER: a certificate is a SEQUENCE whose first element is a SEQUENCE (tbsCertificate);
    // a PKCS#12 file is a SEQUENCE whose first element is an INTEGER (its version, 3).
    let der_cert = bytes.len() > 4 && bytes[0] == 0x30 && {
        let skip = match bytes[1] {
            n if n < 0x80 => 2,
            n => 2 + usize::from(n & 0x7f),
        };
        bytes.get(skip) == Some(&0x30)
    };
    if der_cert {
        return Ok(vec![CertificateDer::from(bytes)]);
    }
    let archive = p12_keystore::Pkcs12Archive::from_pkcs12(&bytes, password)
        .map_err(|e| named(format!("not PEM, DER, or a PKCS#12 file this password opens ({e})")))?;
    let certs: Vec<_> =
        archive.certs.iter().map(|b| CertificateDer::from(b.cert.as_der().to_vec())).collect();
    if certs.is_empty() {
        return Err(named("no certificate in this PKCS#12 file".into()));
    }
    Ok(certs)
}
