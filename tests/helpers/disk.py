"""A real small filesystem for the full-disk tests: a tmpfs mounted for one test (CI runs as
root, so file modes would not stop a write; a full or read-only mount does)."""

from __future__ import annotations

import errno
import os
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

PAGE = 4096  # tmpfs allocates whole pages


@contextmanager
def tmpfs(mount: Path, size: str = "64m") -> Iterator[Path]:
    """Mount a tmpfs of ``size`` on ``mount`` (skips the test where that is not allowed)."""
    mount.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip() or 'not root'})")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(mount: Path, keep: int) -> Path:
    """Leave only ``keep`` bytes free on ``mount``; returns the filler file (unlink it to
    give the space back)."""
    filler = mount / "filler"
    free = os.statvfs(mount).f_bavail * os.statvfs(mount).f_frsize
    with open(filler, "wb") as f:
        try:
            block = b"\0" * (1 << 20)
            left = max(free - keep, 0)
            while left > 0:
                left -= f.write(block[: min(len(block), left)])
            f.flush()
            os.fsync(f.fileno())
        except OSError as error:
            assert error.errno == errno.ENOSPC
    return filler


def du(path: Path) -> int:
    """Bytes the files under ``path`` take on a tmpfs (whole pages)."""
    return sum(-(-p.stat().st_size // PAGE) * PAGE for p in path.rglob("*") if p.is_file())
