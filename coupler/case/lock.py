"""One run at a time per case: an exclusive lock on ``CASE/.snowdrift.lock``.

The lock is an ``flock`` on the open file, so the kernel drops it when its process dies,
however it dies (SIGKILL included): a lock file left by a killed run is stale and is taken
over. The file holds the owner's PID and command so a refused run can name it.

Usage::

    with case_lock(Path("mycase")):
        ...  # no other snowdrift run or clean works on mycase meanwhile
"""

from __future__ import annotations

import fcntl
import logging
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from coupler.errors import RunError

LOCK_FILE = ".snowdrift.lock"
log = logging.getLogger("snowdrift")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _owner(text: str) -> tuple[int | None, str]:
    first, _, rest = text.partition("\n")
    try:
        return int(first), rest.strip()
    except ValueError:
        return None, ""


@contextmanager
def case_lock(case_dir: Path, what: str = "run") -> Iterator[None]:
    """Hold the case's lock for the block; RunError at once if another process holds it."""
    if not Path(case_dir).is_dir():
        yield  # nothing to protect: the run itself reports the missing case
        return
    path = Path(case_dir) / LOCK_FILE
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid, command = _owner(os.pread(fd, 4096, 0).decode(errors="replace"))
            os.close(fd)
            owner = f"process {pid} ({command})" if pid else "another process"
            raise RunError(
                f"{case_dir}: {owner} is already working on this case (lock {path}). Wait "
                f"for it to finish, or stop it (kill {pid or 'PID'}) and continue with "
                f"`snowdrift run {case_dir} --resume`"
            ) from None
        try:  # the holder we waited on may have removed the file: lock the current one
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        pid, command = _owner(os.pread(fd, 4096, 0).decode(errors="replace"))
        if pid is not None and pid != os.getpid():
            state = "still running, not a snowdrift run" if _alive(pid) else "no longer running"
            log.info("taking over the stale lock %s of process %d (%s)", path, pid, state)
        mine = f"{os.getpid()}\nsnowdrift {what} ({' '.join(sys.argv[1:]) or sys.argv[0]})\n"
        os.ftruncate(fd, 0)
        os.pwrite(fd, mine.encode(), 0)
        try:
            yield
        finally:
            path.unlink(missing_ok=True)  # a finished run leaves no lock; a killed one does
    finally:
        os.close(fd)  # drops the flock
