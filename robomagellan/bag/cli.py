"""``python -m robomagellan replay LOG [BEHAVIOUR.fsm]``: a recorded bag through the robot's software.

The bag's readings drive the functional modules and the behaviour, open
loop, on the virtual clock (:mod:`.replay`); the report says what each
module did - fixes fused and rejected, detections, routes and replans, the
state machine's transitions - and, for this robot's own bags, where the
replayed commands, track and decisions differ from the recorded ones.

``--params NEW.yaml --baseline-params OLD.yaml`` replays the bag twice and
shows the two side by side: tuning from a real day's data. Bad input (no
such bag, a bag cut short, a mapping to a topic the bag does not have, a
type that cannot be read) is one line and exit status 2; a bag cut short
still replays up to where it breaks, and says so.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..cli import EXIT_BAD_INPUT, EXIT_OK, add_params_option, add_plugin_option
from ..fileio import write_json
from .reader import BagError, BagFile, open_bag

#: the behaviour a replay runs when none is given and the bag does not carry one
IDLE_BEHAVIOUR = Path(__file__).resolve().parent.parent / "data" / "behaviours" / "replay.fsm"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", metavar="LOG", help="the bag: a ROS 2 bag folder (MCAP or sqlite3), a .mcap or .db3 file, "
                                              "a ROS 1 .bag file, or a GPS receiver's NMEA log (played through the GPS "
                                              "module at 9600 baud)")
    p.add_argument("behaviour", metavar="BEHAVIOUR.fsm", nargs="?",
                   help="the behaviour to run on it (default: the one the bag recorded, or none: the modules only)")
    p.add_argument("--map-topics", metavar="MAP.yaml",
                   help="a foreign bag's topics as this robot's (e.g. '/imu/data: {to: /imu}'; see docs/replay.md)")
    add_params_option(p)
    p.add_argument("--baseline-params", metavar="OLD.yaml",
                   help="replay a second time with these parameters ('none': the defaults) and compare side by side")
    p.add_argument("--report", metavar="FILE.json", help="write the replay's report (both, with --baseline-params)")
    p.add_argument("--rerun", default="off", metavar="TARGET",
                   help="stream the replay to rerun: off (default), spawn, save:FILE.rrd, connect[:URL]")
    p.add_argument("--realtime", action="store_true", help="pace the replay to the wall clock")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_plugin_option(p)


@dataclass
class ReplayResult:
    """One replay of a bag: the run's report with the replay's own section."""

    report: dict[str, Any]
    wall_s: float

    @property
    def replay(self) -> dict[str, Any]:
        return self.report["replay"]


def replay_once(bag_path: str, args: argparse.Namespace, parameters: str | None, workdir: Path,
                label: str) -> ReplayResult:
    """Open the bag afresh and replay it once (raises BagError, SetupError, ConfigError)."""
    from ..app import RunConfig, run
    from ..viz.target import ViewerTarget
    from .mapping import read_topic_map
    from .nmea_replay import NmeaReplayBackend, is_nmea_log
    from .replay import ReplayBackend

    if is_nmea_log(bag_path):
        if args.map_topics:
            raise BagError(f"{bag_path}: an NMEA log is a GPS receiver's stream: it takes no --map-topics")
        backend: Any = NmeaReplayBackend(bag_path)
        bag = BagFile(Path(bag_path), "NMEA log", {}, {}, 0, round(backend.duration * 1e9), None)  # type: ignore[arg-type]
    else:
        bag = open_bag(bag_path)
        mapping = read_topic_map(args.map_topics) if args.map_topics else None
        backend = ReplayBackend(bag, mapping)
    behaviour = _behaviour(args.behaviour, bag, workdir)
    if parameters is None and args.baseline_params is None:
        parameters = _recorded_parameters(bag, workdir)
    seed = int(bag.metadata.get("seed", "0") or 0)
    viewer = ViewerTarget.parse(args.rerun if label != "baseline" else "off")
    kept: dict[str, Any] = {}
    # This robot's bag ends as its run did (the time limit, or at rest in a final state): the replay ends the
    # same way at the same instant. Any other bag ends with its last reading.
    mirror = bag.own and args.behaviour is None
    time_limit = _recorded_time_limit(bag) if mirror else None
    config = RunConfig(behaviour=behaviour, seed=seed, time_limit=time_limit or bag.duration + 1.0,
                       realtime=args.realtime, plugins=args.plugin, settle=1.0 if mirror else math.inf,
                       rerun=viewer, progress=not args.quiet, parameters=parameters)
    started = time.perf_counter()
    outcome = run(config, backend=backend, on_start=lambda rt, ctl: kept.update(runtime=rt))
    wall = time.perf_counter() - started
    report = outcome.as_dict()
    report["replay"] = _replay_section(backend, kept["runtime"], bag, behaviour, parameters, wall)
    return ReplayResult(report, wall)


def _recorded_time_limit(bag: BagFile) -> float | None:
    try:
        limit = float(bag.metadata.get("time_limit", ""))
    except ValueError:
        return None
    return limit if limit > 0 and math.isfinite(limit) else None


def _behaviour(given: str | None, bag: BagFile, workdir: Path) -> str:
    if given is not None:
        return given
    text = bag.metadata.get("behaviour_text")
    if text:
        path = workdir / Path(bag.metadata.get("behaviour", "recorded.fsm")).name
        path.write_text(text, encoding="utf-8")
        return str(path)
    return str(IDLE_BEHAVIOUR)


def _recorded_parameters(bag: BagFile, workdir: Path) -> str | None:
    """The recorded run's --params values, as a file (JSON is YAML), so the replay runs with them too."""
    try:
        values = json.loads(bag.metadata.get("parameters", "{}"))
    except ValueError:
        return None
    if not values:
        return None
    path = workdir / "recorded-parameters.yaml"
    path.write_text(json.dumps(values), encoding="utf-8")
    return str(path)


def _replay_section(backend: Any, runtime: Any, bag: BagFile, behaviour: str, parameters: str | None,
                    wall: float) -> dict[str, Any]:
    out = backend.summary()
    out.setdefault("replayed", {})
    out.setdefault("replayed_until_s", 0.0)
    out["behaviour"] = behaviour
    out["parameters"] = parameters
    out["own_bag"] = bag.own
    replayed_s = backend.module.last_time if backend.module is not None else 0.0
    out["replayed_s"] = replayed_s
    out["wall_s"] = wall
    out["speed"] = replayed_s / wall if wall > 0 else math.inf
    from ..functional.localization import LocalizationModule

    loc = runtime.modules.get(LocalizationModule.name)
    if loc is not None:
        track = backend.comparison.track if backend.comparison is not None else []
        length = sum(math.hypot(b.pose.x - a.pose.x, b.pose.y - a.pose.y)
                     for (_, a), (_, b) in zip(track, track[1:]) if a.frame_id == b.frame_id)
        final = track[-1][1] if track else None
        out["localization"] = {
            **dict(loc.counts), "mode": loc.last_report.get("mode", "no_origin"),
            "final": None if final is None else {"t": track[-1][0], "x": final.pose.x, "y": final.pose.y,
                                                 "theta_deg": math.degrees(final.pose.theta),
                                                 "frame": final.frame_id, "sigma_m": final.position_sigma},
            "track_m": length}
        # the estimate at every tick, for comparing two replays (--baseline-params)
        out["estimates"] = [(t, m.pose.x, m.pose.y) for t, m in track]
    if backend.comparison is not None:
        cones = backend.comparison.cones
        out["vision"] = {"detections": sum(c.found for _, c in cones), "frames_answered": len(cones)}
        routes = [r for _, r in backend.comparison.routes if r.poses]
        out["planner"] = {"routes": len(routes)}
    return out


def format_replay(result: ReplayResult) -> str:
    """The replay's summary: what was replayed, what each module did, what differs from the recording."""
    r, rep = result.report, result.replay
    lines = [f"replay of {rep['bag']} ({rep['bag_kind']}, {rep['bag_duration_s']:.1f} s"
             f"{', recorded by this robot' if rep['own_bag'] else ''})"]
    messages = sum(rep.get("replayed", {}).values())
    lines.append(f"  replayed        {rep['replayed_s']:.1f} s in {rep['wall_s']:.1f} s ({rep['speed']:.0f}x real "
                 f"time), {messages} messages on {len(rep.get('replayed', {}))} topics")
    if "broken" in rep:
        lines.append(f"  cut short       {rep['broken']}")
    if "error" in rep:
        lines.append(f"  stopped         {rep['error']}")
    gps = rep.get("gps")
    if gps is not None:
        lines.append(f"  gps module      {gps['sentences']} sentences ({gps['checksum_errors']} bad checksums, "
                     f"{gps['garbage_bytes']} bytes of garbage): {gps['epochs']} epochs, {gps['fixes']} fixes, "
                     f"{gps['no_fix_epochs']} without a fix")
    lines.append(f"  behaviour       {rep['behaviour']}" + (f", parameters {rep['parameters']}"
                                                            if rep.get("parameters") else ""))
    loc = rep.get("localization")
    if loc is not None:
        lines.append(f"  localization    fixes: {loc['gps']} received, {loc['fused_fixes']} fused, "
                     f"{loc['rejected_fixes']} rejected as outliers, {loc['origin_fixes']} for the origin, "
                     f"{loc['no_fix']} without a fix; headings rejected {loc['rejected_headings']}; "
                     f"resets {loc['resets']}; mode {loc['mode']}")
        final = loc.get("final")
        if final is not None:
            lines.append(f"                  final pose x {final['x']:.2f} m, y {final['y']:.2f} m, heading "
                         f"{final['theta_deg']:.1f} deg ({final['frame']} frame, 1-sigma {final['sigma_m']:.2f} m); "
                         f"track {loc['track_m']:.1f} m")
    if "vision" in rep:
        lines.append(f"  vision          {rep['vision']['detections']} detections")
    lines.append(f"  planner         {rep['planner']['routes']} routes ({r['replans']} replans)")
    transitions = r.get("transitions", [])
    lines.append(f"  state machine   {len(transitions)} transitions, final state {r.get('final_state')}")
    decisions = rep.get("decisions")
    if decisions is not None:
        if decisions["same"]:
            lines.append(f"                  the same {decisions['recorded']} transitions as recorded, at the same "
                         "instants")
        else:
            d = decisions["first_difference"]
            lines.append(f"                  differs from the recording at transition {d['index'] + 1}: recorded "
                         f"{d['recorded'] or 'none'}, replayed {d['replayed'] or 'none'}")
    cmd = rep.get("commands")
    if cmd is not None:
        if cmd["differing"] == 0:
            lines.append(f"  commands        {cmd['compared']} of {cmd['recorded']} recorded /cmd_vel compared: "
                         "all the same")
        else:
            spans = ", ".join(f"{s['from']:.2f}-{s['to']:.2f} s" for s in cmd["differ_at"][:6])
            more = f" and {len(cmd['differ_at']) - 6} more" if len(cmd["differ_at"]) > 6 else ""
            lines.append(f"  commands        {cmd['differing']} of {cmd['compared']} compared /cmd_vel differ "
                         f"(largest {cmd['largest_difference']:.3f}): at {spans}{more}")
    track = rep.get("track")
    if track is not None:
        lines.append(f"  track           {track['compared']} recorded estimates compared: {track['identical']} "
                     f"identical, largest distance {track['largest_distance_m']:.3f} m")
    return "\n".join(lines) + "\n"


def format_side_by_side(new: ReplayResult, old: ReplayResult, new_label: str, old_label: str) -> str:
    """The two replays' figures in two columns (new, baseline) and what changed."""
    def row(name: str, a: Any, b: Any) -> str:
        return f"  {name:<24}{a!s:>22}{b!s:>22}"

    def figures(res: ReplayResult) -> dict[str, Any]:
        rep, loc = res.replay, res.replay.get("localization", {})
        final = loc.get("final") or {}
        return {"fixes fused": loc.get("fused_fixes"), "fixes rejected": loc.get("rejected_fixes"),
                "headings rejected": loc.get("rejected_headings"), "position resets": loc.get("resets"),
                "final x (m)": f"{final.get('x', math.nan):.2f}", "final y (m)": f"{final.get('y', math.nan):.2f}",
                "final 1-sigma (m)": f"{final.get('sigma_m', math.nan):.2f}",
                "track (m)": f"{loc.get('track_m', math.nan):.1f}", "routes": rep.get("planner", {}).get("routes"),
                "detections": rep.get("vision", {}).get("detections"),
                "transitions": len(res.report.get("transitions", [])), "final state": res.report.get("final_state")}

    a, b = figures(new), figures(old)
    lines = [f"replay of {new.replay['bag']}: {new_label} against {old_label}",
             row("", new_label[-22:], old_label[-22:])]
    lines += [row(k, a[k], b[k]) for k in a]
    lines.append(f"  {'track apart':<24}{_tracks_apart(new, old)}")
    lines.append(f"  {'decisions':<24}{_decisions_apart(new, old)}")
    return "\n".join(lines) + "\n"


def _tracks_apart(new: ReplayResult, old: ReplayResult) -> str:
    a, b = new.replay.get("estimates", []), old.replay.get("estimates", [])
    theirs = {t: (x, y) for t, x, y in b}
    dists = [math.hypot(x - theirs[t][0], y - theirs[t][1]) for t, x, y in a if t in theirs]
    if not dists:
        return "no common instants"
    worst = max(range(len(dists)), key=dists.__getitem__)
    return f"largest {dists[worst]:.2f} m (at {a[worst][0]:.1f} s), mean {sum(dists) / len(dists):.2f} m"


def _decisions_apart(new: ReplayResult, old: ReplayResult) -> str:
    a, b = new.report.get("transitions", []), old.report.get("transitions", [])
    for k, (x, y) in enumerate(zip(a, b)):
        if (x["from"], x["to"]) != (y["from"], y["to"]) or abs(x["t"] - y["t"]) > 1e-9:
            return (f"differ from transition {k + 1}: {x['from']} -> {x['to']} at {x['t']:.2f} s against "
                    f"{y['from']} -> {y['to']} at {y['t']:.2f} s")
    if len(a) != len(b):
        return f"the same first {min(len(a), len(b))} transitions, then {len(a)} against {len(b)}"
    return f"the same {len(a)} transitions at the same instants"


def main(args: argparse.Namespace) -> int:
    import logging

    from ..app import SetupError
    from ..fileio import ConfigError
    from ..viz.target import ViewerTarget, ViewerTargetError

    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)  # diagnostics are printed by the run
    try:
        ViewerTarget.parse(args.rerun)
    except ViewerTargetError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.baseline_params is not None and args.params is None:
        print("--baseline-params OLD.yaml compares with --params NEW.yaml: give --params too", file=sys.stderr)
        return EXIT_BAD_INPUT
    with tempfile.TemporaryDirectory(prefix="replay-") as tmp:
        workdir = Path(tmp)
        try:
            new = replay_once(args.log, args, args.params, workdir, "new")
            old = None
            if args.baseline_params is not None:
                baseline = None if args.baseline_params == "none" else args.baseline_params
                old = replay_once(args.log, args, baseline, workdir, "baseline")
        except (BagError, SetupError, ConfigError) as exc:
            print(exc, file=sys.stderr)
            return EXIT_BAD_INPUT
    sys.stdout.write(format_replay(new))
    if old is not None:
        sys.stdout.write("\n" + format_replay(old) + "\n")
        sys.stdout.write(format_side_by_side(new, old, args.params, args.baseline_params))
    if args.report is not None:
        document = new.report if old is None else {"new": new.report, "baseline": old.report}
        try:
            write_json(args.report, document, default=str)
        except OSError as exc:
            print(f"--report {args.report}: cannot be written ({exc.strerror})", file=sys.stderr)
            return EXIT_BAD_INPUT
    return EXIT_OK
