"""`python -m eant`: the command lines of `eant-master` and `eant-worker`, with Python
tasks registered.

    python -m eant run --task mymodule:Pendulum [eant-master run flags]
    python -m eant worker --master URL --task mymodule:Pendulum [--processes N] [flags]
    python -m eant eval champion.json --task mymodule:Pendulum
    python -m eant COMMAND ...        (any other eant-master command)

`--task MODULE:CLASS` imports the class and registers it under its name (the class's
`name`, or the class name); the rest of the command line is the binaries' own.
"""

from __future__ import annotations

import subprocess
import sys

from . import _eant
from ._adapter import TaskAdapter, import_task

USAGE_ERROR = 2


def _take_tasks(args: list[str]) -> tuple[list[str], list[TaskAdapter]]:
    """The command line with each `--task MODULE:CLASS` registered and replaced by the
    task's name (the worker's command line has no `--task`: its tasks are dropped)."""
    rest: list[str] = []
    adapters: list[TaskAdapter] = []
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
            value = adapter.name
        rest += ["--task", value]
    return rest, adapters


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


def _worker(args: list[str]) -> int:
    args, processes = _take_option(args, "--processes")
    if processes is not None:
        try:
            count = int(processes)
            if count < 1:
                raise ValueError
        except ValueError:
            print(f"eant worker: --processes takes a whole number ≥ 1, not {processes!r}",
                  file=sys.stderr)
            return USAGE_ERROR
        if count > 1:
            return _worker_processes(args, count)
    args, adapters = _take_tasks(args)
    # The worker's own flags have no --task: its tasks are registered.
    while "--task" in args:
        i = args.index("--task")
        del args[i : i + 2]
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


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if args and args[0] == "worker":
            return _worker(args[1:])
        args, adapters = _take_tasks(args)
        return _eant.master_main(["eant", *args], adapters)
    except _eant.EantError as err:
        print(f"eant: {err}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
