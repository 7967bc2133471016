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

from ..fileio import ConfigError, check_regular_file, printable
from ..runtime.failures import describe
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
    if not os.path.exists(path):
        raise PluginError(printable(f"{path}: no such plugin file"))
    try:
        check_regular_file(path, "plugin")
    except ConfigError as exc:
        raise PluginError(f"{exc} (a plugin is a Python file)") from None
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
        raise PluginError(printable(f"{where}: cannot load plugin: SyntaxError: {exc.msg}")) from None
    except BaseException as exc:  # noqa: BLE001 - a plugin may raise anything, even SystemExit
        sys.modules.pop(name, None)
        if isinstance(exc, KeyboardInterrupt):
            raise
        line = _failure_line(exc, path)
        where = f"{path}:{line}" if line else path
        raise PluginError(printable(f"{where}: cannot load plugin: {describe(exc)}")) from None
    return Plugin(path, namespace, _modules(namespace, name, path))


def _modules(namespace: types.ModuleType, name: str, path: str) -> list[type[Module]]:
    """The Module subclasses the plugin defines (not those it imports), found without running its code:
    a class's attributes are read from its ``__dict__``, so a hostile ``__getattr__`` or metaclass is
    never called."""
    modules = []
    for key, obj in list(vars(namespace).items()):
        if not isinstance(obj, type) or obj is Module:
            continue
        try:
            is_module = Module in type.__getattribute__(obj, "__mro__")
            defined_here = type.__getattribute__(obj, "__module__") == name
        except Exception as exc:  # noqa: BLE001 - a class whose __mro__ is not a tuple of classes
            raise PluginError(printable(f"{path}: '{key}' cannot be inspected: {describe(exc)}")) from None
        if is_module and defined_here:
            modules.append(obj)
    return modules


def add_plugin(library: Library, plugin: Plugin) -> None:
    """Add a plugin's declarations to ``library``; a clash is a :class:`PluginError`."""
    try:
        library.add_from(plugin.namespace)
    except LibraryError as exc:
        raise PluginError(printable(f"{plugin.path}: {exc}")) from None
