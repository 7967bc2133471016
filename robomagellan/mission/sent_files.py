"""A run's files, packed to travel with it to a machine that has none of them.

A run is a pure function of its behaviour, course, robot, parameters and
seed. On a cluster (``sweep --scheduler``) the machine that does it has the
project installed but not the team's files, and there is no shared disk: the
behaviour, its plugins, the parameter file, the robot profile when it is a
file, the course's ``world.yaml``, its ``map.yaml``, the map image and the
simulator's layers beside it are read once on the machine that starts the
sweep and sent with every run (a site is tens of kB).

On the worker the files are written once, to a folder named by their digest
(:class:`FileSet`; every later run of that site on that machine reads the
same folder), laid out as they were (a course's name comes from its site's
and its own folder names, a course finds its map by a path relative to it),
and each run is done in a fresh process - as the local pool does it - so that its peak memory is
its own and a crash inside it (a segfault in a native library) is that run's
error row, not a lost worker. Where the report names one of the files it
names it as the machine that sent it does, so the report is the report the
same run makes there.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .run_process import RunProcess
from .sweep import SweepJob


class NotSendable(ValueError):
    """A file of the run cannot be sent as it is (``str()`` says which and what to do)."""


@dataclass(frozen=True)
class FileSet:
    """Files by their place in a folder, and their digest (which names the folder they are written to)."""

    #: (place in the folder, content)
    files: tuple[tuple[str, bytes], ...]
    digest: str

    @classmethod
    def of(cls, files: dict[str, bytes]) -> FileSet:
        h = hashlib.sha256()
        for place, content in sorted(files.items()):
            h.update(place.encode() + b"\0" + len(content).to_bytes(8, "little") + content)
        return cls(tuple(files.items()), h.hexdigest()[:32])

    def folder(self, root: Path | None = None) -> Path:
        """The folder holding these files on this machine, written the first time (whole, or not at all: two
        runs starting at once write two copies and one is kept)."""
        root = root or Path(tempfile.gettempdir()) / f"robomagellan-sent-{os.getuid()}"
        folder = root / self.digest
        if folder.is_dir():
            return folder
        root.mkdir(parents=True, exist_ok=True)
        draft = Path(tempfile.mkdtemp(prefix=f".{self.digest}-", dir=root))
        for place, content in self.files:
            path = draft / place
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)
        try:
            draft.rename(folder)
        except OSError:  # another run's copy is there already
            shutil.rmtree(draft, ignore_errors=True)
        return folder


@dataclass(frozen=True)
class SentFiles:
    """Every file one run reads, by its place in the run's folder, and the job pointing into that folder."""

    #: the files (None once sent apart from the job: ``executors.DaskCluster`` sends them once per site)
    files: FileSet | None
    #: the job with each of its files' paths replaced by their place in the run's folder
    job: SweepJob
    #: (place in the run's folder, the path as the sending machine names it) - to name them so in the report
    names: tuple[tuple[str, str], ...]


def pack(job: SweepJob) -> SentFiles:
    """Read ``job``'s files (raises NotSendable, or ConfigError for a course that does not load)."""
    from ..sim.course import load_course

    files: dict[str, bytes] = {}
    names: dict[str, str] = {}

    def add(place: str, path: Path, name: str) -> str:
        files[place] = path.read_bytes()
        names[place] = name
        return place

    behaviour = add(f"behaviour/{Path(job.behaviour).name}", Path(job.behaviour), job.behaviour)
    plugins = tuple(add(f"plugins/{k}/{Path(p).name}", Path(p), p) for k, p in enumerate(job.plugins))
    parameters = None if job.parameters is None else add(
        f"params/{Path(job.parameters).name}", Path(job.parameters), job.parameters)
    robot = job.robot  # a name: one of the installed package's profiles, the same on every machine
    if Path(robot).is_file():
        robot = add(f"robot/{Path(robot).name}", Path(robot), robot)
    course = load_course(job.course)
    world, map_yaml = course.path, course.site.map_path
    layers = [map_yaml.parent / name for name in ("heights.png", "colors.png") if (map_yaml.parent / name).is_file()]
    image = _map_image(map_yaml)
    for path, key in ((world, "map"), (map_yaml, "image")):
        value = _yaml_value(path, key)
        if value is not None and Path(value).is_absolute():
            raise NotSendable(f"{path}: {key}: {value} is an absolute path, which a worker cannot have: give it "
                              f"relative to {path.name}'s folder so that it can be sent with the run")
    course_files = [world, map_yaml, image, *layers]
    base = Path(os.path.commonpath([str(p.resolve().parent) for p in course_files]))
    for path in course_files:
        place = f"course/{base.name or 'root'}/{path.resolve().relative_to(base)}"
        add(place, path, str(path))
        if path == world:
            course_place = place
    sent = replace(job, behaviour=behaviour, plugins=plugins, parameters=parameters, robot=robot,
                   course=course_place)
    return SentFiles(FileSet.of(files), sent, tuple(names.items()))


def _yaml_value(path: Path, key: str) -> Any:
    from ..fileio import read_yaml

    return read_yaml(path).get(key)


def _map_image(map_yaml: Path) -> Path:
    image = Path(str(_yaml_value(map_yaml, "image")))
    return image if image.is_absolute() else map_yaml.parent / image


def run_sent(job: SweepJob, sent: SentFiles, files: FileSet | None = None) -> dict[str, Any]:
    """Do ``sent``'s run here - its files (``files``, or those in ``sent``) in their folder, the run in a fresh
    process - and return the row that ``run_job(job)`` gives on the machine that sent it."""
    file_set = files or sent.files
    assert file_set is not None, "a run sent without its files"
    folder = file_set.folder()
    here = replace(sent.job, behaviour=str(folder / sent.job.behaviour),
                   plugins=tuple(str(folder / p) for p in sent.job.plugins),
                   parameters=None if sent.job.parameters is None else str(folder / sent.job.parameters),
                   robot=str(folder / sent.job.robot) if (folder / sent.job.robot).is_file() else sent.job.robot,
                   course=str(folder / sent.job.course))
    row = RunProcess(here, [(str(folder / place), name) for place, name in sent.names]).wait()
    return {**row, "behaviour": job.behaviour, "parameters": job.parameters, "version": job.version,
            "course": job.course, "seed": job.seed}
