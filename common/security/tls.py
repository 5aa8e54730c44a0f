"""TLS certificates for ``binpick up --tls`` and deployments across hosts (package ``cryptography``).

``generate_tls(dir, hosts)`` writes a fresh certificate authority (``ca.pem``) and the router's certificate
and key (``router.pem``, ``router.key``) for ``hosts`` (IP addresses and DNS names, e.g. 127.0.0.1 and
localhost on one machine; the routers' names in a deployment). The CA's private key is not kept: it signs once
and is dropped, so nothing on disk can mint another certificate; rotating makes a new CA. Every file is 0600 in
a 0700 directory. Clients trust ``ca.pem`` and check the router's name against the certificate.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
from pathlib import Path
from typing import NamedTuple

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from common.security.files import private_dir, write_private
from common.security.policy import ROUTER_CN

__all__ = ["DEFAULT_TLS_HOSTS", "ROUTER_CN", "TlsFiles", "generate_tls", "tls_files"]

DEFAULT_TLS_HOSTS = ("127.0.0.1", "localhost")
_VALID = dt.timedelta(days=365)


class TlsFiles(NamedTuple):
    ca: Path
    cert: Path
    key: Path


def tls_files(directory: str | Path) -> TlsFiles:
    d = Path(directory)
    return TlsFiles(d / "ca.pem", d / "router.pem", d / "router.key")


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "binpick"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _san(hosts: tuple[str, ...]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for h in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def generate_tls(directory: str | Path, hosts: tuple[str, ...] = DEFAULT_TLS_HOSTS) -> TlsFiles:
    """A new CA and a router certificate for ``hosts`` in ``directory`` (replacing what was there)."""
    if not hosts:
        raise ValueError("the router certificate needs at least one host name or address")
    d = private_dir(Path(directory))
    now = dt.datetime.now(dt.UTC) - dt.timedelta(minutes=5)  # tolerate small clock differences
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (x509.CertificateBuilder().subject_name(_name("binpick CA")).issuer_name(_name("binpick CA"))
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(now).not_valid_after(now + _VALID)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                       data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                       crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder().subject_name(_name(ROUTER_CN)).issuer_name(ca.subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now).not_valid_after(now + _VALID)
            .add_extension(_san(tuple(hosts)), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
            .sign(ca_key, hashes.SHA256()))
    files = tls_files(d)
    pem = serialization.Encoding.PEM
    write_private(files.ca, ca.public_bytes(pem))
    write_private(files.cert, cert.public_bytes(pem))
    write_private(files.key, key.private_bytes(pem, serialization.PrivateFormat.PKCS8,
                                               serialization.NoEncryption()))
    write_private(d / "hosts.json", json.dumps(list(hosts)).encode())
    return files
