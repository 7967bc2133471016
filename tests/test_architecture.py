"""The architecture as a contract: each part imports only the layers below it (import-linter, pyproject.toml).

The layers, top to bottom: the command line, the app and the mission;
the adapters (simulator, hardware, viewer); storage; the three levels
(executive, functional, organizational: the functional and organizational
levels independent of each other, the executive importing neither); the
declarations both levels use; the robot description; geometry and YAML
fields; the runtime kernel; file and argument helpers. The contract is
checked on the tree as it is, and shown to break when a lower part imports
a higher one.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_LINT = ("import sys; from importlinter.cli import lint_imports; "
         "sys.exit(lint_imports(config_filenames=('pyproject.toml',), no_cache=True, no_logo=True))")


def lint(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _LINT], cwd=root, env={"PYTHONPATH": str(root)},
                          capture_output=True, text=True, timeout=300)


def test_the_tree_keeps_every_contract():
    result = lint(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "3 kept, 0 broken" in result.stdout


@pytest.mark.parametrize("where, line, broken", [
    ("functional/trajectory/module.py", "from ...organizational import library", "does not import the organizational"),
    ("runtime/bus.py", "from ..executive import topics", "each part imports only the layers below it"),
])
def test_a_lower_part_importing_a_higher_one_breaks_the_contract(tmp_path, where, line, broken):
    shutil.copytree(ROOT / "robomagellan", tmp_path / "robomagellan",
                    ignore=shutil.ignore_patterns("__pycache__", "data", "*.lark"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    doctored = tmp_path / "robomagellan" / where
    doctored.write_text(doctored.read_text() + f"\n{line}  # the mistake\n")
    result = lint(tmp_path)
    assert result.returncode == 1
    assert f"{broken}" in result.stdout and "BROKEN" in result.stdout
    assert where.replace("/", ".").removesuffix(".py") in result.stdout  # it names the importing module
