"""The agents' tests: the processes of a run, found by their command line and checked gone."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from formflight.distributed.zenoh_transport import host_name


def hosts_of(run_id: str) -> list[int]:
    """Agent host processes of run ``run_id`` still alive (not zombies): forked ones by
    their name, started ones by their command line."""
    found = []
    name = host_name(run_id)
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
            comm = (entry / "comm").read_text().strip()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
        started = b"formflight.distributed.host" in cmd and run_id.encode() in cmd
        if (started or comm == name) and state != "Z":
            found.append(int(entry.name))
    return found


@pytest.fixture
def runs() -> Iterator[list[str]]:
    ids: list[str] = []
    yield ids
    for run_id in ids:
        assert not hosts_of(run_id), f"agent hosts of run {run_id} left behind"
