//! Certificates and TLS: the private CA, the station identities, and the rustls configs for
//! mutual TLS (docs/ARCHITECTURE.md#transport, docs/ARCHITECTURE.md#safety-in-one-place-each).
//!
//! # Trust model
//!
//! One private CA, made by [`keygen`], signs exactly two leaf certificates: the master's and
//! the slave's. Each station trusts only that CA, and requires the peer to present a leaf it
//! signed, valid now, for the right purpose:
//!
//! - the **slave** listens and *requires* a client certificate (rustls'
//!   `WebPkiClientVerifier`): the master's leaf, with the `clientAuth` extended key usage;
//! - the **master** connects and verifies the slave's leaf against the CA and against the
//!   server name it dialled (`serverAuth` extended key usage, a SAN matching the name).
//!
//! The extended key usage is *required*, not merely checked when present (webpki's rule):
//! a leaf without one is refused for either role, and a station whose own leaf lacks its
//! role's purpose does not start ([`purpose`](crate::purpose)).
//!
//! So a stolen master key cannot impersonate the slave, and a certificate from another CA, a
//! self-signed one or an expired one is refused during the handshake. The CA's own key is
//! never written to disk: adding or replacing a station means running [`keygen`] again and
//! deploying all three certificates (fine for a two-station system; it also means there is no
//! CA key lying around to steal).
//!
//! webpki does not accept a self-signed end-entity certificate as its own trust anchor
//! (docs/ARCHITECTURE.md#known-pitfalls), which is why even a test setup goes through a CA.
//!
//! # Files
//!
//! [`keygen`] writes PEM: `ca.pem` (the CA certificate), `master.pem` / `master.key` and
//! `slave.pem` / `slave.key` (leaf certificate; PKCS#8 ECDSA P-256 private key, mode 0600 on
//! Unix). [`TlsIdentity::load`] reads them back.

use crate::purpose::{check_role, PurposeError, RoleClientVerifier, RoleServerVerifier};
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};
use rustls::client::WebPkiServerVerifier;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use rustls::server::WebPkiClientVerifier;
use rustls::{ClientConfig, RootCertStore, ServerConfig};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, SystemTime};
use teleop_wire::message::Role;

/// The ALPN protocol both sides offer and require: `teleop/1`. A peer that does not speak it
/// fails the handshake (rustls refuses a QUIC connection without a common protocol).
pub const ALPN: &[u8] = b"teleop/1";

/// File name of the CA certificate that [`keygen`] writes.
pub const CA_CERT_FILE: &str = "ca.pem";

/// One day, the unit of certificate lifetimes.
const DAY: Duration = Duration::from_secs(24 * 60 * 60);

/// How far back `not_before` is set, so that a peer whose clock runs a little behind does
/// not see a freshly made certificate as "not yet valid": 1 hour.
pub const CLOCK_SKEW_ALLOWANCE: Duration = Duration::from_secs(60 * 60);

/// Why a certificate could not be made, written, read or turned into a TLS config. Every
/// variant names the file or the item concerned.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// rcgen refused to make or sign a certificate (e.g. an extra SAN that is not a valid DNS
    /// name or IP address).
    #[error("cannot generate {what}: {source}")]
    Generate {
        /// What was being made, e.g. `"the master certificate"`.
        what: String,
        /// rcgen's reason.
        #[source]
        source: rcgen::Error,
    },
    /// A file or directory could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// `"cannot read"`, `"cannot write"`, `"cannot create directory"`.
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// [`keygen`] found a file it would overwrite and [`KeygenOptions::overwrite`] is false.
    #[error("{path} already exists; refusing to overwrite it (remove it or allow overwrite)")]
    Exists {
        /// The existing file.
        path: PathBuf,
    },
    /// A file is not PEM of the expected kind, or holds none.
    #[error("{path}: no valid PEM {what} in it: {detail}")]
    Pem {
        /// The file (or `<memory>` for PEM given as text).
        path: PathBuf,
        /// `"certificate"` or `"private key"`.
        what: &'static str,
        /// What the PEM parser objected to.
        detail: String,
    },
    /// The CA file parsed as PEM but is not a usable trust anchor.
    #[error("{path}: not a usable CA certificate: {source}")]
    BadCa {
        /// The CA file.
        path: PathBuf,
        /// webpki's reason.
        #[source]
        source: rustls::Error,
    },
    /// The station's own leaf cannot serve its role: no extended key usage, or not the
    /// role's (`clientAuth` for the master, `serverAuth` for the slave).
    #[error("{path}: {source}")]
    Purpose {
        /// The certificate file (or `<memory>`).
        path: PathBuf,
        /// What is missing.
        #[source]
        source: PurposeError,
    },
    /// rustls refused the configuration: the key does not match the certificate, or a
    /// verifier could not be built from the CA.
    #[error("invalid TLS configuration for the {side}: {detail}")]
    Config {
        /// `"server (slave)"` or `"client (master)"`.
        side: &'static str,
        /// rustls' reason.
        detail: String,
    },
}

/// The name of a station's role, `master` or `slave`: a SAN of its certificate and the stem
/// of its file names.
const fn role_name(role: Role) -> &'static str {
    match role {
        Role::Master => "master",
        Role::Slave => "slave",
    }
}

/// The certificate file [`keygen`] writes for a role: `master.pem`, `slave.pem`.
pub fn cert_file_name(role: Role) -> String {
    format!("{}.pem", role_name(role))
}

/// The private-key file [`keygen`] writes for a role: `master.key`, `slave.key`.
pub fn key_file_name(role: Role) -> String {
    format!("{}.key", role_name(role))
}

/// What a role's certificate may be used for: the master is a TLS client, the slave a TLS
/// server, and neither certificate can stand in for the other.
const fn purpose(role: Role) -> ExtendedKeyUsagePurpose {
    match role {
        Role::Master => ExtendedKeyUsagePurpose::ClientAuth,
        Role::Slave => ExtendedKeyUsagePurpose::ServerAuth,
    }
}

/// A certificate's validity window, `[not_before, not_after]`, in wall-clock time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Validity {
    /// Not valid before this instant.
    pub not_before: SystemTime,
    /// Not valid after this instant.
    pub not_after: SystemTime,
}

impl Validity {
    /// Valid from [`CLOCK_SKEW_ALLOWANCE`] ago until `lifetime` from now.
    pub fn from_now(lifetime: Duration) -> Self {
        let now = SystemTime::now();
        Validity {
            not_before: now - CLOCK_SKEW_ALLOWANCE,
            not_after: now + lifetime,
        }
    }

    /// Valid from [`CLOCK_SKEW_ALLOWANCE`] ago for `days` days.
    pub fn days(days: u64) -> Self {
        Validity::from_now(DAY * u32::try_from(days).unwrap_or(u32::MAX))
    }

    /// Expired yesterday (valid from 2 days ago to 1 day ago): for tests of refusal.
    pub fn expired() -> Self {
        let now = SystemTime::now();
        Validity {
            not_before: now - 2 * DAY,
            not_after: now - DAY,
        }
    }
}

impl Default for Validity {
    /// One year (365 days) from now.
    fn default() -> Self {
        Validity::days(365)
    }
}

/// What [`keygen_with`] and [`Pki::generate`] make. The default: no extra SANs, one year
/// of validity for everything, no overwriting.
#[derive(Debug, Clone, Default)]
pub struct KeygenOptions {
    /// More subject alternative names for **both** leaves, beyond the defaults (`localhost`,
    /// `127.0.0.1`, `::1` and the role name): the hosts' DNS names or IP addresses in a
    /// deployment. Each must be a valid DNS name or an IP address.
    pub extra_sans: Vec<String>,
    /// The CA certificate's validity; default one year. Should cover the leaves'.
    pub ca_validity: Validity,
    /// The master certificate's validity; default one year. [`Validity::expired`] makes an
    /// expired certificate for refusal tests.
    pub master_validity: Validity,
    /// The slave certificate's validity; default one year.
    pub slave_validity: Validity,
    /// Whether [`keygen_with`] may replace existing files; default false, because a new CA
    /// silently invalidates every certificate deployed from the old one.
    pub overwrite: bool,
}

/// A leaf certificate and its private key, as PEM text.
#[derive(Clone)]
pub struct LeafPem {
    /// The certificate, PEM `CERTIFICATE`.
    pub cert_pem: String,
    /// The private key, PEM `PRIVATE KEY` (PKCS#8).
    pub key_pem: String,
}

impl fmt::Debug for LeafPem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LeafPem")
            .field("cert_pem", &self.cert_pem)
            .field("key_pem", &"<redacted>")
            .finish()
    }
}

/// A freshly made private CA with the master's and the slave's leaf, in memory (PEM text).
/// [`Pki::write`] puts it on disk; [`Pki::identity`] gives a station its [`TlsIdentity`]
/// without touching disk (tests).
#[derive(Debug, Clone)]
pub struct Pki {
    /// The CA certificate, PEM.
    pub ca_pem: String,
    /// The master's certificate and key.
    pub master: LeafPem,
    /// The slave's certificate and key.
    pub slave: LeafPem,
}

/// Where [`keygen`] wrote each file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeygenPaths {
    /// `ca.pem`.
    pub ca_cert: PathBuf,
    /// `master.pem`.
    pub master_cert: PathBuf,
    /// `master.key`.
    pub master_key: PathBuf,
    /// `slave.pem`.
    pub slave_cert: PathBuf,
    /// `slave.key`.
    pub slave_key: PathBuf,
}

/// Makes a private CA and the master's and slave's certificates, valid for one year, and
/// writes them as PEM into `out_dir` (created if missing): `ca.pem`, `master.pem`,
/// `master.key`, `slave.pem`, `slave.key`. Refuses to overwrite existing files.
pub fn keygen(out_dir: &Path) -> Result<KeygenPaths, TlsError> {
    keygen_with(out_dir, &KeygenOptions::default())
}

/// [`keygen`] with explicit options: extra SANs, validity, overwrite.
pub fn keygen_with(out_dir: &Path, options: &KeygenOptions) -> Result<KeygenPaths, TlsError> {
    Pki::generate(options)?.write(out_dir, options.overwrite)
}

impl Pki {
    /// Makes the CA (ECDSA P-256, path length 0: it can sign leaves only) and signs the two
    /// leaves (ECDSA P-256), with the options' SANs and validity. The CA key is dropped when
    /// this returns.
    pub fn generate(options: &KeygenOptions) -> Result<Pki, TlsError> {
        let ca_key = KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256).map_err(|source| {
            TlsError::Generate {
                what: "the CA key".into(),
                source,
            }
        })?;
        let mut ca_params = CertificateParams::default();
        // A name of its own (from its key, so effectively random): a peer from another
        // keygen run is then refused as "UnknownIssuer", not as a confusing "BadSignature"
        // from a same-named CA.
        let ca_id: String = ca_key.public_key_raw()[1..5]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        ca_params.distinguished_name = name(&format!("teleop private CA {ca_id}"));
        ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        ca_params.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::CrlSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        set_validity(&mut ca_params, options.ca_validity);
        let ca_cert = ca_params
            .self_signed(&ca_key)
            .map_err(|source| TlsError::Generate {
                what: "the CA certificate".into(),
                source,
            })?;
        let issuer = Issuer::new(ca_params, ca_key);
        let leaf = |role, validity| issue_leaf(&issuer, role, &options.extra_sans, validity);
        Ok(Pki {
            ca_pem: pem_encode("CERTIFICATE", ca_cert.der()),
            master: leaf(Role::Master, options.master_validity)?,
            slave: leaf(Role::Slave, options.slave_validity)?,
        })
    }

    /// The leaf of one role.
    pub fn leaf(&self, role: Role) -> &LeafPem {
        match role {
            Role::Master => &self.master,
            Role::Slave => &self.slave,
        }
    }

    /// The identity of one station, straight from memory.
    pub fn identity(&self, role: Role) -> Result<TlsIdentity, TlsError> {
        let leaf = self.leaf(role);
        TlsIdentity::from_pem(&leaf.cert_pem, &leaf.key_pem, &self.ca_pem)
    }

    /// Writes the five files into `out_dir` (created if missing). Private keys get mode 0600
    /// on Unix. Without `overwrite`, fails before writing anything if any file exists.
    pub fn write(&self, out_dir: &Path, overwrite: bool) -> Result<KeygenPaths, TlsError> {
        std::fs::create_dir_all(out_dir).map_err(|source| TlsError::Io {
            action: "cannot create directory",
            path: out_dir.to_owned(),
            source,
        })?;
        let paths = KeygenPaths {
            ca_cert: out_dir.join(CA_CERT_FILE),
            master_cert: out_dir.join(cert_file_name(Role::Master)),
            master_key: out_dir.join(key_file_name(Role::Master)),
            slave_cert: out_dir.join(cert_file_name(Role::Slave)),
            slave_key: out_dir.join(key_file_name(Role::Slave)),
        };
        let files = [
            (&paths.ca_cert, &self.ca_pem, false),
            (&paths.master_cert, &self.master.cert_pem, false),
            (&paths.master_key, &self.master.key_pem, true),
            (&paths.slave_cert, &self.slave.cert_pem, false),
            (&paths.slave_key, &self.slave.key_pem, true),
        ];
        if !overwrite {
            if let Some((path, _, _)) = files.iter().find(|(path, _, _)| path.exists()) {
                return Err(TlsError::Exists {
                    path: (*path).clone(),
                });
            }
        }
        for (path, pem, secret) in files {
            write_file(path, pem.as_bytes(), secret)?;
        }
        Ok(paths)
    }
}

fn name(common_name: &str) -> DistinguishedName {
    let mut dn = DistinguishedName::new();
    dn.push(DnType::OrganizationName, "teleop");
    dn.push(DnType::CommonName, common_name);
    dn
}

fn set_validity(params: &mut CertificateParams, validity: Validity) {
    params.not_before = validity.not_before.into();
    params.not_after = validity.not_after.into();
}

fn issue_leaf(
    issuer: &Issuer<'_, KeyPair>,
    role: Role,
    extra_sans: &[String],
    validity: Validity,
) -> Result<LeafPem, TlsError> {
    let what = || format!("the {role} certificate");
    let mut sans: Vec<String> = ["localhost", "127.0.0.1", "::1", role_name(role)]
        .into_iter()
        .map(String::from)
        .collect();
    sans.extend(extra_sans.iter().cloned());
    let mut params = CertificateParams::new(sans).map_err(|source| TlsError::Generate {
        what: what(),
        source,
    })?;
    params.distinguished_name = name(&format!("teleop {role}"));
    params.is_ca = IsCa::ExplicitNoCa;
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages = vec![purpose(role)];
    params.use_authority_key_identifier_extension = true;
    set_validity(&mut params, validity);
    let key = KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256).map_err(|source| {
        TlsError::Generate {
            what: format!("the {role} key"),
            source,
        }
    })?;
    let cert = params
        .signed_by(&key, issuer)
        .map_err(|source| TlsError::Generate {
            what: what(),
            source,
        })?;
    Ok(LeafPem {
        cert_pem: pem_encode("CERTIFICATE", cert.der()),
        key_pem: pem_encode("PRIVATE KEY", &key.serialize_der()),
    })
}

fn write_file(path: &Path, contents: &[u8], secret: bool) -> Result<(), TlsError> {
    let io_err = |source| TlsError::Io {
        action: "cannot write",
        path: path.to_owned(),
        source,
    };
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    #[cfg(not(unix))]
    let _ = secret;
    let mut file = options.open(path).map_err(io_err)?;
    // `mode` applies only to a new file: a key written over an old one gets 0600 too, before
    // a byte of it is written.
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(io_err)?;
    }
    file.write_all(contents).map_err(io_err)?;
    file.sync_all().map_err(io_err)
}

/// PEM (RFC 7468): base64 of the DER in 64-column lines between BEGIN/END labels. Written
/// here because rcgen's `pem` feature is off (see the workspace Cargo.toml); the loader
/// (rustls-pki-types) reads it back, which the tests check. Public for tests that write
/// certificates of their own.
pub fn pem_encode(label: &str, der: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut b64 = String::with_capacity(der.len().div_ceil(3) * 4);
    for chunk in der.chunks(3) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &b)| n | u32::from(b) << (16 - 8 * i));
        for i in 0..4 {
            if i <= chunk.len() {
                b64.push(char::from(ALPHABET[(n >> (18 - 6 * i) & 0x3f) as usize]));
            } else {
                b64.push('=');
            }
        }
    }
    let mut out = format!("-----BEGIN {label}-----\n");
    for line in b64.as_bytes().chunks(64) {
        // The alphabet is ASCII, so every chunk is valid UTF-8.
        out.push_str(std::str::from_utf8(line).expect("base64 is ASCII"));
        out.push('\n');
    }
    out.push_str(&format!("-----END {label}-----\n"));
    out
}

/// A station's credentials: its certificate chain and private key, and the CA it trusts
/// for its peer.
pub struct TlsIdentity {
    cert_chain: Vec<CertificateDer<'static>>,
    key: PrivateKeyDer<'static>,
    roots: Arc<RootCertStore>,
    /// Where the certificate came from, for errors.
    origin: PathBuf,
}

impl fmt::Debug for TlsIdentity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TlsIdentity")
            .field("cert_chain_len", &self.cert_chain.len())
            .field("key", &"<redacted>")
            .field("trust_anchors", &self.roots.len())
            .finish()
    }
}

impl Clone for TlsIdentity {
    fn clone(&self) -> Self {
        TlsIdentity {
            cert_chain: self.cert_chain.clone(),
            key: self.key.clone_key(),
            roots: Arc::clone(&self.roots),
            origin: self.origin.clone(),
        }
    }
}

impl TlsIdentity {
    /// A 32-byte secret derived from this station's private key (SHA-256 over a label and
    /// the key's DER): stable across restarts of the station, unguessable without the key.
    /// The slave keys its QUIC stateless resets with it, so that a master still talking to
    /// a crashed slave's connection is reset by the restarted slave at once instead of
    /// waiting for the idle timeout.
    pub(crate) fn derived_secret(&self, label: &[u8]) -> [u8; 32] {
        let mut ctx = ring::digest::Context::new(&ring::digest::SHA256);
        ctx.update(b"teleop/1 derived secret\0");
        ctx.update(label);
        ctx.update(&[0]);
        ctx.update(self.key.secret_der());
        let mut out = [0u8; 32];
        out.copy_from_slice(ctx.finish().as_ref());
        out
    }

    /// Reads a station's certificate (PEM, the leaf first, then any intermediates), its
    /// private key (PEM, PKCS#8, SEC1 or PKCS#1) and the CA certificate(s) it trusts (PEM).
    /// Errors name the file and what was wrong with it.
    pub fn load(cert_path: &Path, key_path: &Path, ca_path: &Path) -> Result<Self, TlsError> {
        let cert = read_file(cert_path)?;
        let key = read_file(key_path)?;
        let ca = read_file(ca_path)?;
        Self::parse((&cert, cert_path), (&key, key_path), (&ca, ca_path))
    }

    /// Loads the identity of `role` from a directory written by [`keygen`].
    pub fn load_dir(dir: &Path, role: Role) -> Result<Self, TlsError> {
        Self::load(
            &dir.join(cert_file_name(role)),
            &dir.join(key_file_name(role)),
            &dir.join(CA_CERT_FILE),
        )
    }

    /// The same as [`TlsIdentity::load`], from PEM text.
    pub fn from_pem(cert_pem: &str, key_pem: &str, ca_pem: &str) -> Result<Self, TlsError> {
        let memory = Path::new("<memory>");
        Self::parse(
            (cert_pem.as_bytes(), memory),
            (key_pem.as_bytes(), memory),
            (ca_pem.as_bytes(), memory),
        )
    }

    /// An identity from DER: the chain (leaf first), its key, and the trusted CA
    /// certificate(s). For callers that make certificates themselves (tests).
    pub fn from_der(
        cert_chain: Vec<CertificateDer<'static>>,
        key: PrivateKeyDer<'static>,
        ca_certs: &[CertificateDer<'static>],
    ) -> Result<Self, TlsError> {
        let memory = Path::new("<memory>");
        if cert_chain.is_empty() {
            return Err(TlsError::Pem {
                path: memory.to_owned(),
                what: "certificate",
                detail: "empty certificate chain".into(),
            });
        }
        Ok(TlsIdentity {
            cert_chain,
            key,
            roots: Arc::new(roots(ca_certs.iter().cloned(), memory)?),
            origin: memory.to_owned(),
        })
    }

    fn parse(
        (cert, cert_path): (&[u8], &Path),
        (key, key_path): (&[u8], &Path),
        (ca, ca_path): (&[u8], &Path),
    ) -> Result<Self, TlsError> {
        let cert_chain = certificates(cert, cert_path)?;
        let key = PrivateKeyDer::from_pem_slice(key).map_err(|e| TlsError::Pem {
            path: key_path.to_owned(),
            what: "private key",
            detail: e.to_string(),
        })?;
        Ok(TlsIdentity {
            cert_chain,
            key,
            roots: Arc::new(roots(certificates(ca, ca_path)?, ca_path)?),
            origin: cert_path.to_owned(),
        })
    }

    /// The leaf certificate, DER.
    pub fn certificate(&self) -> &CertificateDer<'static> {
        &self.cert_chain[0]
    }

    /// Checks that this identity's leaf carries the extended key usage of `role`.
    pub fn check_role(&self, role: Role) -> Result<(), TlsError> {
        check_role(self.certificate(), role).map_err(|source| TlsError::Purpose {
            path: self.origin.clone(),
            source,
        })
    }

    /// The rustls server config of a slave: TLS 1.3 only (QUIC), ring, ALPN `teleop/1`, and
    /// a client certificate signed by the CA, with the `clientAuth` extended key usage,
    /// required. This identity's own leaf must carry `serverAuth`.
    pub fn server_config(&self) -> Result<ServerConfig, TlsError> {
        let side = "server (slave)";
        let config_err = |e: &dyn fmt::Display| TlsError::Config {
            side,
            detail: e.to_string(),
        };
        self.check_role(Role::Slave)?;
        let provider = provider();
        let verifier =
            WebPkiClientVerifier::builder_with_provider(Arc::clone(&self.roots), provider.clone())
                .build()
                .map_err(|e| config_err(&e))?;
        let mut config = ServerConfig::builder_with_provider(provider)
            .with_protocol_versions(&[&rustls::version::TLS13])
            .map_err(|e| config_err(&e))?
            .with_client_cert_verifier(Arc::new(RoleClientVerifier::new(verifier)))
            .with_single_cert(self.cert_chain.clone(), self.key.clone_key())
            .map_err(|e| config_err(&e))?;
        config.alpn_protocols = vec![ALPN.to_vec()];
        Ok(config)
    }

    /// The rustls client config of a master: TLS 1.3 only, ring, ALPN `teleop/1`, the server
    /// verified against the CA (with the `serverAuth` extended key usage required), and this
    /// identity presented as the client certificate; its leaf must carry `clientAuth`.
    pub fn client_config(&self) -> Result<ClientConfig, TlsError> {
        let side = "client (master)";
        let config_err = |e: &dyn fmt::Display| TlsError::Config {
            side,
            detail: e.to_string(),
        };
        self.check_role(Role::Master)?;
        let provider = provider();
        let verifier =
            WebPkiServerVerifier::builder_with_provider(Arc::clone(&self.roots), provider.clone())
                .build()
                .map_err(|e| config_err(&e))?;
        let mut config = ClientConfig::builder_with_provider(provider)
            .with_protocol_versions(&[&rustls::version::TLS13])
            .map_err(|e| config_err(&e))?
            .dangerous()
            .with_custom_certificate_verifier(Arc::new(RoleServerVerifier::new(verifier)))
            .with_client_auth_cert(self.cert_chain.clone(), self.key.clone_key())
            .map_err(|e| config_err(&e))?;
        config.alpn_protocols = vec![ALPN.to_vec()];
        Ok(config)
    }
}

/// ring, explicitly, so that no process-wide default provider is needed (docs/ARCHITECTURE.md#known-pitfalls).
///
/// rustls 0.23.48 deprecates ring's provider because ring has no post-quantum key exchange
/// (X25519MLKEM768 needs aws-lc-rs). The design chooses ring (aws-lc-rs needs a C/CMake
/// toolchain, and both at once make rustls panic); the cost is that a recorded session could
/// be decrypted by a future quantum computer, acceptable for this research link. Switching is
/// a change to this function and the workspace features.
#[allow(deprecated)]
fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

fn read_file(path: &Path) -> Result<Vec<u8>, TlsError> {
    std::fs::read(path).map_err(|source| TlsError::Io {
        action: "cannot read",
        path: path.to_owned(),
        source,
    })
}

fn roots(
    ca_certs: impl IntoIterator<Item = CertificateDer<'static>>,
    ca_path: &Path,
) -> Result<RootCertStore, TlsError> {
    let mut roots = RootCertStore::empty();
    for ca_cert in ca_certs {
        roots.add(ca_cert).map_err(|source| TlsError::BadCa {
            path: ca_path.to_owned(),
            source,
        })?;
    }
    if roots.is_empty() {
        return Err(TlsError::Pem {
            path: ca_path.to_owned(),
            what: "certificate",
            detail: "no CA certificate given".into(),
        });
    }
    Ok(roots)
}

fn certificates(pem: &[u8], path: &Path) -> Result<Vec<CertificateDer<'static>>, TlsError> {
    let pem_err = |detail: String| TlsError::Pem {
        path: path.to_owned(),
        what: "certificate",
        detail,
    };
    let certs = CertificateDer::pem_slice_iter(pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| pem_err(e.to_string()))?;
    if certs.is_empty() {
        return Err(pem_err("no CERTIFICATE section found".into()));
    }
    Ok(certs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pem_encoding_matches_rfc_4648_vectors() {
        let body = |der: &[u8]| {
            let pem = pem_encode("X", der);
            pem.lines().nth(1).unwrap_or("").to_owned()
        };
        assert_eq!(body(b"f"), "Zg==");
        assert_eq!(body(b"fo"), "Zm8=");
        assert_eq!(body(b"foo"), "Zm9v");
        assert_eq!(body(b"foobar"), "Zm9vYmFy");
        // 48 bytes → exactly one 64-column line.
        let pem = pem_encode("CERTIFICATE", &[0xffu8; 49]);
        let lines: Vec<&str> = pem.lines().collect();
        assert_eq!(lines[1].len(), 64);
        assert_eq!(lines[2], "/w==");
        assert_eq!(lines.last(), Some(&"-----END CERTIFICATE-----"));
    }

    #[test]
    fn generated_pem_parses_back() {
        let pki = Pki::generate(&KeygenOptions::default()).unwrap();
        pki.identity(Role::Slave).unwrap().server_config().unwrap();
        pki.identity(Role::Master).unwrap().client_config().unwrap();
        for role in [Role::Master, Role::Slave] {
            assert_eq!(pki.identity(role).unwrap().cert_chain.len(), 1);
        }
        // Each leaf is for its role only.
        let err = pki
            .identity(Role::Master)
            .unwrap()
            .server_config()
            .unwrap_err();
        assert!(
            matches!(err, TlsError::Purpose { .. }) && err.to_string().contains("serverAuth"),
            "{err}"
        );
        let err = pki
            .identity(Role::Slave)
            .unwrap()
            .client_config()
            .unwrap_err();
        assert!(err.to_string().contains("clientAuth"), "{err}");
    }

    #[test]
    fn bad_extra_san_is_a_generate_error() {
        let options = KeygenOptions {
            extra_sans: vec!["caf\u{e9}.example".into()],
            ..KeygenOptions::default()
        };
        let err = Pki::generate(&options).unwrap_err();
        assert!(
            matches!(err, TlsError::Generate { ref what, .. } if what.contains("master")),
            "{err}"
        );
    }

    #[test]
    fn a_key_that_does_not_match_the_certificate_is_refused() {
        let pki = Pki::generate(&KeygenOptions::default()).unwrap();
        let id =
            TlsIdentity::from_pem(&pki.master.cert_pem, &pki.slave.key_pem, &pki.ca_pem).unwrap();
        let err = id.client_config().unwrap_err();
        assert!(matches!(err, TlsError::Config { .. }), "{err}");
    }
}
