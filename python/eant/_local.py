"""Worker processes on this machine for a run: one per core is how a Python task uses
several cores (each evaluation holds the interpreter)."""

from __future__ import annotations

import socket
import subprocess
import sys
from typing import Sequence


def free_loopback_port() -> int:
    """A port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_workers(address: str, task_specs: Sequence[str], count: int,
                  extra: Sequence[str] = ()) -> list[subprocess.Popen]:
    """`count` `python -m eant worker` processes for the master at `address`."""
    tasks = [arg for spec in task_specs for arg in ("--task", spec)]
    return [
        subprocess.Popen([sys.executable, "-m", "eant", "worker", "--master", address,
                          *tasks, *extra])
        for _ in range(count)
    ]


def stop_workers(children: list[subprocess.Popen]) -> None:
    """Ends the workers of a finished run (they would wait for their master)."""
    for child in children:
        if child.poll() is None:
            child.terminate()
    for child in children:
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
