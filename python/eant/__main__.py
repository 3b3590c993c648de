"""`python -m eant`: the command lines of `eant-master` and `eant-worker`, with Python
tasks registered.

    python -m eant run --task mymodule:Pendulum [--processes N] [eant-master run flags]
    python -m eant worker --master URL --task mymodule:Pendulum [--processes N] [flags]
    python -m eant eval champion.json --task mymodule:Pendulum
    python -m eant plot RUN... --task mymodule:Pendulum --out fig.svg   (and table)
    python -m eant COMMAND ...        (any other eant-master command)

`--task MODULE:CLASS` (or `path/to/file.py:CLASS`) imports the class and registers it
under its name (the class's `name`, or the class name); `--processes N` runs N worker
processes on loopback (with `run`: beside a master with no embedded workers). The rest of
the command line is the binaries' own.
"""

from __future__ import annotations

import subprocess
import sys

from . import _eant, _local
from ._adapter import TaskAdapter, import_task

USAGE_ERROR = 2


def _take_tasks(args: list[str]) -> tuple[list[str], list[TaskAdapter], list[str]]:
    """The command line with each `--task MODULE:CLASS` registered and replaced by the
    task's name; the adapters, and the `MODULE:CLASS` specs as given."""
    rest: list[str] = []
    adapters: list[TaskAdapter] = []
    specs: list[str] = []
    i = 0
    while i < len(args):
        arg = args[i]
        value = None
        if arg == "--task" and i + 1 < len(args):
            value, i = args[i + 1], i + 2
        elif arg.startswith("--task="):
            value, i = arg.split("=", 1)[1], i + 1
        else:
            rest.append(arg)
            i += 1
            continue
        if ":" in value:
            adapter = TaskAdapter(import_task(value))
            adapters.append(adapter)
            specs.append(value)
            value = adapter.name
        rest += ["--task", value]
    return rest, adapters, specs


def _take_option(args: list[str], name: str) -> tuple[list[str], str | None]:
    """`args` without `name VALUE` (or `name=VALUE`), and the value."""
    rest, value, i = [], None, 0
    while i < len(args):
        if args[i] == name and i + 1 < len(args):
            value, i = args[i + 1], i + 2
        elif args[i].startswith(name + "="):
            value, i = args[i].split("=", 1)[1], i + 1
        else:
            rest.append(args[i])
            i += 1
    return rest, value


def _without_task(args: list[str]) -> list[str]:
    """`args` without their `--task NAME` pairs (the tasks are registered)."""
    rest = list(args)
    while "--task" in rest:
        i = rest.index("--task")
        del rest[i : i + 2]
    return rest


def _worker(args: list[str]) -> int:
    args, processes = _take_option(args, "--processes")
    if processes is not None:
        count = _count("--processes", processes)
        if count is None:
            return USAGE_ERROR
        if count > 1:
            return _worker_processes(args, count)
    args, adapters, _ = _take_tasks(args)
    # The worker's own flags have no --task: its tasks are registered.
    args = _without_task(args)
    if not any(a == "--threads" or a.startswith("--threads=") for a in args):
        # A Python task's evaluations take the interpreter one at a time: one thread
        # each, one process per core (`--processes`).
        args += ["--threads", "1"]
    return _eant.worker_main(["eant-worker", *args], adapters)


def _worker_processes(args: list[str], count: int) -> int:
    """`count` worker processes of this command line; the status is the worst of theirs."""
    children = [
        subprocess.Popen([sys.executable, "-m", "eant", "worker", *args]) for _ in range(count)
    ]
    statuses = []
    for child in children:
        while True:
            try:
                statuses.append(child.wait())
                break
            except KeyboardInterrupt:
                # The terminal's Ctrl-C reached the children too; wait for them to stop.
                continue
    return max(statuses, key=lambda s: (s != 0, abs(s)))


def _count(option: str, value: str) -> int | None:
    try:
        count = int(value)
    except ValueError:
        count = 0
    if count < 1:
        print(f"eant: {option} takes a whole number ≥ 1, not {value!r}", file=sys.stderr)
        return None
    return count


def _run_with_processes(args: list[str], count: int) -> int:
    """`run` as a master with no embedded workers on a free loopback port, and `count`
    worker processes of its Python tasks; the workers end with the run."""
    for own in ("--workers", "--listen", "--in-process"):
        if any(a == own or a.startswith(own + "=") for a in args):
            print(f"eant run: --processes chooses {own} itself", file=sys.stderr)
            return USAGE_ERROR
    args, adapters, specs = _take_tasks(args)
    port = _local.free_loopback_port()
    children = _local.start_workers(f"http://127.0.0.1:{port}", specs, count)
    try:
        return _eant.master_main(
            ["eant", "run", *args, "--workers", "0", "--listen", f"127.0.0.1:{port}"], adapters
        )
    finally:
        _local.stop_workers(children)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if args and args[0] == "worker":
            return _worker(args[1:])
        if args and args[0] == "run":
            rest, processes = _take_option(args[1:], "--processes")
            if processes is not None:
                count = _count("--processes", processes)
                return USAGE_ERROR if count is None else _run_with_processes(rest, count)
        args, adapters, _ = _take_tasks(args)
        if args and args[0] in ("plot", "table"):
            # They read run folders: `--task` only registers the runs' task.
            args = _without_task(args)
        return _eant.master_main(["eant", *args], adapters)
    except _eant.EantError as err:
        print(f"eant: {err}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
