"""Bench secrets: a CA, the vehicle's TLS certificate, the campaign cluster's, and random usrpwd
passwords.

Generated on first use into a git-ignored folder (``secrets/`` at the repo
root by default, or any path given) and reused afterwards; nothing here is
ever committed.  Files (all mode 0600 in a 0700 folder):

- ``ca.pem`` / ``ca.key``: the bench CA (the key is kept only to re-issue).
- ``vehicle.pem`` / ``vehicle.key``: the vehicle's listening certificate, for
  ``localhost`` and ``127.0.0.1`` (plus any extra names asked for).
- ``cluster.pem`` / ``cluster.key``: the Dask campaign cluster's own certificate (scheduler,
  workers and client of a ``tls://`` cluster; ``ensure_cluster_certificate``), issued on first
  use by the same CA; never the vehicle's.
- ``passwords.json``: ``{user: password}`` for vehicle, station, viewer and world (the bench's
  fault relay; a folder from before it gets the missing user added).
- ``usrpwd.txt``: ``user:password`` lines, Zenoh's usrpwd dictionary file (the vehicle's).
- ``world-usrpwd.txt``: the world user's line only: the dictionary of the bench recorder's
  truth endpoint, where only the world may connect (``recorder()``).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import secrets as pysecrets
import stat
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from drivers.errors import ConfigError
from drivers.link.config import LinkSecurity, Role

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "secrets"
USERS: tuple[str, ...] = ("vehicle", "station", "viewer", "world")
VALID_DAYS = 365


@dataclass(frozen=True)
class BenchSecrets:
    """Paths and passwords of one secrets folder."""

    folder: Path
    ca_cert: Path
    vehicle_cert: Path
    vehicle_key: Path
    dictionary_file: Path
    passwords: dict[str, str]
    world_dictionary_file: Path | None = None

    def for_role(self, role: Role, user: str | None = None, password: str | None = None) -> LinkSecurity:
        """The LinkSecurity of ``role`` (user defaults to the role's name)."""
        user = user or role
        if password is None:
            try:
                password = self.passwords[user]
            except KeyError:
                raise ConfigError(
                    f"{self.folder / 'passwords.json'}: expected a password for user {user!r}, "
                    f"found users {sorted(self.passwords)}"
                ) from None
        if role == "vehicle":
            return LinkSecurity(
                user=user,
                password=password,
                ca_cert=self.ca_cert,
                cert=self.vehicle_cert,
                key=self.vehicle_key,
                dictionary_file=self.dictionary_file,
            )
        # connecting roles get their own credentials only, never the dictionary of all passwords
        return LinkSecurity(user=user, password=password, ca_cert=self.ca_cert)

    def world(self) -> LinkSecurity:
        """The world process's identity (user ``world``): its fault relay session to the vehicle
        (the vehicle's ACL lets it answer ``snorkel/<id>/world/fault`` only) and its truth session
        to the bench recorder."""
        return self.for_role("viewer", user="world")

    def recorder(self) -> LinkSecurity:
        """The bench recorder's session: the station's identity towards the vehicle, and on its own
        (bench-side) truth endpoint it accepts the world user only."""
        sec = self.for_role("station")
        if self.world_dictionary_file is None:
            return sec
        return LinkSecurity(
            user=sec.user, password=sec.password, ca_cert=sec.ca_cert, dictionary_file=self.world_dictionary_file
        )


def ensure_bench_secrets(folder: Path | str | None = None, extra_names: tuple[str, ...] = ()) -> BenchSecrets:
    """Load the secrets in ``folder``, generating whatever is missing.

    What exists already is checked before it is used: the folder must be owner-only (0700) and
    every secret file in it 0600 or stricter (``check_private``), and the certificates must be
    within their validity and the vehicle's issued by the folder's CA (``check_certificates``).
    """
    folder = Path(folder) if folder is not None else DEFAULT_DIR
    if folder.exists():
        check_private(folder)
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    ca_cert, ca_key_path = folder / "ca.pem", folder / "ca.key"
    veh_cert, veh_key = folder / "vehicle.pem", folder / "vehicle.key"
    if ca_cert.exists() and veh_cert.exists():
        check_certificates(ca_cert, veh_cert)
    if not (ca_cert.exists() and ca_key_path.exists()):
        key = ec.generate_private_key(ec.SECP256R1())
        name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "snorkel-hil bench CA")])
        cert = (
            _builder(name, name, key.public_key())
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(False, False, False, False, False, True, True, False, False), critical=True)
            .sign(key, hashes.SHA256())
        )
        _write(ca_key_path, _key_pem(key))
        _write(ca_cert, cert.public_bytes(serialization.Encoding.PEM))
        for stale in (veh_cert, veh_key, folder / "cluster.pem", folder / "cluster.key"):
            stale.unlink(missing_ok=True)
    if not (veh_cert.exists() and veh_key.exists()):
        _issue(ca_cert, ca_key_path, "vehicle", veh_cert, veh_key, extra_names)
    pw_path = folder / "passwords.json"
    passwords: dict[str, str] = {}
    if pw_path.exists():
        try:
            passwords = json.loads(pw_path.read_text())
        except json.JSONDecodeError as err:
            raise ConfigError(
                f"{pw_path}: expected a JSON object of user: password, but it is not JSON ({err})"
            ) from err
    if any(u not in passwords for u in USERS):
        for u in USERS:
            passwords.setdefault(u, pysecrets.token_urlsafe(18))
        _write(pw_path, json.dumps(passwords, indent=1).encode())
    dictionary = folder / "usrpwd.txt"
    _write_if_changed(dictionary, "".join(f"{u}:{p}\n" for u, p in passwords.items()).encode())
    world_dictionary = folder / "world-usrpwd.txt"
    _write_if_changed(world_dictionary, f"world:{passwords['world']}\n".encode())
    return BenchSecrets(folder, ca_cert, veh_cert, veh_key, dictionary, passwords, world_dictionary)


def _issue(
    ca_cert: Path, ca_key_path: Path, common_name: str, cert_path: Path, key_path: Path, extra_names: tuple[str, ...]
) -> None:
    """A certificate for ``common_name`` issued by the folder's CA, for ``localhost``,
    ``127.0.0.1`` and ``extra_names``, for TLS servers and clients."""
    ca_key = serialization.load_pem_private_key(ca_key_path.read_bytes(), password=None)
    ca = x509.load_pem_x509_certificate(ca_cert.read_bytes())
    key = ec.generate_private_key(ec.SECP256R1())
    alt: list[x509.GeneralName] = [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
    for n in extra_names:
        try:
            alt.append(x509.IPAddress(ipaddress.ip_address(n)))
        except ValueError:
            alt.append(x509.DNSName(n))
    cert = (
        _builder(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)]), ca.subject, key.public_key())
        .add_extension(x509.SubjectAlternativeName(alt), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())  # type: ignore[arg-type]
    )
    _write(key_path, _key_pem(key))
    _write(cert_path, cert.public_bytes(serialization.Encoding.PEM))


CLUSTER_NAME = "snorkel-hil campaign cluster"


@dataclass(frozen=True)
class ClusterCertificate:
    """The TLS files of a Dask campaign cluster (``dask scheduler/worker --tls-*`` and the client)."""

    ca_cert: Path
    cert: Path
    key: Path


def ensure_cluster_certificate(
    folder: Path | str | None = None, extra_names: tuple[str, ...] = ()
) -> ClusterCertificate:
    """The campaign cluster's own certificate (``cluster.pem`` / ``cluster.key``, CN
    CLUSTER_NAME), issued by the bench CA of ``folder`` on first use and checked like the
    vehicle's afterwards: a cluster node holds no key the vehicle's link accepts as the vehicle."""
    s = ensure_bench_secrets(folder)
    cert, key = s.folder / "cluster.pem", s.folder / "cluster.key"
    if cert.exists() and key.exists():
        check_certificates(s.ca_cert, cert)
    else:
        _issue(s.ca_cert, s.folder / "ca.key", CLUSTER_NAME, cert, key, extra_names)
    return ClusterCertificate(s.ca_cert, cert, key)


#: Files of a secrets folder that must be owner-only (keys, passwords, password dictionaries).
SECRET_FILES: tuple[str, ...] = (
    "ca.key",
    "vehicle.key",
    "cluster.key",
    "passwords.json",
    "usrpwd.txt",
    "world-usrpwd.txt",
)


def check_private(folder: Path) -> None:
    """Refuse ``folder`` if group or others may read, write or enter it (looser than 0700), or if
    any of its SECRET_FILES is looser than 0600; the message gives the command that fixes it."""
    try:
        mode = folder.stat().st_mode
    except OSError as err:
        raise ConfigError(f"secrets folder {folder}: cannot stat it ({err})") from err
    if not stat.S_ISDIR(mode):
        raise ConfigError(f"secrets folder {folder}: expected a directory, but it is not one")
    if mode & 0o077:
        raise ConfigError(
            f"secrets folder {folder}: expected owner-only permissions 0700, but found "
            f"{stat.S_IMODE(mode):04o}; fix: chmod 700 {folder}"
        )
    for name in SECRET_FILES:
        path = folder / name
        try:
            fmode = path.stat().st_mode
        except FileNotFoundError:
            continue
        if fmode & 0o077:
            raise ConfigError(
                f"secret file {path}: expected owner-only permissions 0600, but found "
                f"{stat.S_IMODE(fmode):04o}; fix: chmod 600 {path}"
            )


def check_certificates(ca_path: Path, cert_path: Path, now: dt.datetime | None = None) -> None:
    """Refuse a CA or vehicle certificate outside its validity period, or a vehicle certificate
    not issued (signed) by this folder's CA; the message names the file and the fix."""
    now = now or dt.datetime.now(dt.UTC)
    certs = {}
    for path in (ca_path, cert_path):
        try:
            certs[path] = x509.load_pem_x509_certificate(path.read_bytes())
        except (OSError, ValueError) as err:
            raise ConfigError(f"certificate {path}: cannot read it as a PEM certificate ({err})") from err
    fix = {
        ca_path: f"delete {ca_path.parent} (or ca.pem, ca.key, vehicle.pem, vehicle.key) to issue a new CA",
        cert_path: f"delete {cert_path} and {cert_path.with_suffix('.key')} to re-issue it from the CA",
    }
    for path, cert in certs.items():
        if now > cert.not_valid_after_utc:
            raise ConfigError(
                f"certificate {path}: expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC; fix: {fix[path]}"
            )
        if now < cert.not_valid_before_utc:
            raise ConfigError(
                f"certificate {path}: not valid before {cert.not_valid_before_utc:%Y-%m-%d %H:%M} "
                f"UTC (clock or certificate wrong); fix: {fix[path]}"
            )
    ca, cert = certs[ca_path], certs[cert_path]
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature) as err:
        raise ConfigError(
            f"certificate {cert_path}: not issued by the CA {ca_path} ({ca.subject.rfc4514_string()}): "
            f"{err or 'bad signature'}; fix: {fix[cert_path]}"
        ) from err


def _builder(subject: x509.Name, issuer: x509.Name, public_key: ec.EllipticCurvePublicKey) -> x509.CertificateBuilder:
    now = dt.datetime.now(dt.UTC)
    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
    )


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def _write_if_changed(path: Path, data: bytes) -> None:
    # several bench processes load the folder at once while Zenoh reads these files: never
    # truncate a file in place that is already right, and replace it whole when it is not
    try:
        if path.read_bytes() == data:
            return
    except OSError:
        pass
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    _write(tmp, data)
    os.replace(tmp, path)


def _write(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
