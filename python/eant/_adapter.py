"""How the engine sees a Python task class: its name, settings, preset and fingerprint.

The Rust registration (`python/src/registration.rs`) asks a `TaskAdapter` everything it
needs in plain strings (JSON), so every rule about a task class lives here, in one place.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import inspect
import json
import math
import numbers
import os
import re
import sys
from typing import Any

import numpy as np

from . import _eant

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")


class SettingsError(ValueError):
    """A task's settings were refused; `key` is the dotted key, `reason` why."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"config key `{key}`: {reason}")
        self.key = key
        self.reason = reason


def import_task(spec: str) -> type:
    """The class `module:Class` (the module imported from the current folder too), or
    `path/to/file.py:Class`."""
    module_name, sep, qualname = spec.rpartition(":")
    if not sep or not module_name or not qualname:
        raise _eant.ConfigError(
            f"a Python task is named MODULE:CLASS (e.g. mytasks:Pendulum), not {spec!r}"
        )
    if "" not in sys.path:
        sys.path.insert(0, "")
    try:
        if module_name.endswith(".py"):
            module = _import_file(module_name)
        else:
            module = importlib.import_module(module_name)
    except Exception as err:  # the user's module: any exception it raises on import
        raise _eant.ConfigError(
            f"cannot import the task module {module_name!r}: {type(err).__name__}: {err}"
        ) from err
    target: Any = module
    for part in qualname.split("."):
        try:
            target = getattr(target, part)
        except AttributeError:
            raise _eant.ConfigError(
                f"the module {module_name!r} has no {qualname!r}"
            ) from None
    if not inspect.isclass(target):
        raise _eant.ConfigError(f"{spec} is not a class")
    return target


def _import_file(path: str) -> Any:
    """A module from its file (a script whose class a worker process needs)."""
    name = os.path.splitext(os.path.basename(path))[0]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"no module at {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def spec_of(cls: type) -> str:
    """What `import_task` takes to find `cls` again in another process: `module:Class`,
    or the file's path for a class of the main script."""
    module = sys.modules.get(cls.__module__)
    if cls.__module__ == "__main__":
        path = getattr(module, "__file__", None)
        if path is None:
            raise _eant.ConfigError(
                f"task class {cls.__qualname__} is defined in an interactive session; "
                "worker processes need it in a module file"
            )
        return f"{os.path.abspath(path)}:{cls.__qualname__}"
    return f"{cls.__module__}:{cls.__qualname__}"


def _source_of(cls: type) -> str:
    """The source text that defines the task: its module's, else its class's."""
    module = sys.modules.get(cls.__module__)
    for target in (module, cls):
        try:
            return inspect.getsource(target)  # type: ignore[arg-type]
        except (OSError, TypeError):
            continue
    raise _eant.ConfigError(
        f"the source of task class {cls.__qualname__} cannot be read; a task's fingerprint "
        "covers its source, so define it in a module file"
    )


def _bases_source(cls: type) -> str:
    """The sources of the task's own base classes outside eant (eant's are its version)."""
    texts = []
    for base in cls.__mro__[1:]:
        if base is object or base.__module__.split(".")[0] == "eant":
            continue
        texts.append(_source_of(base))
    return "\n".join(texts)


class TaskAdapter:
    """A task class, as the registry sees it."""

    def __init__(self, cls: type):
        self.cls = cls
        name = getattr(cls, "name", None) or cls.__name__
        if not isinstance(name, str) or not _NAME.match(name):
            raise _eant.ConfigError(
                f"task class {cls.__qualname__}: its name {name!r} must be letters, digits, "
                "'_' or '-', starting with a letter"
            )
        self.name = name
        doc = inspect.getdoc(cls) or ""
        self.about = (doc.strip().splitlines() or [f"the Python task {cls.__qualname__}"])[0]
        self.settings_version = int(getattr(cls, "settings_version", 1))
        self.settings_type = getattr(cls, "Settings", None)
        if self.settings_type is not None and not dataclasses.is_dataclass(self.settings_type):
            raise _eant.ConfigError(
                f"task {name}: its Settings must be a dataclass with a default for every field"
            )
        self.preset = getattr(cls, "preset", None) or {}
        if not isinstance(self.preset, dict):
            raise _eant.ConfigError(f"task {name}: its preset must be a dict of engine keys")
        self.source_hash = hashlib.sha256(
            (_source_of(cls) + "\n" + _bases_source(cls)).encode()
        ).hexdigest()
        try:
            self.default_settings = self._settings_of({})
        except SettingsError as err:
            raise _eant.ConfigError(f"task {name}: its default settings: {err}") from None

    # --- settings -------------------------------------------------------------------

    def _fields(self) -> list[dataclasses.Field]:
        return list(dataclasses.fields(self.settings_type)) if self.settings_type else []

    def _settings_of(self, given: dict) -> Any:
        if self.settings_type is None:
            if given:
                key = next(iter(given))
                raise SettingsError(f"{self.name}.{key}", f"task {self.name} has no settings")
            return None
        fields = {f.name: f for f in self._fields()}
        for key in given:
            if key not in fields:
                raise SettingsError(f"{self.name}.{key}", f"task {self.name} has no such setting")
        values = {}
        for key, value in given.items():
            values[key] = _checked_value(f"{self.name}.{key}", fields[key], value)
        try:
            return self.settings_type(**values)
        except SettingsError:
            raise
        except (TypeError, ValueError) as err:
            raise SettingsError(self.name, str(err)) from None

    def _canonical(self, settings: Any) -> dict:
        if settings is None:
            return {}
        # TOML has no null: a setting left at None is written by leaving it out.
        return {k: v for k, v in dataclasses.asdict(settings).items() if v is not None}

    def setting_docs(self) -> dict:
        return {
            f.name: str(f.metadata["doc"]) for f in self._fields() if "doc" in f.metadata
        }

    def preset_json(self) -> str:
        return json.dumps(self.preset)

    def default_settings_json(self) -> str:
        return json.dumps(self._canonical(self.default_settings))

    def check_settings(self, given_json: str) -> str:
        return json.dumps(self._canonical(self._settings_of(json.loads(given_json))))

    # --- the task ---------------------------------------------------------------------

    def instantiate(self, settings: Any, seed: int) -> Any:
        """The task object: the class called with `settings` and `seed` where its
        constructor takes them."""
        try:
            parameters = inspect.signature(self.cls).parameters
        except (TypeError, ValueError):
            parameters = {}
        kwargs = {}
        if "settings" in parameters:
            kwargs["settings"] = settings
        elif settings is not None:
            raise _eant.ConfigError(
                f"task {self.name} has Settings, so its constructor must take `settings`"
            )
        if "seed" in parameters:
            kwargs["seed"] = seed
        return self.cls(**kwargs)

    def build(self, settings_json: str, seed: int) -> "Built":
        settings = self._settings_of(json.loads(settings_json))
        return Built(self, self.instantiate(settings, seed), settings_json, seed)


def _checked_value(key: str, field: dataclasses.Field, value: Any) -> Any:
    """A config value for a dataclass field whose type is a plain scalar; other types
    are passed as they are."""
    kind = field.type if isinstance(field.type, type) else _scalar_of(field.type)
    if kind is bool:
        if not isinstance(value, bool):
            raise SettingsError(key, f"{value!r} is not true or false")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingsError(key, f"{value!r} is not a whole number")
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SettingsError(key, f"{value!r} is not a number")
        value = float(value)
    elif kind is str:
        if not isinstance(value, str):
            raise SettingsError(key, f"{value!r} is not a string")
    return value


def _scalar_of(annotation: Any) -> Any:
    """`int` for the annotation "int" or "int | None" (postponed annotations)."""
    text = str(annotation).replace("Optional[", "").replace("]", "")
    first = text.split("|")[0].strip()
    return {"int": int, "float": float, "bool": bool, "str": str}.get(first)


class Built:
    """A task object for one run: what the Rust task calls."""

    def __init__(self, adapter: TaskAdapter, task: Any, settings_json: str, seed: int):
        self.adapter = adapter
        self.task = task
        self.name = adapter.name
        for attr in ("inputs", "outputs", "evaluate"):
            if not hasattr(task, attr):
                raise _eant.ConfigError(f"task {self.name} has no `{attr}`")
        self.inputs = _count(self.name, "inputs", task.inputs)
        self.outputs = _count(self.name, "outputs", task.outputs)
        self.maximize = bool(getattr(task, "maximize", False))
        self.tested = callable(getattr(task, "success_test", None))
        extra = task.fingerprint_extra() if hasattr(task, "fingerprint_extra") else ""
        self.fingerprint = hashlib.sha256(
            "\n".join(
                [
                    f"eant {_eant.__version__}",
                    # The class by its name alone: a script's class is `__main__.X` in
                    # the master and `script.X` in its workers; the source hash covers it.
                    type(task).__qualname__,
                    f"{self.inputs} {self.outputs} {self.maximize}",
                    settings_json,
                    str(seed),
                    adapter.source_hash,
                    str(extra),
                ]
            ).encode()
        ).hexdigest()

    def error(self, network: Any) -> float:
        """The error to minimise: `evaluate`'s value, negated for a task that maximises."""
        value = self.task.evaluate(network)
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            # The engine's error names the task: "task NAME: evaluate returned ...".
            raise _eant.TaskError(f"evaluate returned {value!r}, not a number")
        value = float(value)
        if not math.isfinite(value):
            raise _eant.TaskError(f"evaluate returned {value}")
        return -value if self.maximize else value

    def success(self, network: Any) -> tuple[bool, int] | None:
        """The task's `success_test(network)`: None (not tested) or (passed, env steps)."""
        outcome = self.task.success_test(network)
        if outcome is None:
            return None
        if (
            not isinstance(outcome, tuple)
            or len(outcome) != 2
            or not isinstance(outcome[0], (bool, np.bool_))
            or isinstance(outcome[1], bool)
            or not isinstance(outcome[1], numbers.Integral)
            or outcome[1] < 0
        ):
            raise _eant.TaskError(
                f"success_test returned {outcome!r}, not None or (passed, steps)"
            )
        return bool(outcome[0]), int(outcome[1])

    def report_json(self, network: Any) -> str:
        """The task's `report(network)` (held-out scores and the like), as JSON."""
        if not hasattr(self.task, "report"):
            return "{}"
        fields = self.task.report(network)
        if not isinstance(fields, dict):
            raise _eant.TaskError(f"report returned {fields!r}, not a dict")
        return json.dumps({str(k): _plain(v) for k, v in fields.items()})


def _plain(value: Any) -> Any:
    """numpy scalars as Python numbers, for JSON."""
    if hasattr(value, "item") and callable(value.item):
        return value.item()
    return value


def _count(task: str, what: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise _eant.ConfigError(f"task {task}: `{what}` must be a whole number ≥ 1, not {value!r}")
    return int(value)
