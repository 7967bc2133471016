"""What an executed run leaves: its typed report, stored in the recording and written as JSON."""

from __future__ import annotations

import dataclasses

from ..fileio import write_json
from ..mission.report import RunReport, build_report, format_summary
from .assembly import RunContext
from .execution import Execution


def report_of(run: RunContext, execution: Execution) -> RunReport:
    """The run's report, from what the controller, the route counter and the backend saw."""
    truth = run.backend.summary()
    controller = run.controller
    return build_report(
        end_reason=execution.end_reason, final_state=controller.current, initial_state=run.machine.initial,
        sim_time_s=execution.ended_at, wall_time_s=execution.wall_time,
        transitions=[t.as_dict() for t in controller.transitions], truth=truth,
        routes=run.routes.routes, goals=run.routes.goals, behaviour=run.config.behaviour, backend=run.backend.name,
        seed=run.config.seed, diagnostics=run.diagnostics, start_time=truth.get("start_time", 0.0),
        parameters=run.parameters, failed_modules=[n for n, m in run.runtime.modules.items() if m.failed],
    )


def write_outputs(run: RunContext, execution: Execution) -> RunReport:
    """Build the report, store it in the recording (if any) and write ``--report`` (if asked)."""
    report = report_of(run, execution)
    if run.recorder is not None:
        report = dataclasses.replace(report, recording=run.recorder.summary())
    as_json = report.as_dict()
    if run.viewer is not None:
        problem = run.viewer.finish(as_json, format_summary(as_json))
        if problem:
            run.out.write(problem + "\n")
    if run.config.report is not None:
        try:
            write_json(run.config.report, as_json)
        except OSError as exc:  # a full disk, a folder gone: the run is not lost, its summary is still printed
            report = dataclasses.replace(report, report_error=f"--report {run.config.report}: the report could not "
                                                              f"be written ({exc.strerror or exc}); the run's summary "
                                                              "is above")
    return report
