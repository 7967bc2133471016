"""The run report: what happened, as JSON (``--report``) and as the summary table.

One :class:`RunReport` carries the whole summary, so the table printed at
the end of ``run``, the JSON file and the copy stored in a rerun recording
(read back by ``inspect``) are the same thing. Ground truth (cones, collisions,
distance) comes from the backend when it has any - the simulator does, the
real robot does not.
"""

from __future__ import annotations

import dataclasses
import math
import resource
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .scoring import ConeOutcome, robogames_score

#: why the run stopped -> the report's ``result`` unless the final cone was touched
_RESULT_OF_END = {"time_limit": "timeout", "terminated": "stopped", "settled": "stopped",
                  "interrupted": "stopped", "error": "error"}


def peak_rss_mb() -> float:
    """This process's peak resident memory, MB (Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def time_per_state(transitions: Sequence[Mapping[str, Any]], initial: str, end_time: float) -> dict[str, float]:
    """Seconds spent in each state, in order of first visit."""
    out: dict[str, float] = {}
    state, since = initial, 0.0
    for t in transitions:
        out[state] = out.get(state, 0.0) + (t["t"] - since)
        state, since = t["to"], t["t"]
    out[state] = out.get(state, 0.0) + max(0.0, end_time - since)
    return {k: round(v, 3) for k, v in out.items()}


def cone_outcomes(truth: Mapping[str, Any]) -> list[ConeOutcome]:
    return [ConeOutcome(c["name"], bool(c["final"]), c.get("bonus"), c.get("touched_at"), bool(c.get("was_moved")),
                        bool(c.get("knocked_over"))) for c in truth.get("cones", [])]


@dataclass(frozen=True)
class RunReport:
    """What happened in one run: the typed report (``as_dict()`` is the JSON of ``--report``)."""

    #: finished (touched the final cone), timeout, stopped or error
    result: str
    #: why the run stopped: terminated, settled, time_limit, interrupted or error
    end_reason: str
    final_state: str
    behaviour: str
    backend: str
    course: str | None
    robot: str | None
    seed: int
    #: the module parameters a --params file gave, by module
    parameters: dict[str, dict[str, Any]]
    #: the modules that failed on the way (their tracebacks are in the diagnostics): not a result to trust
    failed_modules: list[str]
    sim_time_s: float
    wall_time_s: float
    realtime_factor: float | None
    score: float | None
    score_detail: dict[str, Any]
    cones_touched: list[str]
    collisions: list[dict[str, Any]]
    distance_m: float | None
    routes: int
    replans: int
    peak_rss_mb: float
    time_per_state: dict[str, float]
    transitions: list[dict[str, Any]]
    diagnostics: list[dict[str, Any]]
    #: the backend's own figures: its ground truth where it has any
    ground_truth: dict[str, Any]
    #: the bag the run was recorded into (``--record``): its folder, topics and messages; None: not recorded
    recording: dict[str, Any] | None = None
    #: why the ``--report`` file could not be written (the run itself is whole: print its summary, then this);
    #: not part of the JSON
    report_error: str | None = None

    @property
    def failed(self) -> bool:
        """The run ended in an error, or a module failed on the way: not a result to trust (exit status 1)."""
        return self.result == "error" or bool(self.failed_modules)

    def as_dict(self) -> dict[str, Any]:
        """The report as the JSON of ``--report`` holds it (and a recording, and ``inspect`` reads back)."""
        out = dataclasses.asdict(self)
        del out["report_error"]
        if self.recording is None:
            del out["recording"]  # a run without --record says nothing of a recording
        return out


def build_report(*, end_reason: str, final_state: str, initial_state: str, sim_time_s: float, wall_time_s: float,
                 transitions: Sequence[Mapping[str, Any]], truth: Mapping[str, Any], routes: int, goals: int,
                 behaviour: str, backend: str, seed: int, diagnostics: Sequence[Mapping[str, Any]] = (),
                 start_time: float = 0.0, parameters: Mapping[str, Mapping[str, Any]] | None = None,
                 failed_modules: Sequence[str] = ()) -> RunReport:
    """The run's summary (see the module docstring), with the module parameters a --params file gave and the
    modules that failed on the way."""
    cones = cone_outcomes(truth)
    score = robogames_score(cones, start_time)
    touched = sorted((c for c in cones if c.touched_at is not None), key=lambda c: c.touched_at)
    final_touched = any(c.final and c.touched_at is not None for c in cones)
    result = "finished" if final_touched else _RESULT_OF_END.get(end_reason, "stopped")
    collisions = [{"t": c["time"], "x": c["x"], "y": c["y"], "what": c["what"]} for c in truth.get("collisions", [])]
    distance = truth.get("distance_driven", truth.get("distance_m"))
    return RunReport(
        result=result,
        end_reason=end_reason,
        final_state=final_state,
        behaviour=behaviour,
        backend=backend,
        course=truth.get("course"),
        robot=truth.get("robot"),
        seed=seed,
        parameters={name: dict(values) for name, values in (parameters or {}).items()},
        failed_modules=list(failed_modules),
        sim_time_s=round(sim_time_s, 6),
        wall_time_s=round(wall_time_s, 3),
        realtime_factor=round(sim_time_s / wall_time_s, 2) if wall_time_s > 0 else None,
        score=None if score.value is None else round(score.value, 3),
        score_detail={"elapsed_s": None if score.elapsed_s is None else round(score.elapsed_s, 3),
                      "started_at_s": round(start_time, 3), "bonus_counted": list(score.counted),
                      "bonus_void": [{"cone": n, "why": w} for n, w in score.void]},
        cones_touched=[c.name for c in touched],
        collisions=collisions,
        distance_m=None if distance is None else round(float(distance), 3),
        routes=routes,
        replans=max(0, routes - goals),
        peak_rss_mb=round(peak_rss_mb(), 1),
        time_per_state=time_per_state(transitions, initial_state, sim_time_s),
        transitions=[dict(t) for t in transitions],
        diagnostics=[dict(d) for d in diagnostics],
        ground_truth=dict(truth),
    )


#: values that differ between two runs of the same seed (the machine's speed), left out of comparisons
MACHINE_DEPENDENT = ("wall_time_s", "realtime_factor", "peak_rss_mb")


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f} s"


def format_summary(report: Mapping[str, Any]) -> str:
    """The summary table printed at the end of ``run`` (and by ``inspect``)."""
    lines: list[str] = []

    def row(name: str, value: str) -> None:
        lines.append(f"  {name:<15}{value}")

    where = f" on {report['course']}" if report.get("course") else ""
    robot = f", robot {report['robot']}" if report.get("robot") else ""
    lines.append(f"{report['behaviour']}{where}{robot}, seed {report['seed']}")
    result = report["result"]
    why = {"finished": "touched the final cone", "timeout": "time limit reached without the final cone",
           "stopped": f"stopped ({report['end_reason']}) without the final cone",
           "error": f"error ({report['end_reason']})"}.get(result, report["end_reason"])
    if report.get("backend") != "sim" and result != "finished":
        why = f"{report['end_reason']} (no ground truth of cones on the {report.get('backend')} backend)"
    row("result", f"{result}: {why}")
    for name in report.get("failed_modules") or ():  # what it said when it failed: the run is not to trust
        said = next((d["message"] for d in report.get("diagnostics", ())
                     if d.get("source") == name and d.get("level") == "error"), f"module {name} failed")
        row("failed", said)
    given = report.get("parameters") or {}
    if given:  # a run with the team's own module parameters (--params) is not the defaults' run
        row("parameters", ", ".join(f"{m}.{k}={v:g}" if isinstance(v, float) else f"{m}.{k}={v}"
                                    for m, values in given.items() for k, v in values.items()))
    rtf = report.get("realtime_factor")
    rtf_text = f" ({rtf:.0f}x real time)" if rtf else ""
    row("run time", f"{report['sim_time_s']:.1f} s simulated in {report['wall_time_s']:.1f} s{rtf_text}")
    row("final state", report["final_state"])
    touched = report["cones_touched"]
    row("cones touched", ", ".join(touched) if touched else "none")
    if report["score"] is None:
        row("score", "none (the final cone was not touched)")
    else:
        detail = report["score_detail"]
        counted = detail["bonus_counted"]
        mult = {c["name"]: c.get("bonus") for c in report["ground_truth"].get("cones", [])}
        factors = "".join(f" x {mult.get(n)} ({n})" for n in counted)
        void = "".join(f"; {v['cone']} does not count: {v['why']}" for v in detail["bonus_void"])
        since = f" from the start at {detail['started_at_s']:.1f} s" if detail.get("started_at_s") else ""
        row("score", f"{report['score']:.1f}  = {detail['elapsed_s']:.1f} s{since}{factors}{void}  (lower is better)")
    collisions = report["collisions"]
    if not collisions:
        row("collisions", "none")
    else:
        row("collisions", str(len(collisions)))
        for c in collisions:
            row("", f"t={c['t']:.1f} s at ({c['x']:.1f}, {c['y']:.1f}): {c['what']}")
    if report.get("distance_m") is not None:
        row("distance", f"{report['distance_m']:.1f} m")
    row("replans", f"{report['replans']} ({report['routes']} routes)")
    row("peak memory", f"{report['peak_rss_mb']:.0f} MB")
    lines.append("  time per state")
    for state, seconds in report["time_per_state"].items():
        lines.append(f"    {state:<32}{_seconds(seconds)}")
    return "\n".join(lines) + "\n"


def comparable(report: Mapping[str, Any]) -> dict[str, Any]:
    """The report without the figures that depend on the machine's speed."""
    return {k: v for k, v in report.items() if k not in MACHINE_DEPENDENT and not (
        isinstance(v, float) and math.isnan(v))}
