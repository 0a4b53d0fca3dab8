//! What a role's certificate is for: its extended key usage (EKU), required, not assumed.
//!
//! The master is a TLS client and its leaf must carry `clientAuth` (1.3.6.1.5.5.7.3.2); the
//! slave is a TLS server and its leaf must carry `serverAuth` (1.3.6.1.5.5.7.3.1). webpki
//! checks the EKU only *if present* (RFC 5280 §4.2.1.12 lets a leaf without the extension
//! serve any purpose), so a leaf made without one — by hand, with another tool — would be
//! accepted for either role, and a stolen master key could then stand in for the slave. Here
//! the extension is required, on both sides of the handshake:
//!
//! - [`check_role`] on a station's *own* leaf when its TLS configuration is built (so a
//!   wrong certificate stops the station at start-up, naming the file and what is missing);
//! - [`RoleClientVerifier`] (the slave's check of the master) and [`RoleServerVerifier`]
//!   (the master's check of the slave) wrap rustls' webpki verifiers: the chain, the dates
//!   and the name are webpki's, then the role's EKU must be there.
//!
//! The EKU is read from the certificate's DER with a small walk over the X.509 structure
//! (RFC 5280 §4.1): rustls and webpki do not expose the extension.

use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
use rustls::pki_types::{CertificateDer, ServerName, UnixTime};
use rustls::server::danger::{ClientCertVerified, ClientCertVerifier};
use rustls::{CertificateError, DigitallySignedStruct, DistinguishedName, SignatureScheme};
use std::fmt;
use std::sync::Arc;
use teleop_wire::message::Role;

/// The DER body of the OID 2.5.29.37, extKeyUsage.
const OID_EXT_KEY_USAGE: &[u8] = &[0x55, 0x1d, 0x25];
/// 1.3.6.1.5.5.7.3.1, id-kp-serverAuth.
const OID_SERVER_AUTH: &[u8] = &[0x2b, 0x06, 0x01, 0x05, 0x05, 0x07, 0x03, 0x01];
/// 1.3.6.1.5.5.7.3.2, id-kp-clientAuth.
const OID_CLIENT_AUTH: &[u8] = &[0x2b, 0x06, 0x01, 0x05, 0x05, 0x07, 0x03, 0x02];

const TAG_SEQUENCE: u8 = 0x30;
const TAG_OID: u8 = 0x06;
const TAG_BOOLEAN: u8 = 0x01;
const TAG_OCTET_STRING: u8 = 0x04;
/// `[3] EXPLICIT` in a TBSCertificate: the extensions.
const TAG_EXTENSIONS: u8 = 0xa3;

/// The purpose a role's certificate must carry, by name and OID.
const fn required(role: Role) -> (&'static str, &'static str, &'static [u8]) {
    match role {
        Role::Master => ("clientAuth", "1.3.6.1.5.5.7.3.2", OID_CLIENT_AUTH),
        Role::Slave => ("serverAuth", "1.3.6.1.5.5.7.3.1", OID_SERVER_AUTH),
    }
}

/// Why a certificate cannot serve a role.
#[derive(Clone, PartialEq, Eq, thiserror::Error)]
pub enum PurposeError {
    /// The certificate has no extended-key-usage extension at all.
    #[error(
        "the {role}'s certificate carries no extended key usage; a {role} certificate must \
         carry {} ({})",
        required(*role).0,
        required(*role).1
    )]
    Missing {
        /// The role it was to serve.
        role: Role,
    },
    /// It has the extension, without the role's purpose.
    #[error(
        "the {role}'s certificate is not for {} ({}): its extended key usage lists {}",
        required(*role).0,
        required(*role).1,
        list(found)
    )]
    Wrong {
        /// The role it was to serve.
        role: Role,
        /// The purposes it lists, as dotted OIDs.
        found: Vec<String>,
    },
    /// The certificate's DER could not be walked to its extensions.
    #[error("the {role}'s certificate is not well-formed DER X.509: {detail}")]
    Malformed {
        /// The role it was to serve.
        role: Role,
        /// Where the walk stopped.
        detail: &'static str,
    },
}

/// rustls shows a custom certificate error by its `Debug` form: make that the message.
impl fmt::Debug for PurposeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

fn list(found: &[String]) -> String {
    if found.is_empty() {
        "nothing".into()
    } else {
        found.join(", ")
    }
}

/// Checks that the leaf `cert` (DER) carries the extended key usage of `role`.
pub fn check_role(cert: &[u8], role: Role) -> Result<(), PurposeError> {
    let malformed = |detail| PurposeError::Malformed { role, detail };
    match extended_key_usages(cert).map_err(malformed)? {
        None => Err(PurposeError::Missing { role }),
        Some(oids) if oids.contains(&required(role).2) => Ok(()),
        Some(oids) => Err(PurposeError::Wrong {
            role,
            found: oids.iter().map(|oid| dotted(oid)).collect(),
        }),
    }
}

/// The OIDs (DER bodies) of a certificate's extended-key-usage extension; `None` if it has
/// none.
fn extended_key_usages(cert: &[u8]) -> Result<Option<Vec<&[u8]>>, &'static str> {
    let (certificate, _) = expect(cert, TAG_SEQUENCE, "no Certificate SEQUENCE")?;
    let (mut tbs, _) = expect(certificate, TAG_SEQUENCE, "no TBSCertificate SEQUENCE")?;
    // version, serial, signature, issuer, validity, subject, key, [1], [2]: skipped until
    // the extensions, which come last when present.
    let extensions = loop {
        if tbs.is_empty() {
            return Ok(None);
        }
        let (tag, body, rest) = tlv(tbs).ok_or("truncated TBSCertificate")?;
        tbs = rest;
        if tag == TAG_EXTENSIONS {
            break body;
        }
    };
    let (mut extensions, _) = expect(extensions, TAG_SEQUENCE, "no Extensions SEQUENCE")?;
    while !extensions.is_empty() {
        let (extension, rest) = expect(extensions, TAG_SEQUENCE, "no Extension SEQUENCE")?;
        extensions = rest;
        let (id, mut fields) = expect(extension, TAG_OID, "no extension OID")?;
        if id != OID_EXT_KEY_USAGE {
            continue;
        }
        if fields.first() == Some(&TAG_BOOLEAN) {
            fields = tlv(fields).ok_or("truncated critical flag")?.2;
        }
        let (value, _) = expect(fields, TAG_OCTET_STRING, "no extension value")?;
        let (mut purposes, _) = expect(value, TAG_SEQUENCE, "no KeyPurposeId SEQUENCE")?;
        let mut oids = Vec::new();
        while !purposes.is_empty() {
            let (oid, rest) = expect(purposes, TAG_OID, "a KeyPurposeId that is not an OID")?;
            oids.push(oid);
            purposes = rest;
        }
        return Ok(Some(oids));
    }
    Ok(None)
}

/// One DER element: its tag, its contents, and what follows it.
fn tlv(input: &[u8]) -> Option<(u8, &[u8], &[u8])> {
    let (&tag, rest) = input.split_first()?;
    let (&first, rest) = rest.split_first()?;
    let (len, rest) = if first < 0x80 {
        (usize::from(first), rest)
    } else {
        let n = usize::from(first & 0x7f);
        if n == 0 || n > 4 || rest.len() < n {
            return None;
        }
        let len = rest[..n]
            .iter()
            .fold(0usize, |len, &b| len << 8 | usize::from(b));
        (len, &rest[n..])
    };
    (rest.len() >= len).then(|| (tag, &rest[..len], &rest[len..]))
}

/// The next element, which must have tag `tag`: its contents and what follows.
fn expect<'a>(
    input: &'a [u8],
    tag: u8,
    what: &'static str,
) -> Result<(&'a [u8], &'a [u8]), &'static str> {
    match tlv(input) {
        Some((t, body, rest)) if t == tag => Ok((body, rest)),
        _ => Err(what),
    }
}

/// An OID's DER body as dotted decimal (X.690 §8.19).
fn dotted(oid: &[u8]) -> String {
    let mut arcs: Vec<u64> = Vec::new();
    let mut value = 0u64;
    for &b in oid {
        value = value << 7 | u64::from(b & 0x7f);
        if b & 0x80 == 0 {
            if arcs.is_empty() {
                let first = (value / 40).min(2);
                arcs.extend([first, value - 40 * first]);
            } else {
                arcs.push(value);
            }
            value = 0;
        }
    }
    arcs.iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(".")
}

fn refusal(e: PurposeError) -> rustls::Error {
    rustls::Error::InvalidCertificate(CertificateError::Other(rustls::OtherError(Arc::new(e))))
}

/// The handshake-signature checks, webpki's alone: delegated to `self.inner` by both
/// verifiers (the two rustls traits declare them alike).
macro_rules! delegate_signature_checks {
    () => {
        fn verify_tls12_signature(
            &self,
            message: &[u8],
            cert: &CertificateDer<'_>,
            dss: &DigitallySignedStruct,
        ) -> Result<HandshakeSignatureValid, rustls::Error> {
            self.inner.verify_tls12_signature(message, cert, dss)
        }

        fn verify_tls13_signature(
            &self,
            message: &[u8],
            cert: &CertificateDer<'_>,
            dss: &DigitallySignedStruct,
        ) -> Result<HandshakeSignatureValid, rustls::Error> {
            self.inner.verify_tls13_signature(message, cert, dss)
        }

        fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
            self.inner.supported_verify_schemes()
        }
    };
}

/// The slave's verifier of the master: webpki's (our CA, valid now, `clientAuth` if any
/// EKU), then the `clientAuth` EKU required.
#[derive(Debug)]
pub struct RoleClientVerifier {
    inner: Arc<dyn ClientCertVerifier>,
}

impl RoleClientVerifier {
    /// Wraps `inner`, which verifies the chain.
    pub fn new(inner: Arc<dyn ClientCertVerifier>) -> Self {
        RoleClientVerifier { inner }
    }
}

impl ClientCertVerifier for RoleClientVerifier {
    fn offer_client_auth(&self) -> bool {
        self.inner.offer_client_auth()
    }

    fn client_auth_mandatory(&self) -> bool {
        self.inner.client_auth_mandatory()
    }

    fn root_hint_subjects(&self) -> &[DistinguishedName] {
        self.inner.root_hint_subjects()
    }

    fn verify_client_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        intermediates: &[CertificateDer<'_>],
        now: UnixTime,
    ) -> Result<ClientCertVerified, rustls::Error> {
        let verified = self
            .inner
            .verify_client_cert(end_entity, intermediates, now)?;
        check_role(end_entity, Role::Master).map_err(refusal)?;
        Ok(verified)
    }

    delegate_signature_checks!();
}

/// The master's verifier of the slave: webpki's (our CA, valid now, the dialled name,
/// `serverAuth` if any EKU), then the `serverAuth` EKU required.
#[derive(Debug)]
pub struct RoleServerVerifier {
    inner: Arc<dyn ServerCertVerifier>,
}

impl RoleServerVerifier {
    /// Wraps `inner`, which verifies the chain and the name.
    pub fn new(inner: Arc<dyn ServerCertVerifier>) -> Self {
        RoleServerVerifier { inner }
    }
}

impl ServerCertVerifier for RoleServerVerifier {
    fn verify_server_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        intermediates: &[CertificateDer<'_>],
        server_name: &ServerName<'_>,
        ocsp_response: &[u8],
        now: UnixTime,
    ) -> Result<ServerCertVerified, rustls::Error> {
        let verified = self.inner.verify_server_cert(
            end_entity,
            intermediates,
            server_name,
            ocsp_response,
            now,
        )?;
        check_role(end_entity, Role::Slave).map_err(refusal)?;
        Ok(verified)
    }

    delegate_signature_checks!();

    fn root_hint_subjects(&self) -> Option<&[DistinguishedName]> {
        self.inner.root_hint_subjects()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcgen::{CertificateParams, ExtendedKeyUsagePurpose, KeyPair};

    fn leaf(ekus: Vec<ExtendedKeyUsagePurpose>) -> Vec<u8> {
        let key = KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256).unwrap();
        let mut params = CertificateParams::new(vec!["master".to_owned()]).unwrap();
        params.extended_key_usages = ekus;
        params.self_signed(&key).unwrap().der().to_vec()
    }

    #[test]
    fn the_role_eku_is_required_and_a_missing_one_is_named() {
        use ExtendedKeyUsagePurpose::{ClientAuth, CodeSigning, ServerAuth};
        let client = leaf(vec![ClientAuth]);
        let server = leaf(vec![ServerAuth]);
        let both = leaf(vec![ServerAuth, ClientAuth]);
        let none = leaf(vec![]);
        assert_eq!(check_role(&client, Role::Master), Ok(()));
        assert_eq!(check_role(&server, Role::Slave), Ok(()));
        assert_eq!(check_role(&both, Role::Master), Ok(()));
        assert_eq!(check_role(&both, Role::Slave), Ok(()));
        assert_eq!(
            check_role(&client, Role::Slave),
            Err(PurposeError::Wrong {
                role: Role::Slave,
                found: vec!["1.3.6.1.5.5.7.3.2".into()]
            })
        );
        for role in [Role::Master, Role::Slave] {
            assert_eq!(check_role(&none, role), Err(PurposeError::Missing { role }));
        }
        let e = check_role(&none, Role::Master).unwrap_err().to_string();
        assert_eq!(
            e,
            "the master's certificate carries no extended key usage; a master certificate \
             must carry clientAuth (1.3.6.1.5.5.7.3.2)"
        );
        let signing = check_role(&leaf(vec![CodeSigning]), Role::Master).unwrap_err();
        assert!(
            signing.to_string().ends_with("lists 1.3.6.1.5.5.7.3.3"),
            "{signing}"
        );
    }

    #[test]
    fn garbage_is_malformed_not_a_panic() {
        let good = leaf(vec![ExtendedKeyUsagePurpose::ClientAuth]);
        for cut in [0, 1, 2, 10, good.len() / 2, good.len() - 1] {
            // A truncated certificate: the outer length runs past the end.
            assert!(matches!(
                check_role(&good[..cut], Role::Master),
                Err(PurposeError::Malformed { .. })
            ));
        }
        assert!(matches!(
            check_role(b"\x04\x01x", Role::Slave),
            Err(PurposeError::Malformed { .. })
        ));
        assert_eq!(dotted(OID_EXT_KEY_USAGE), "2.5.29.37");
    }
}
