"""``--hosts FILE``: an MPI hostfile for the members' CFD, handed to Open MPI's mpirun.

The file is Open MPI's hostfile format, one host a line with an optional slot count::

    node01 slots=16
    node02 slots=16

It reaches mpirun through Open MPI's ``OMPI_MCA_orte_default_hostfile`` parameter in the
member's environment (the same as ``mpirun --hostfile FILE``), so every mpirun the stage
loop starts (snappyHexMesh, the solver, decomposePar's companions) uses it unchanged.
"""

from __future__ import annotations

import re
from pathlib import Path

from coupler.study.dictionary import StudyError

HOSTFILE_VARIABLE = "OMPI_MCA_orte_default_hostfile"
_LINE = re.compile(r"^(?P<host>[A-Za-z0-9_.:-]+)(?P<rest>(\s+\w+\s*=\s*\d+)*)\s*$")
_SLOTS = re.compile(r"\bslots\s*=\s*(\d+)")


def read_hostfile(path: Path) -> dict[str, int]:
    """Hosts and their slots (1 where none is given); comments (#) and blank lines skipped."""
    path = Path(path)
    if not path.is_file():
        raise StudyError(f"--hosts {path}: no such file. Give an Open MPI hostfile")
    hosts: dict[str, int] = {}
    counted: set[str] = set()  # hosts given with slots=N
    for number, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        match = _LINE.match(line)
        if match is None:
            raise StudyError(
                f"{path}: line {number}: {raw!r} is not 'HOST [slots=N]'. Fix that line"
            )
        host, slots = match.group("host"), _SLOTS.search(match.group("rest"))
        if host in hosts and (slots or host in counted):
            # Open MPI refuses a host listed twice when a slot count is given.
            raise StudyError(
                f"{path}: line {number}: {host} is listed again. Give each host one line "
                "with slots=N (or list it once per slot, without slots=)"
            )
        if slots:
            counted.add(host)
        hosts[host] = hosts.get(host, 0) + (int(slots.group(1)) if slots else 1)
    if not hosts:
        raise StudyError(f"{path}: no hosts. Write one 'HOST slots=N' line per machine")
    return hosts


def hostfile_env(path: Path, np: int) -> dict[str, str]:
    """The environment entries that make mpirun use ``path``; checks it has ``np`` slots."""
    hosts = read_hostfile(path)
    slots = sum(hosts.values())
    if slots < np:
        raise StudyError(
            f"{path}: {slots} slot(s) on {len(hosts)} host(s) for --np {np}. Add slots=N "
            "to the hosts or lower --np"
        )
    return {HOSTFILE_VARIABLE: str(Path(path).resolve())}
