"""An existing secrets folder is checked before use: loose permissions, an expired certificate or
one from another CA are refused with a message that names the file and the fix."""

from __future__ import annotations

import datetime as dt
import os
import shutil

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from drivers.errors import ConfigError
from drivers.link.security import SECRET_FILES, ensure_bench_secrets, ensure_cluster_certificate


@pytest.fixture
def folder(tmp_path):
    """A secrets folder as it is once the bench and a TLS campaign cluster have used it: every
    one of SECRET_FILES exists (cluster.key is issued on the cluster's first use)."""
    ensure_bench_secrets(tmp_path / "s")
    ensure_cluster_certificate(tmp_path / "s")
    return tmp_path / "s"


def test_fresh_folder_is_0700_with_0600_files_and_loads_again(folder):
    assert folder.stat().st_mode & 0o777 == 0o700
    for name in SECRET_FILES:
        assert (folder / name).stat().st_mode & 0o777 == 0o600, name
    assert ensure_bench_secrets(folder).folder == folder


@pytest.mark.parametrize("mode", [0o755, 0o750, 0o701, 0o770])
def test_a_folder_looser_than_0700_is_refused_with_chmod_700(folder, mode):
    os.chmod(folder, mode)
    with pytest.raises(ConfigError, match=rf"{mode:04o}.*chmod 700 {folder}"):
        ensure_bench_secrets(folder)


def test_an_existing_empty_folder_made_world_readable_is_refused(tmp_path):
    d = tmp_path / "pre"
    d.mkdir(mode=0o755)
    os.chmod(d, 0o755)
    with pytest.raises(ConfigError, match="chmod 700"):
        ensure_bench_secrets(d)
    assert not (d / "ca.key").exists()  # nothing generated into it


@pytest.mark.parametrize("name", SECRET_FILES)
@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604])
def test_a_key_or_password_file_looser_than_0600_is_refused_with_chmod_600(folder, name, mode):
    os.chmod(folder / name, mode)
    with pytest.raises(ConfigError, match=rf"{name}.*{mode:04o}.*chmod 600 {folder / name}"):
        ensure_bench_secrets(folder)


def _issue(folder, not_before, not_after):
    ca_key = serialization.load_pem_private_key((folder / "ca.key").read_bytes(), password=None)
    ca = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "vehicle")]))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(not_before)
        .not_valid_after(not_after)
        .sign(ca_key, hashes.SHA256())
    )
    (folder / "vehicle.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def test_an_expired_vehicle_certificate_is_refused_naming_it(folder):
    now = dt.datetime.now(dt.UTC)
    _issue(folder, now - dt.timedelta(days=30), now - dt.timedelta(days=1))
    with pytest.raises(ConfigError, match=rf"{folder / 'vehicle.pem'}: expired on .*re-issue"):
        ensure_bench_secrets(folder)


def test_a_not_yet_valid_certificate_is_refused_naming_it(folder):
    now = dt.datetime.now(dt.UTC)
    _issue(folder, now + dt.timedelta(days=2), now + dt.timedelta(days=30))
    with pytest.raises(ConfigError, match=rf"{folder / 'vehicle.pem'}: not valid before"):
        ensure_bench_secrets(folder)


def test_a_vehicle_certificate_from_another_ca_is_refused_naming_both(folder, tmp_path):
    other = ensure_bench_secrets(tmp_path / "other").folder
    for name in ("vehicle.pem", "vehicle.key"):
        shutil.copy(other / name, folder / name)
    with pytest.raises(ConfigError, match=rf"{folder / 'vehicle.pem'}: not issued by the CA {folder / 'ca.pem'}"):
        ensure_bench_secrets(folder)


def test_a_certificate_that_is_not_pem_is_refused_naming_it(folder):
    (folder / "ca.pem").write_bytes(b"not a certificate")
    with pytest.raises(ConfigError, match=rf"{folder / 'ca.pem'}: cannot read it"):
        ensure_bench_secrets(folder)
