"""The certificates of a deployment's mutual TLS: one stack CA, one key and certificate per identity.

Made with the ``openssl`` command line tool rather than the ``cryptography`` package: it is on every
host that runs Docker or kubectl (and in the image, as a dependency of ``ca-certificates``), so
``geonav secrets`` needs no new Python dependency for something it does once per deployment.
OpenSSL 1.1.1 or newer is enough (``x509 -req -extfile``).

Keys are ECDSA P-256 in PKCS#8 PEM, which rustls (Zenoh's TLS) reads. Every leaf certificate is
good for both ends of a link (``serverAuth``, ``clientAuth``): a router listens with its certificate
and dials other routers with it. The CA's key signs the leaves in a temporary directory and is then
deleted: nothing can mint another identity later, so adding one means running ``geonav secrets
--force`` again (every credential changes).
"""

from __future__ import annotations

import ipaddress
import secrets
import shutil
import subprocess
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from services.cli.stack_layout import StackError
from services.cli.stack_secrets import write_private

CA_NAME = "ca"
DEFAULT_DAYS = 825  # the longest validity some TLS clients accept for a leaf; CA the same
NAMESPACE = "geonav"  # deploy/k8s/base/namespace.yaml


@dataclass(frozen=True, slots=True)
class Identity:
    """One certificate: ``name`` is its common name and file stem; ``hosts`` its subjectAltNames."""

    name: str
    hosts: tuple[str, ...]


def service_hosts(service: str, extra: Iterable[str] = ()) -> tuple[str, ...]:
    """The names a compose service and a Kubernetes Service ``service`` are reached by."""
    k8s = [f"{service}.{NAMESPACE}", f"{service}.{NAMESPACE}.svc", f"{service}.{NAMESPACE}.svc.cluster.local"]
    return tuple(dict.fromkeys([service, *k8s, *extra]))


def _openssl(*args: str, stdin: bytes | None = None) -> bytes:
    exe = shutil.which("openssl")
    if exe is None:
        raise StackError("geonav secrets needs the openssl command line tool to make the TLS certificates")
    done = subprocess.run([exe, *args], input=stdin, capture_output=True, check=False)
    if done.returncode != 0:
        raise StackError(f"openssl {args[0]} failed: {done.stderr.decode(errors='replace').strip()}")
    return done.stdout


def _new_key(path: Path) -> None:
    write_private(path, _openssl("genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256").decode())


def _san(hosts: Iterable[str]) -> str:
    entries = []
    for host in hosts:
        try:
            entries.append(f"IP:{ipaddress.ip_address(host)}")
        except ValueError:
            entries.append(f"DNS:{host}")
    return ",".join(entries)


_CA_EXT = """\
[req]
distinguished_name = dn
prompt = no
[dn]
CN = GeoNav stack CA
[ca]
basicConstraints = critical,CA:TRUE,pathlen:0
keyUsage = critical,keyCertSign,cRLSign
subjectKeyIdentifier = hash
"""

_LEAF_EXT = """\
[leaf]
basicConstraints = critical,CA:FALSE
keyUsage = critical,digitalSignature
extendedKeyUsage = serverAuth,clientAuth
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid
subjectAltName = {san}
"""


def make_certificates(out: Path, identities: Iterable[Identity], *, days: int = DEFAULT_DAYS) -> list[Path]:
    """Write ``ca.pem`` and ``<name>.pem`` / ``<name>.key`` (0600) for each identity into ``out``."""
    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    out.chmod(0o700)
    written = [out / f"{CA_NAME}.pem"]
    with tempfile.TemporaryDirectory(prefix="geonav-ca-") as tmp:
        ca_key, conf = Path(tmp) / "ca.key", Path(tmp) / "ca.cnf"
        _new_key(ca_key)
        conf.write_text(_CA_EXT)
        ca_pem = _openssl(
            "req", "-x509", "-new", "-key", str(ca_key), "-config", str(conf), "-extensions", "ca",
            "-sha256", "-days", str(days),
        )  # fmt: skip
        write_private(written[0], ca_pem.decode())
        for ident in identities:
            key, ext = out / f"{ident.name}.key", Path(tmp) / f"{ident.name}.cnf"
            _new_key(key)
            ext.write_text(_LEAF_EXT.format(san=_san(ident.hosts or (ident.name,))))
            csr = _openssl("req", "-new", "-key", str(key), "-subj", f"/CN={ident.name}")
            pem = _openssl(
                "x509", "-req", "-CA", str(written[0]), "-CAkey", str(ca_key),
                "-set_serial", f"0x{secrets.token_hex(16)}", "-days", str(days), "-sha256",
                "-extfile", str(ext), "-extensions", "leaf",
                stdin=csr,
            )  # fmt: skip
            write_private(out / f"{ident.name}.pem", pem.decode())
            written += [out / f"{ident.name}.pem", key]
    return written
