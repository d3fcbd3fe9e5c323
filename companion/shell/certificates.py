"""A bench certificate authority: one CA and a certificate per identity, for mutual TLS on Zenoh.

Each identity's certificate carries its name as the common name, which is what Zenoh's access
control matches (``cert_common_names``): ``companion`` for the daemon, ``gcs`` for a commander,
``lidar`` for a sensor whose source is ``lidar``. Leaves are signed by the CA (Zenoh refuses a
self-signed client certificate) and name ``127.0.0.1`` and ``localhost`` as subject alternative
names, so a ``tls/127.0.0.1:PORT`` endpoint verifies. Keys are ECDSA P-256, written 0600. For a
real vehicle, use your organisation's CA; this is for a bench and for the tests (docs/security.md).
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from companion.errors import InputError

VALID_DAYS = 365
NAME_PATTERN = "letters, digits, '_', '.', '-'"


@dataclass(frozen=True)
class Identity:
    """Where one identity's files are."""

    name: str
    certificate: Path
    private_key: Path


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _check(name: str) -> None:
    if not name or len(name) > 64 or not all(c.isalnum() or c in "_.-" for c in name):
        raise InputError(f"identity {name!r}: use 1-64 of {NAME_PATTERN}")


def make_authority(folder: Path, names: list[str], ca_name: str = "companion-bench-ca") -> Path:
    """Write ``ca.pem`` (and ``ca.key``) and, for each name, ``NAME.pem`` and ``NAME.key`` into
    ``folder``; returns the CA certificate's path. Existing files are replaced."""
    for name in names:
        _check(name)
    folder.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (
        x509.CertificateBuilder()
        .subject_name(_name(ca_name))
        .issuer_name(_name(ca_name))
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .sign(ca_key, hashes.SHA256())
    )
    ca_path = folder / "ca.pem"
    ca_path.write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    _write_key(folder / "ca.key", ca_key)
    for name in names:
        key = ec.generate_private_key(ec.SECP256R1())
        leaf = (
            x509.CertificateBuilder()
            .subject_name(_name(name))
            .issuer_name(ca.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(
                x509.SubjectAlternativeName(
                    [
                        x509.DNSName("localhost"),
                        x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
                    ]
                ),
                critical=False,
            )
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
            .sign(ca_key, hashes.SHA256())
        )
        (folder / f"{name}.pem").write_bytes(leaf.public_bytes(serialization.Encoding.PEM))
        _write_key(folder / f"{name}.key", key)
    return ca_path


def identity(folder: Path, name: str) -> Identity:
    return Identity(name, folder / f"{name}.pem", folder / f"{name}.key")
