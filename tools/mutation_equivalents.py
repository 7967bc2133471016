"""The surviving mutants judged equivalent, and why: what tools/mutation_report.py counts apart from "survived".

Each entry: the mutant's name (mutmut's, without the module), the text its changed line takes (a mutant
renumbered by a change of its function no longer matches, and shows as survived again until looked at
anew), and why no test can tell it from the original - or why the difference is not a rule of the code.
"""

from __future__ import annotations

#: area -> [(mutant, the changed line as the mutant has it, why it is equivalent)]
EQUIVALENT: dict[str, list[tuple[str, str, str]]] = {
    "segment check": [
        *((f"xǁConfigurationSpaceǁ{f}__mutmut_{n}", line,
           "the off-map guard's lower bound moved inside the padding ring: those cells are blocked (-1), so a "
           "point there is refused either way")
          for f, n, line in (("trace", 20, "1.0 <= x < stride"), ("trace", 21, "0.0 < x < stride"),
                             ("trace", 23, "1.0 <= y < self.height + 2"), ("trace", 24, "0.0 < y < self.height + 2"),
                             ("grid_point_free", 9, "1.0 <= x < self._stride"),
                             ("grid_point_free", 10, "0.0 < x < self._stride"),
                             ("grid_point_free", 12, "1.0 <= y < self.height + 2"),
                             ("grid_point_free", 13, "0.0 < y < self.height + 2"))),
        ("xǁConfigurationSpaceǁtrace__mutmut_48", "if r <= _MIN_SPHERE_STEP:",
         "at a clearance of exactly one cell either path is exact: the sphere step jumps by a clearance the disc "
         "guarantees free, the walk steps cell by cell; only the speed differs"),
        *((f"xǁConfigurationSpaceǁtrace__mutmut_{n}", line,
           "di/dj only feed the corner rule, which needs a finite tx and ty: along an axis one of them is inf")
          for n, line in ((67, "di = None"), (68, "di = 1"), (85, "dj = None"), (86, "dj = 1"))),
        ("xǁConfigurationSpaceǁtrace__mutmut_90", "r = tx if tx <= ty else ty", "at tx == ty both give the same r"),
        ("xǁConfigurationSpaceǁtrace__mutmut_95", "abs(tx - ty) < 2.0 * _BOUNDARY_NUDGE",
         "the width of 'within a hair of a corner' (docs/planner.md names no width): differs only for a segment "
         "passing exactly 2e-7 cells from a corner"),
        ("xǁConfigurationSpaceǁtrace__mutmut_97", "abs(tx - ty) <= 3.0 * _BOUNDARY_NUDGE",
         "the same hair, 3e-7 cells wide instead of 2e-7"),
        ("xǁConfigurationSpaceǁtrace__mutmut_112", "s + r <= length - _BOUNDARY_NUDGE",
         "only at s + r == length - nudge exactly: the mutant returns the length a nudge (1e-7 cells) short, "
         "which is the hair the corner rule already treats as the end"),
        ("xǁConfigurationSpaceǁtrace__mutmut_118", "if s > length:",
         "at s == length the walk goes on from the end point: it returns s (the length) if the end cell is "
         "blocked and the length if not - the same value either way"),
    ],
    "collision monitor": [
        *((f"x_free_distance_along__mutmut_{n}", line,
           "gaps are the points' footprint distance, which free_distance works out itself when not given: the "
           "same numbers, more slowly") for n, line in ((26, "gaps=None)[0])"), (34, ")[0])"))),
        ("x_free_rotation__mutmut_10", ") < footprint.radius + margin]",
         "a point exactly at the radius plus the margin can at best come to the margin itself, which the "
         "strict 'gap < threshold' never counts"),
        ("x_free_rotation__mutmut_17", "now[now >= 0.0]",
         "an echo on the outline is dropped from `near` either way, and with `near` empty the answer is "
         "max_angle before `now` is used"),
        ("x_free_rotation__mutmut_26", "now + 1e-9",
         "for an echo already nearer than the margin: a nanometre either side of its present distance"),
        ("x_free_rotation__mutmut_29", "/ (1.0 if direction >= 0 else -1.0)", "dividing by +-1 is multiplying by it"),
        ("x_free_rotation__mutmut_36", "max_angle - 1e-9",
         "drops the 90-degree sample only: free_rotation then says 90 instead of 87 degrees for a hit between "
         "87 and 90; every caller compares it with 5, 10 or 30 degrees"),
        ("x_free_rotation__mutmut_41", "direction > 0",
         "differs for direction 0 only, which no caller passes (each checks |angular| > 1e-6 first)"),
        ("x_free_rotation__mutmut_71", "gap <= threshold", "an exact float tie of a gap and the margin"),
        ("xǁCollisionMonitorǁcheck__mutmut_16", "if (len(points)) or True else points",
         "mirroring an empty (0, 2) array gives the same empty array"),
        ("xǁCollisionMonitorǁcheck__mutmut_17", "points / [-1.0, 1.0]", "dividing by +-1 is multiplying by it"),
        *((f"xǁCollisionMonitorǁcheck__mutmut_{n}", line,
           "a 5 cm sweep step instead of 2.5 cm: 0.15 m is a multiple of both, so the stop decision differs only "
           "for an echo within the margin between two samples - what the margin is there to absorb")
          for n, line in ((33, "self.stop_distance + 0.05, )"),
                          (67, "self.footprint, self.margin, self.stop_distance + 0.05, )"))),
        *((f"xǁCollisionMonitorǁcheck__mutmut_{n}", line,
           "a longer look along the arc: the decision compares the free distance with stop_distance, and a longer "
           "look changes it only above that") for n, line in ((36, "self.stop_distance + 1.05, 0.025)"),
                                                              (69, "self.stop_distance + 1.05, 0.025)"))),
        *((f"xǁCollisionMonitorǁcheck__mutmut_{n}", "if free <= self.stop_distance:",
           "the free distance is a sample less a 2.5 cm step (0.125, 0.15000000000000002, ...), never 0.15 "
           "exactly, but for the one curvature whose quarter turn is exactly 0.15 m long") for n in (38, 71)),
        ("xǁCollisionMonitorǁcheck__mutmut_92", "room > math.radians(10.0)",
         "free_rotation answers in its 3-degree steps (0, 3, ..., 9, 12 ...): never exactly 10 degrees"),
        ("xǁCollisionMonitorǁcheck__mutmut_94", "math.radians(11.0)",
         "in 3-degree steps 9 and 12 degrees fall on the same sides of 10 and 11 (6 does not of 5 and 6: "
         "that mutant is killed)"),
        ("xǁCollisionMonitorǁcheck__mutmut_121", "<= math.radians(5.0)",
         "free_rotation answers in 3-degree steps: never exactly 5 degrees"),
    ],
    "filter gate": [
        *((f"x__inverse_2x2__mutmut_{n}", line,
           "no pivoting, or a pivot on a tie: the innovation covariances are symmetric positive definite, for "
           "which LU is stable without pivoting - the same inverse to rounding (and the docstring promises no "
           "more)") for n, line in ((2, "swapped = None"), (4, "swapped = abs(c) >= abs(a)"))),
        *((f"x__inverse_2x2__mutmut_{n}", "np.linalg.inv(None)",
           "the singular-matrix fallback: an innovation covariance has the fix's (or reading's) positive "
           "definite covariance added, so a zero pivot does not occur") for n in (9, 20)),
        *((f"xǁPoseFilterǁ{f}__mutmut_{n}", "d2 >= gate", "an exact float tie of the distance and the gate")
          for f, n in (("_update", 11), ("_update_unit", 34))),
        *((f"xǁPoseFilterǁ_update__mutmut_{n}", line,
           "the reason of an accepted, not resetting fusion is never read (the module reads refusals' and "
           "resets' reasons only)") for n, line in ((35, "FusionResult(True, None,"), (41, '"XXXX"'))),
        ("xǁPoseFilterǁ_update_unit__mutmut_52", "if not +math.pi <= theta <= math.pi:",
         "wrap_angle leaves an angle in [-pi, pi] as it is: calling it for all of them changes nothing"),
        *((f"xǁPoseFilterǁ_update_unit__mutmut_{n}", line,
           "at exactly +-pi, wrapping gives -+pi: the same heading") for n, line in (
               (53, "if not -math.pi < theta <= math.pi:"), (54, "if not -math.pi <= theta < math.pi:"))),
        *((f"xǁPoseFilterǁ_fuse_position__mutmut_{n}", line,
           "the covariance is read back with tolist() into Python floats: an integer array gives the same "
           "numbers") for n, line in ((12, "dtype=None"), (14, "np.array(m.covariance, )"))),
        ("xǁPoseFilterǁ_fuse_position__mutmut_41", "self._heading_from_motion(s, m, None)",
         "_heading_from_motion does not use its R argument"),
    ],
    "command gate": [
        *((f"xǁCommandGateǁ__init____mutmut_{n}", line,
           "_received is read only once accept() has set it with the twist (before, 'no command yet' answers)")
          for n, line in ((8, "self._received = None"), (9, "self._received = +math.inf"))),
        *((f"xǁCommandGateǁ{f}__mutmut_{n}", line, "None is as false as False wherever it is read")
          for f, n, line in (("__init__", 13, "self.bumper = None"), ("__init__", 15, "self._bumped = None"),
                             ("command", 43, "self._bumped = None"))),
    ],
    "protocol": [
        ("x_cobs_encode__mutmut_29", "start > 1",
         "start is 0 or a multiple of 254: > 0 and > 1 agree"),
        ("x_cobs_decode__mutmut_8", "if code != 0xFF:",
         "sends every frame to the general block decoder, which decodes all COBS the same (more slowly)"),
        ("xǁFrameDecoderǁfeed__mutmut_6", 'cast("b")',
         "tobytes() gives the same bytes whatever the view's item format"),
        ("xǁFrameDecoderǁ_segment__mutmut_2", "self._overflow = None", "None is as false as False where it is read"),
    ],
}


def why_equivalent(area: str, mutant: str, changed: list[str]) -> str | None:
    """Why ``mutant`` of ``area`` is equivalent, if it is listed and its change is still the one judged."""
    for name, line, why in EQUIVALENT.get(area, ()):
        if name == mutant and any(d.startswith("+") and line in d for d in changed):
            return why
    return None
