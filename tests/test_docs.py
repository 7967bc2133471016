"""The docs say what is true: the tutorial's commands run, its files check, the topic table is complete.

The tutorial is run as a reader would: in a fresh folder beside the
checkout's ``behaviours/``, each file block (marked ``<!-- file: NAME -->``)
saved when the text reaches it, each ``sh`` block's commands run in order -
except the blocks marked as opening a window or installing. A block marked
``<!-- run in the background by the tests -->`` (a Dask scheduler and its
workers) is started and left running until the doc's end, then stopped; its
port 8786 is replaced in every command by a free one, so that the test never
meets another cluster on this machine.
"""

from __future__ import annotations

import os
import re
import shlex
import socket
import subprocess
import sys
import time
from pathlib import Path

from robomagellan.executive import topics

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BLOCK = re.compile(r"(?:<!-- (?P<note>[^>]*) -->\n)?```(?P<lang>\w*)\n(?P<body>.*?)```", re.DOTALL)


def blocks(markdown: str) -> list[tuple[str, str, str]]:
    """(note before the block, language, body) of every fenced block, in order."""
    return [(m["note"] or "", m["lang"], m["body"]) for m in BLOCK.finditer(markdown)]


def run_as_written(doc: str, folder: Path) -> tuple[list[str], dict[str, subprocess.CompletedProcess]]:
    """Save the doc's file blocks and run its commands, in order, in ``folder``; (files, outputs by command)."""
    text = (DOCS / doc).read_text(encoding="utf-8")
    for name in ("behaviours", "maps"):
        (folder / name).symlink_to(ROOT / name)
    env = dict(os.environ, PYTHONPATH=str(ROOT), CI="1")  # CI: no analytics banner from rerun
    port = str(_free_port())
    files, outputs, background = [], {}, []
    try:
        for note, lang, body in blocks(text):
            if note.startswith("file: "):
                name = note.removeprefix("file: ")
                (folder / name).write_text(body, encoding="utf-8")
                files.append(name)
            elif lang == "sh" and note == "run in the background by the tests":
                for line in body.strip().splitlines():
                    args = shlex.split(line.replace("8786", port))
                    assert args[0] == "dask", line
                    background.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_" + args[1],
                                                        *args[2:]], cwd=folder, env=env, stdout=subprocess.DEVNULL,
                                                       stderr=subprocess.DEVNULL))
                    _wait_for_port(int(port))
            elif lang == "sh" and not note.startswith("not run by the tests"):
                for line in body.strip().splitlines():
                    args = shlex.split(line.replace("8786", port))
                    assert args[:3] == ["python", "-m", "robomagellan"], line
                    done = subprocess.run([sys.executable, *args[1:]], cwd=folder, env=env, capture_output=True,
                                          text=True, timeout=180)
                    assert done.returncode == 0, f"{doc}: {line}\n{done.stdout}\n{done.stderr}"
                    assert "Traceback" not in done.stderr, line
                    outputs[line] = done
    finally:
        for process in reversed(background):
            process.terminate()
        for process in background:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    return files, outputs


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"nothing listens on port {port} after {timeout} s")


def test_the_tutorial_runs_as_written(tmp_path):
    files, outputs = run_as_written("tutorial.md", tmp_path)
    assert files == ["my_first.fsm", "slow.yaml", "my_conditions.py", "my_first.fsm", "space.yaml"]
    assert len(outputs) >= 12
    run_line = "python -m robomagellan run my_first.fsm --course fine_approach --report first.json"
    assert "result         finished: touched the final cone" in outputs[run_line].stdout
    assert (tmp_path / "first.json").exists() and (tmp_path / "first.rrd").exists()
    sweep = outputs["python -m robomagellan sweep my_first.fsm --course fine_approach --seeds 10"].stdout
    assert re.search(r"^competition_field/fine_approach +10 +100% +0 ", sweep, re.MULTILINE), sweep
    tuned = outputs["python -m robomagellan run my_first.fsm --course fine_approach --params slow.yaml"].stdout
    assert "parameters     approach.max_speed=0.6, approach.touch_speed=0.3" in tuned
    assert "result         finished: touched the final cone" in tuned
    plugin_run = next(line for line in outputs if "--plugin" in line and " run " in line)
    assert "almost there" in outputs[plugin_run].stderr
    on_cluster = next(done for line, done in outputs.items() if " sweep " in line and "--scheduler" in line)
    assert re.search(r"runs on Dask cluster tcp://127.0.0.1:\d+: [12] workers on 1 machine", on_cluster.stderr)
    assert re.search(r"^competition_field/fine_approach +4 +100% +0 ", on_cluster.stdout, re.MULTILINE)
    first, resumed = (done for line, done in outputs.items() if " tune " in line)
    assert "best parameters written to tuned.yaml" in first.stdout and (tmp_path / "tuned.yaml").exists()
    assert "seed by seed" in first.stdout and "resuming tune.db: 3 trials done" in resumed.stderr
    assert "4 trials" in resumed.stdout


def test_the_site_guide_runs_as_written(tmp_path):
    _, outputs = run_as_written("sites.md", tmp_path)
    assert len(outputs) == 3
    check = outputs["python -m robomagellan course maps/competition_field/courses/three_cones/world.yaml "
                    "--png course.png"].stdout
    assert "bonus_2 -> final:" in check and "fastest possible run:" in check
    assert (tmp_path / "course.png").exists()
    assert (tmp_path / "route.png").exists() and (tmp_path / "site.rrd").exists()


def test_the_tutorials_example_mistake_gives_the_diagnostic_it_shows(tmp_path):
    text = (DOCS / "tutorial.md").read_text(encoding="utf-8")
    first = next(body for note, _, body in blocks(text) if note == "file: my_first.fsm")
    shown = next(body for note, lang, body in blocks(text) if lang == "text" and body.startswith("my_first.fsm:"))
    broken = tmp_path / "my_first.fsm"
    broken.write_text(first.replace("go(next_state: approach)", "go(next_state: aproach)"), encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "robomagellan", "check", "my_first.fsm"], cwd=tmp_path,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert shown in done.stdout


def test_every_behaviour_snippet_in_the_docs_that_is_a_whole_file_checks(tmp_path):
    from robomagellan.app import build_library
    from robomagellan.organizational.checker import check_file

    library = build_library()
    checked = 0
    for doc in ("behaviour-language.md", "tutorial.md", "architecture.md"):
        for note, lang, body in blocks((DOCS / doc).read_text(encoding="utf-8")):
            if not re.search(r"^@FSM\s*$", body, re.MULTILINE) or "cone_closer_than" in body:  # the plugin's: see above
                continue
            path = tmp_path / f"{doc}-{checked}.fsm"
            path.write_text(body, encoding="utf-8")
            result = check_file(str(path), library)
            assert result.ok, (doc, [str(p) for p in result.problems])
            checked += 1
    assert checked >= 2


def test_the_architecture_topic_table_lists_every_topic():
    text = (DOCS / "architecture.md").read_text(encoding="utf-8")
    rows = set(re.findall(r"^\| `(/[^`]+)`", text, re.MULTILINE))
    for name in topics.TYPES:
        shown = "/sonar/us1" if name.startswith("/sonar/") else name
        assert shown in rows, f"docs/architecture.md: topic {name} is missing from the table"
        assert f"| `{topics.TYPES[name].__name__}` |" in text


def test_the_docs_link_to_files_that_exist():
    for doc in [ROOT / "README.md", *DOCS.glob("*.md")]:
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", doc.read_text(encoding="utf-8")):
            assert (doc.parent / target).exists(), f"{doc.name}: link to {target} that does not exist"


def test_ci_runs_exactly_the_readmes_test_command():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    quick_start = next(body for _, lang, body in blocks(readme) if lang == "sh").strip().splitlines()
    assert len(quick_start) == 2
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()
    assert ci[-1] == quick_start[1]
