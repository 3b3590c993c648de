"""eant-cluster from Python: EANT and CMA-ES on the Rust engine, with tasks in Python.

A task is a class with `inputs`, `outputs` and `evaluate(network) -> float`; see
docs/python.md. `eant.run(Task)` runs it in this process; `python -m eant run --task
module:Task` and `python -m eant worker --task module:Task` run it on a cluster.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from . import _eant, _local
from ._adapter import SettingsError, TaskAdapter, import_task, spec_of
from ._eant import (
    ConfigError,
    EantError,
    Network,
    NetworkBatch,
    RunError,
    TaskError,
    from_json,
    load,
)
from .gym import GymTask

__version__ = _eant.__version__

__all__ = [
    "ConfigError",
    "EantError",
    "GymTask",
    "Network",
    "NetworkBatch",
    "Result",
    "RunError",
    "SettingsError",
    "TaskError",
    "from_json",
    "load",
    "run",
    "__version__",
]


@dataclass
class Result:
    """A finished run, read from its run directory."""

    #: The run directory (config.toml, generations.jsonl, champion.json, ...).
    out: Path
    #: The champion's network, ready to call.
    champion: Network
    #: champion.meta.json: the champion's error, generation, seed and report fields.
    meta: dict
    #: generations.jsonl, one dict per generation.
    generations: list

    @property
    def error(self) -> float:
        """The champion's error (the negative of its fitness)."""
        return float(self.generations[-1]["best_error"])

    @classmethod
    def read(cls, out: str | os.PathLike) -> "Result":
        out = Path(out)
        lines = (out / "generations.jsonl").read_text().splitlines()
        return cls(
            out=out,
            champion=load(out / "champion.json"),
            meta=json.loads((out / "champion.meta.json").read_text()),
            generations=[json.loads(line) for line in lines if line.strip()],
        )


def _adapters(tasks: Iterable[Any]) -> list[TaskAdapter]:
    adapters = []
    for task in tasks:
        cls = import_task(task) if isinstance(task, str) else task
        adapters.append(TaskAdapter(cls))
    return adapters


def run(
    task: Any,
    config: str | os.PathLike | dict | None = None,
    *,
    out: str | os.PathLike = "eant-run",
    overwrite: bool = False,
    seed: int | None = None,
    generations: int | None = None,
    threads: int | None = 1,
    cluster: bool = False,
    processes: int | None = None,
    args: Iterable[str] = (),
) -> Result:
    """Runs EANT on `task` and returns the result.

    `task` is a task class, `"module:Class"`, or a built-in task's name. `config` is a
    TOML file's path or a dict of the same keys. By default the run is in this process,
    on `threads` threads (a Python task's evaluations take the interpreter one at a time,
    so one thread is the default); `cluster=True` runs the embedded cluster instead, and
    `processes=N` a master with N worker processes on loopback (one per core is how a
    Python task uses several cores). `args` are further `eant-master run` flags. Ctrl-C stops the run at the end of the runs in
    progress and raises KeyboardInterrupt; its checkpoint stays, for `args=["--resume",
    out]`.
    """
    adapters = [] if isinstance(task, str) and ":" not in task else _adapters([task])
    name = task if not adapters else adapters[0].name
    argv = ["eant", "run", "--task", name, "--out", str(out)]
    with tempfile.TemporaryDirectory() as scratch:
        if isinstance(config, dict):
            path = Path(scratch) / "config.toml"
            path.write_text(_eant.toml_of_json(json.dumps(config)))
            argv += ["--config", str(path)]
        elif config is not None:
            argv += ["--config", str(config)]
        if overwrite:
            argv.append("--overwrite")
        if seed is not None:
            argv += ["--seed", str(seed)]
        if generations is not None:
            argv += ["--generations", str(generations)]
        if threads is not None:
            argv += ["--threads", str(threads)]
        children = []
        if processes:
            port = _local.free_loopback_port()
            argv += ["--workers", "0", "--listen", f"127.0.0.1:{port}"]
            specs = [task if isinstance(task, str) else spec_of(task)]
            children = _local.start_workers(f"http://127.0.0.1:{port}", specs, processes)
        elif not cluster:
            argv.append("--in-process")
        argv += list(args)
        try:
            status = _eant.master_call(argv, adapters)
        finally:
            _local.stop_workers(children)
    if status in (130, 143):
        raise KeyboardInterrupt(f"the run stopped; resume it with args=['--resume', {str(out)!r}]")
    if status != 0:
        raise RunError(f"the run ended with exit status {status}")
    return Result.read(out)
