"""A real systemd as PID 1 of its own PID and mount namespace, for testing the installed service.

As ``SYSTEMD.md`` in the design notes measured it: ``unshare`` a PID and mount namespace, give it
private ``/tmp`` and ``/var/tmp`` (systemd's boot empties ``/tmp``) and a cgroup2 hierarchy, and
exec ``/lib/systemd/systemd --system``, booted to ``basic.target`` only (the image's own
services, a database among them, stay off: they would meet another run's). It shares the host's
network, so the service reaches the simulator on 127.0.0.1. On top, every directory an
installation writes (``/etc``, ``/opt``, ``/usr/local``, ``/var/lib``, ``/var/cache``) is an
overlay whose upper layer is this test's folder: the install is real inside, the host's files are
never touched, and two runs on one machine never meet. The test's folder is seen inside at
``/mnt`` (so its ``work`` folder at ``/mnt/work``).
"""

from __future__ import annotations

import contextlib
import os
import shlex
import shutil
import signal
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

OVERLAID = ("/etc", "/opt", "/usr/local", "/var/lib", "/var/cache")
INSIDE = Path("/mnt/work")
"""Where the test's folder is seen inside the machine."""


def why_not() -> str | None:
    """Why a systemd machine cannot be booted here, or None."""
    if os.geteuid() != 0:
        return "booting systemd in a namespace needs root"
    for tool in ("/lib/systemd/systemd", "unshare", "nsenter", "systemctl"):
        if shutil.which(tool) is None and not Path(tool).exists():
            return f"{tool} is not installed (apt-get install systemd util-linux)"
    if "overlay" not in Path("/proc/filesystems").read_text():
        return "the kernel has no overlay filesystem"
    return None


@dataclass
class Machine:
    pid: int
    """systemd's PID on the host."""
    folder: Path
    """The test's folder on the host (``/mnt/work`` inside)."""

    def run(
        self, command: str, check: bool = True, timeout: float = 120.0
    ) -> subprocess.CompletedProcess[str]:
        """``command`` in a shell inside the machine (its mounts and PIDs), as root."""
        done = subprocess.run(
            ["nsenter", "-t", str(self.pid), "-m", "-p", "sh", "-c", command],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        if check and done.returncode != 0:
            raise AssertionError(
                f"{command!r} exited {done.returncode}:\n{done.stdout[-3000:]}{done.stderr[-3000:]}"
            )
        return done

    def show(self, unit: str, *properties: str) -> dict[str, str]:
        out = self.run(f"systemctl show {unit} " + " ".join(f"-p {p}" for p in properties))
        return dict(line.split("=", 1) for line in out.stdout.splitlines() if "=" in line)

    def journal(self, unit: str) -> str:
        return self.run(f"journalctl -u {unit} --no-pager -o cat").stdout


@contextlib.contextmanager
def booted(folder: Path) -> Iterator[Machine]:
    """systemd running (``is-system-running --wait``) with the overlays, powered off after."""
    reason = why_not()
    if reason is not None:
        if os.environ.get("CI"):
            pytest.fail(reason)
        pytest.skip(reason)
    mounts = []
    for path in OVERLAID:
        name = path.strip("/").replace("/", "-")
        upper, work = folder / "upper" / name, folder / "overlay-work" / name
        upper.mkdir(parents=True)
        work.mkdir(parents=True)
        mounts.append(
            f"mount -t overlay overlay -o lowerdir={path},upperdir={upper},workdir={work} {path}"
        )
    script = " && ".join(
        [
            *mounts,
            f"mount --bind {shlex.quote(str(folder))} /mnt",
            "mount -t tmpfs tmpfs /tmp",
            "mount -t tmpfs tmpfs /var/tmp",
            "(umount -l /sys/fs/cgroup 2>/dev/null || true)",
            "mount -t cgroup2 none /sys/fs/cgroup",
            "exec /lib/systemd/systemd --system --unit=basic.target",
        ]
    )
    (folder / "work").mkdir(exist_ok=True)
    for path in (folder, folder / "work"):  # the service's user looks in (a temporary folder: 0700)
        path.chmod(0o755)
    unshare = subprocess.Popen(
        [
            "unshare",
            "--fork",
            "--pid",
            "--mount",
            "--mount-proc",
            "--propagation",
            "private",
            "sh",
            "-c",
            script,
        ],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    machine = None
    try:
        machine = Machine(_child_of(unshare), folder / "work")
        machine.run(  # the manager's socket appears early in boot; then wait for the boot itself
            "for i in $(seq 600); do [ -S /run/systemd/private ] && break; sleep 0.1; done",
            timeout=90,
        )
        state = machine.run("systemctl is-system-running --wait", check=False, timeout=90)
        assert state.stdout.strip() in ("running", "degraded"), state.stdout + state.stderr
        yield machine
    finally:
        if machine is not None:
            machine.run("systemctl poweroff", check=False, timeout=30)
        try:
            unshare.wait(timeout=30)
        except subprocess.TimeoutExpired:  # the namespace ends with its PID 1
            if machine is not None:
                os.kill(machine.pid, signal.SIGKILL)
            unshare.kill()
            unshare.wait(timeout=10)


def _child_of(process: subprocess.Popen[bytes]) -> int:
    """The PID of ``unshare --fork``'s child (systemd, once it has exec'd)."""
    children = Path(f"/proc/{process.pid}/task/{process.pid}/children")
    deadline = 100
    for _ in range(deadline):
        pids = children.read_text().split() if children.exists() else []
        if pids:
            return int(pids[0])
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=0.1)  # the child appears within milliseconds
        if process.poll() is not None:
            raise AssertionError(f"unshare exited {process.returncode} before systemd started")
    raise AssertionError("systemd did not start")
