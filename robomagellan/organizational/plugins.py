"""User plugins: a Python file of actions, conditions, variables and modules.

``--plugin my_robot.py`` imports the file; everything declared in it with
the library's decorators joins the library, and every ``Module`` subclass
defined in it is added to the runtime - with no change to the package. A
plugin that fails to import is reported as one line naming its file and
line.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import traceback
import types
from dataclasses import dataclass, field

from ..runtime.module import Module
from ..declarations import LibraryError
from .library import Library


class PluginError(Exception):
    """A plugin file could not be loaded; the message names the file (and line)."""


@dataclass
class Plugin:
    path: str
    namespace: types.ModuleType
    modules: list[type[Module]] = field(default_factory=list)


def _failure_line(exc: BaseException, path: str) -> int | None:
    target = os.path.realpath(path)
    line = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if os.path.realpath(frame.filename) == target:
            line = frame.lineno
    return line


def load_plugin(path: str) -> Plugin:
    """Import ``path`` as a plugin; raises :class:`PluginError` with a one-line message."""
    if not os.path.isfile(path):
        raise PluginError(f"{path}: no such plugin file" if not os.path.exists(path)
                          else f"{path}: a plugin must be a Python file")
    digest = hashlib.sha1(os.path.realpath(path).encode()).hexdigest()[:12]
    name = f"robomagellan_plugin_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"{path}: cannot load a plugin from this file (is it a .py file?)")
    namespace = importlib.util.module_from_spec(spec)
    sys.modules[name] = namespace  # dataclasses and pickling look modules up by name
    try:
        spec.loader.exec_module(namespace)
    except SyntaxError as exc:
        sys.modules.pop(name, None)
        where = f"{path}:{exc.lineno}:{exc.offset}" if exc.lineno else path
        raise PluginError(f"{where}: cannot load plugin: SyntaxError: {exc.msg}") from None
    except BaseException as exc:  # noqa: BLE001 - a plugin may raise anything, even SystemExit
        sys.modules.pop(name, None)
        if isinstance(exc, KeyboardInterrupt):
            raise
        line = _failure_line(exc, path)
        where = f"{path}:{line}" if line else path
        raise PluginError(f"{where}: cannot load plugin: {type(exc).__name__}: {exc}") from None
    modules = [obj for obj in vars(namespace).values()
               if isinstance(obj, type) and issubclass(obj, Module) and obj is not Module
               and obj.__module__ == name]
    return Plugin(path, namespace, modules)


def add_plugin(library: Library, plugin: Plugin) -> None:
    """Add a plugin's declarations to ``library``; a clash is a :class:`PluginError`."""
    try:
        library.add_from(plugin.namespace)
    except LibraryError as exc:
        raise PluginError(f"{plugin.path}: {exc}") from None
