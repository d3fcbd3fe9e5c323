"""``companion service install``: what it writes, from the config it reads (under a scratch root;
``tests/test_systemd.py`` runs it for real under systemd)."""

from __future__ import annotations

import grp
import os
from pathlib import Path

import pytest

from companion.cli import main
from companion.shell.config import CompanionConfig, load
from companion.shell.install import Layout, credentials_grant, serial_grant, unit_for
from tests.conftest import REPO
from tests.processes import COMPANION

pytestmark = pytest.mark.own_clock


COMMAND = Path(COMPANION)


def install(root: Path, *extra: str) -> int:
    return main(["service", "install", "--root", str(root), *extra])


def test_install_writes_the_unit_for_this_venv_the_default_config_and_the_command_link(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert install(tmp_path) == 0
    layout = Layout(tmp_path)
    unit = layout.unit.read_text()
    assert f"ExecStart={COMMAND} run --config /etc/companion/companion.toml\n" in unit
    assert unit == unit_for(COMMAND, Path("/etc/companion/companion.toml"))
    assert load(tmp_path / "etc/companion/companion.toml", environ={}) == CompanionConfig()
    assert os.readlink(layout.command_link) == str(COMMAND)
    assert not layout.drop_ins.exists()  # UDP and no secrets: nothing to grant
    assert "systemctl daemon-reload && systemctl enable --now companion" in capsys.readouterr().out


def test_an_existing_config_is_checked_and_kept_a_bad_one_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "etc/companion/companion.toml"
    config.parent.mkdir(parents=True)
    config.write_text('[vehicle]\nid = "drone7"\n')
    assert install(tmp_path) == 0
    assert config.read_text() == '[vehicle]\nid = "drone7"\n'
    config.write_text("[control]\nrate_hz = -5\n")
    assert install(tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("companion: error:")
    assert "rate_hz" in err
    assert len(err.splitlines()) == 1


def test_a_serial_autopilot_gets_exactly_its_device_and_its_group(tmp_path: Path) -> None:
    config = tmp_path / "etc/companion/companion.toml"
    config.parent.mkdir(parents=True)
    config.write_text('[mavlink]\nurl = "serial:///dev/ttyAMA0:921600"\n')
    assert install(tmp_path) == 0
    grant = (Layout(tmp_path).drop_ins / "serial.conf").read_text()
    assert "DeviceAllow=/dev/ttyAMA0 rw\n" in grant
    assert "SupplementaryGroups=dialout\n" in grant  # not plugged in: Debian's serial group
    assert grant.count("DeviceAllow=") == 1
    config.write_text('[mavlink]\nurl = "udpin://127.0.0.1:14540"\n')
    assert install(tmp_path) == 0
    assert not (Layout(tmp_path).drop_ins / "serial.conf").exists()  # the grant goes with it


def test_a_device_present_is_granted_with_the_group_that_owns_it(tmp_path: Path) -> None:
    device = tmp_path / "dev/ttyX"
    device.parent.mkdir()
    device.touch()
    grant = serial_grant("serial:///dev/ttyX:57600", Layout(tmp_path))
    assert grant is not None
    assert f"SupplementaryGroups={grp.getgrgid(device.stat().st_gid).gr_name}\n" in grant
    assert serial_grant("udpin://127.0.0.1:14540") is None


def test_secrets_are_handed_over_as_credentials_and_read_from_them(tmp_path: Path) -> None:
    secrets = tmp_path / "secrets"
    secrets.mkdir()
    for name in ("ca.pem", "companion.pem", "companion.key"):
        (secrets / name).write_text(name)
    config_file = tmp_path / "companion.toml"
    config_file.write_text(
        "[zenoh]\n"
        'listen = ["tls/127.0.0.1:7448"]\n'
        f'tls_root_ca = "{secrets / "ca.pem"}"\n'
        f'tls_certificate = "{secrets / "companion.pem"}"\n'
        f'tls_private_key = "{secrets / "companion.key"}"\n'
        '[ingest]\nsources = ["lidar"]\n[command]\ncommanders = ["gcs"]\n'
    )
    grant = credentials_grant(load(config_file, environ={}))
    assert grant is not None
    assert f"LoadCredential=companion.key:{secrets / 'companion.key'}\n" in grant
    assert grant.count("LoadCredential=") == 3
    # Under systemd the daemon reads the copies in $CREDENTIALS_DIRECTORY, by file name.
    credentials = tmp_path / "credentials"
    credentials.mkdir()
    for name in ("ca.pem", "companion.pem", "companion.key"):
        (credentials / name).write_text("copy of " + name)
    seen = load(config_file, environ={"CREDENTIALS_DIRECTORY": str(credentials)}).zenoh
    assert seen.tls_private_key == credentials / "companion.key"
    assert seen.tls_root_ca == credentials / "ca.pem"


def test_uninstall_removes_what_install_wrote_and_keeps_the_config(tmp_path: Path) -> None:
    config = tmp_path / "etc/companion/companion.toml"
    config.parent.mkdir(parents=True)
    config.write_text('[mavlink]\nurl = "serial:///dev/ttyAMA0:921600"\n')
    assert install(tmp_path) == 0
    assert main(["service", "uninstall", "--root", str(tmp_path)]) == 0
    layout = Layout(tmp_path)
    assert not layout.unit.exists()
    assert not layout.drop_ins.exists()
    assert not layout.command_link.is_symlink()
    assert config.exists()


def test_the_packaged_unit_is_the_repository_unit() -> None:
    from companion.shell.install import shipped_unit

    assert shipped_unit() == (REPO / "systemd/companion.service").read_text()
