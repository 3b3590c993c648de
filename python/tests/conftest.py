"""Helpers: the package's command line in subprocesses, and a master followed by its
JSON log events."""

import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def eant_command(*args):
    return [sys.executable, "-m", "eant", *args]


def run_eant(*args, cwd=HERE, env=None, timeout=300):
    return subprocess.run(
        eant_command(*args), cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


class Master:
    """`python -m eant run` with JSON logs on loopback, followed event by event."""

    def __init__(self, args, cwd=HERE, env=None):
        command = eant_command("--log-format", "json", "run", "--listen", "127.0.0.1:0", *args)
        run_env = dict(os.environ if env is None else env)
        run_env["RUST_LOG"] = "info,eant_master::coordinator=debug"
        self.process = subprocess.Popen(
            command, cwd=cwd, env=run_env, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
            text=True,
        )
        self.events = queue.Queue()
        self.seen = []
        threading.Thread(target=self._follow, daemon=True).start()

    def _follow(self):
        for line in self.process.stderr:
            try:
                self.events.put(json.loads(line))
            except ValueError:
                self.events.put({"fields": {"message": line.rstrip()}})
        self.events.put(None)

    def wait_for(self, message, timeout=240):
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {message!r} event; seen: {self.messages()}")
            try:
                event = self.events.get(timeout=left)
            except queue.Empty:
                continue
            if event is None:
                raise AssertionError(f"the master ended before {message!r}: {self.messages()}")
            self.seen.append(event)
            if event.get("fields", {}).get("message") == message:
                return event

    def messages(self):
        return [e.get("fields", {}).get("message") for e in self.seen][-30:]

    def address(self):
        return "http://" + self.wait_for("master listening")["fields"]["address"]

    def finish(self, timeout=240):
        status = self.process.wait(timeout=timeout)
        while True:
            event = self.events.get()
            if event is None:
                break
            self.seen.append(event)
        return status

    def stop(self):
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


@pytest.fixture
def masters():
    started = []

    def start(args, **kw):
        master = Master(args, **kw)
        started.append(master)
        return master

    yield start
    for master in started:
        master.stop()


@pytest.fixture
def workers(tmp_path):
    """Starts `python -m eant worker` processes; each one's log is `.log` (a file, so
    that a full pipe never stops a worker)."""
    started = []

    def start(address, *args, cwd=HERE, env=None):
        log_path = tmp_path / f"worker-{len(started)}.log"
        with open(log_path, "w") as log:
            process = subprocess.Popen(
                eant_command("worker", "--master", address, *args),
                cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=log,
            )
        process.log = log_path
        started.append(process)
        return process

    yield start
    for process in started:
        if process.poll() is None:
            process.kill()
        process.wait()
