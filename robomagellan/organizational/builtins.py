"""The controller's own actions and conditions, and the conversion layer's readings.

Names and parameter names are the original robot's (thesis tables 3.1 and
3.2, ``bruce_main_2``), plus the thesis example's odometry calls and a few
additions (``module_ok``/``module_failed``). Actions and conditions that
drive functional modules live next to those modules (``functional/``).

Everything here is level-based and idempotent where the original relied on
it: every line of the current state runs on every tick, so ``add_timer``
creates a timer once and then does nothing.

The robot's readings (sonars, bumper, buttons, wheel odometry) count only
while they are fresh: older than the robot's ``reading_timeout`` (its
profile; 0.5 s on Bruce) a reading says nothing about now, so a condition
on it is false and a variable of it has no value (a line using one reports
it and counts as false). A sonar's reading means what
:func:`robomagellan.robot.sonar_echo` says it means.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..executive import topics
from ..geo.planar import wrap_angle
from ..robot import SonarEcho, sonar_echo
from ..runtime.messages import Bool, Buttons, Odometry
from ..runtime.module import ModuleStatus
from ..runtime.params import Param, ParamType
from ..declarations import ValueKind, action, condition, variable
from .world import coerce

# --- the state machine -----------------------------------------------------


@action("change_state", params=[
    Param("next_state", ParamType.STATE, doc="the state to go to, or last_state / terminate", aliases=("next",))],
    doc="Go to another state at the end of this line (the first change in a tick wins).")
def change_state(ctx, next_state: str) -> None:
    ctx.change_state(next_state)


def _say(ctx, text: str) -> None:
    """Print once per stretch of consecutive ticks (not 20 times a second)."""
    mem = ctx.memory
    if mem.get("tick") != ctx.tick - 1 or mem.get("text") != text:
        ctx.print(text)
    mem["tick"] = ctx.tick
    mem["text"] = text


@action("print", params=[Param("message", ParamType.TEXT, doc="the text to print")],
        doc="Print a message on the run's log (once while the line keeps running).")
def print_message(ctx, message: str) -> None:
    _say(ctx, message)


def _print_variable(type_: ParamType, label: str):
    def run(ctx, value: str) -> None:
        _say(ctx, f"{value} = {coerce(ctx.world.get(value), type_)!r}")

    run.__doc__ = f"Print the value of a {label} world-model variable."
    return run


print_bool = action("print_bool", params=[Param("value", ParamType.VARIABLE, doc="a boolean variable")],
                    doc="Print a boolean world-model variable (once while the line keeps running).")(
    _print_variable(ParamType.BOOLEAN, "boolean"))
print_int = action("print_int", params=[Param("value", ParamType.VARIABLE, doc="an integer variable")],
                   doc="Print an integer world-model variable (once while the line keeps running).")(
    _print_variable(ParamType.INTEGER, "integer"))
print_float = action("print_float", params=[Param("value", ParamType.VARIABLE, doc="a number variable")],
                     doc="Print a number world-model variable (once while the line keeps running).")(
    _print_variable(ParamType.NUMBER, "number"))


# --- timers and counters ---------------------------------------------------

_TIMER = Param("name", ParamType.NAME, doc="the timer's name")
_COUNTER = Param("name", ParamType.NAME, doc="the counter's name")


@action("add_timer", params=[_TIMER], doc="Start a timer unless it already exists.")
def add_timer(ctx, name: str) -> None:
    ctx.world.add_timer(name)


@action("reset_timer", params=[_TIMER], doc="Restart a timer from zero (creating it if needed).")
def reset_timer(ctx, name: str) -> None:
    ctx.world.reset_timer(name)


@condition("check_timer", params=[_TIMER, Param("time", ParamType.NUMBER, doc="seconds", minimum=0.0)],
           doc="True when the timer has run for more than `time` seconds (false if it does not exist).")
def check_timer(ctx, name: str, time: float) -> bool:
    elapsed = ctx.world.elapsed(name)
    return elapsed is not None and elapsed > time


@action("add_counter", params=[_COUNTER], doc="Create a counter at 0 unless it already exists.")
def add_counter(ctx, name: str) -> None:
    ctx.world.add_counter(name)


@action("reset_counter", params=[_COUNTER], doc="Set a counter to 0.")
def reset_counter(ctx, name: str) -> None:
    ctx.world.reset_counter(name)


@action("increment_counter", params=[_COUNTER], doc="Add 1 to a counter (creating it at 0 first).")
def increment_counter(ctx, name: str) -> None:
    ctx.world.increment_counter(name)


@condition("check_counter_bigger", params=[_COUNTER, Param("value", ParamType.INTEGER)],
           doc="True when the counter is greater than `value` (false if it does not exist).")
def check_counter_bigger(ctx, name: str, value: int) -> bool:
    count = ctx.world.counter(name)
    return count is not None and count > value


@condition("check_counter_smaller", params=[_COUNTER, Param("value", ParamType.INTEGER)],
           doc="True when the counter is less than `value` (false if it does not exist).")
def check_counter_smaller(ctx, name: str, value: int) -> bool:
    count = ctx.world.counter(name)
    return count is not None and count < value


# --- comparisons -----------------------------------------------------------


@condition("is_bigger", params=[Param("first", ParamType.NUMBER), Param("second", ParamType.NUMBER)],
           doc="True when first > second (numbers or number variables).")
def is_bigger(ctx, first: float, second: float) -> bool:
    return first > second


_COMPARE_TYPES = ("float", "int", "bool", "v_float", "v_int", "v_bool")
_OPERATORS = ("e", "d", "g", "s", "ge", "se")
_KIND_OF = {
    "float": ValueKind(ParamType.NUMBER, "literal"), "int": ValueKind(ParamType.INTEGER, "literal"),
    "bool": ValueKind(ParamType.BOOLEAN, "literal"), "v_float": ValueKind(ParamType.NUMBER, "variable"),
    "v_int": ValueKind(ParamType.INTEGER, "variable"), "v_bool": ValueKind(ParamType.BOOLEAN, "variable"),
}


def _refine_compare(raw: Mapping[str, str]):
    """Type arg1/arg2 by arg1Type/arg2Type; a literal type with a variable name is a mistake."""
    kinds: dict[str, ValueKind] = {}
    errors: list[tuple[str, str]] = []
    for arg in ("arg1", "arg2"):
        declared = raw.get(f"{arg}Type")
        base = _KIND_OF.get(declared or "")
        if base is None:
            continue
        if base.source == "literal":
            hint = (f"; {arg}Type: {declared} means a literal {declared}: to compare a world-model "
                    f"variable write {arg}Type: v_{declared}")
        else:
            hint = (f"; {arg}Type: {declared} means a world-model variable: "
                    f"for a literal write {arg}Type: {declared[2:]}")
        kinds[arg] = ValueKind(base.type, base.source, hint)
    t1, t2 = raw.get("arg1Type", ""), raw.get("arg2Type", "")
    if t1 in _COMPARE_TYPES and t2 in _COMPARE_TYPES:
        b1, b2 = t1.endswith("bool"), t2.endswith("bool")
        if b1 != b2:
            errors.append(("arg2Type", f"cannot compare {t1} with {t2}: compare numbers with numbers "
                                       "and booleans with booleans"))
        elif b1 and raw.get("comparation") in ("g", "s", "ge", "se"):
            errors.append(("comparation", "booleans can only be compared with e (equal) or d (different)"))
    return kinds, errors


@condition("compare", params=[
    Param("arg1", ParamType.TEXT, doc="a literal or a variable, as arg1Type says"),
    Param("arg2", ParamType.TEXT, doc="a literal or a variable, as arg2Type says"),
    Param("arg1Type", ParamType.CHOICE, doc="float|int|bool = literal, v_float|v_int|v_bool = variable",
          choices=_COMPARE_TYPES),
    Param("arg2Type", ParamType.CHOICE, doc="as arg1Type", choices=_COMPARE_TYPES),
    Param("comparation", ParamType.CHOICE, doc="e ==, d !=, g >, s <, ge >=, se <=", choices=_OPERATORS)],
    refine=_refine_compare,
    doc="Compare two values: arg1 <comparation> arg2, each a literal or a world-model variable.")
def compare(ctx, arg1: Any, arg2: Any, arg1Type: str, arg2Type: str, comparation: str) -> bool:  # noqa: N803
    if comparation == "e":
        return arg1 == arg2
    if comparation == "d":
        return arg1 != arg2
    if comparation == "g":
        return arg1 > arg2
    if comparation == "s":
        return arg1 < arg2
    if comparation == "ge":
        return arg1 >= arg2
    return arg1 <= arg2


# --- modules ---------------------------------------------------------------

_MODULE = Param("name", ParamType.NAME, doc="a module's name (planner, localization, velocity ...)")


@condition("module_ok", params=[_MODULE], doc="True when the module is running and has not failed.")
def module_ok(ctx, name: str) -> bool:
    rt = ctx.runtime
    return rt.has_module(name) and rt.module_named(name).status is not ModuleStatus.FAILED


@condition("module_failed", params=[_MODULE],
           doc="True when the module has failed (its run() raised); false if it is not hosted at all.")
def module_failed(ctx, name: str) -> bool:
    rt = ctx.runtime
    return rt.has_module(name) and rt.module_named(name).status is ModuleStatus.FAILED


# --- the conversion layer's readings ----------------------------------------


def _fresh(ctx, topic: str) -> Any:
    """The latest message on one of the robot's sensor topics while it is fresh, else None."""
    latest = ctx.runtime.bus.latest(topic)
    return None if latest is None else latest.fresh(ctx.world.robot.reading_timeout)


def _sonar_echo(ctx, name: str) -> SonarEcho:
    return sonar_echo(ctx.runtime.bus.latest(topics.sonar_topic(name)), ctx.world.robot.sonar_named(name).timeout)


@condition("us_reading_smaller", params=[
    Param("us_number", ParamType.INTEGER, doc="sonar index, 0 = us1 (right, -90 deg) .. 10 = us11 (left)",
          minimum=0, maximum=10),
    Param("distance", ParamType.NUMBER, doc="metres", minimum=0.0)],
    doc="True when that sonar has a fresh echo closer than `distance` (no echo, no reading, or a stale or "
        "blind one: false).")
def us_reading_smaller(ctx, us_number: int, distance: float) -> bool:
    echo = _sonar_echo(ctx, topics.SONAR_NAMES[us_number])
    return echo.echo and echo.range < distance


@condition("check_touch_sensor", params=[
    Param("min_times", ParamType.INTEGER, 1, "consecutive evaluations with the bumper pressed", minimum=1)],
    doc="True once the bumper has read pressed on `min_times` consecutive evaluations (debounce); a stale "
        "reading is not a press.")
def check_touch_sensor(ctx, min_times: int) -> bool:
    pressed: Bool | None = _fresh(ctx, topics.BUMPER)
    mem = ctx.memory
    mem["count"] = mem.get("count", 0) + 1 if pressed is not None and pressed.data else 0
    return mem["count"] >= min_times


@condition("check_green_button", doc="True while the green panel button is pressed (a stale reading: false).")
def check_green_button(ctx) -> bool:
    buttons: Buttons | None = _fresh(ctx, topics.BUTTONS)
    return buttons is not None and buttons.green


@condition("check_black_button", doc="True while the black panel button is pressed (a stale reading: false).")
def check_black_button(ctx) -> bool:
    buttons: Buttons | None = _fresh(ctx, topics.BUTTONS)
    return buttons is not None and buttons.black


# --- odometry (the thesis example, figure 3.4) -------------------------------

_ODOM_REFERENCE = "odometry.reference"


def _odometry(ctx) -> tuple[float, float, float] | None:
    """(x, y, heading change) in the frame set by set_odometry, from fresh wheel odometry."""
    odom: Odometry | None = _fresh(ctx, topics.ODOM)
    if odom is None:
        return None
    ref = ctx.world.values.get(_ODOM_REFERENCE)
    p = odom.pose
    if ref is None:
        return p.x, p.y, p.theta
    x0, y0, th0, ox, oy = ref
    dx, dy = p.x - x0, p.y - y0
    c, s = math.cos(th0), math.sin(th0)
    return ox + c * dx + s * dy, oy - s * dx + c * dy, wrap_angle(p.theta - th0)


@action("set_odometry",
        params=[Param("x", ParamType.NUMBER, 0.0, "metres"), Param("y", ParamType.NUMBER, 0.0, "metres")],
        doc="Define the robot's current pose as (x, y) heading 0: odometry x is then measured along today's heading.")
def set_odometry(ctx, x: float, y: float) -> None:
    odom: Odometry | None = _fresh(ctx, topics.ODOM)
    if odom is None:
        raise RuntimeError(f"no fresh wheel odometry on {topics.ODOM}")
    p = odom.pose
    ctx.world.set(_ODOM_REFERENCE, (p.x, p.y, p.theta, x, y))


def _need_odometry(ctx) -> tuple[float, float, float]:
    odo = _odometry(ctx)
    if odo is None:
        raise RuntimeError(f"no fresh wheel odometry on {topics.ODOM}")
    return odo


@condition("odometry_x_bigger", params=[Param("value", ParamType.NUMBER, doc="metres")],
           doc="True when odometry x (since set_odometry) is greater than `value`.")
def odometry_x_bigger(ctx, value: float) -> bool:
    return _need_odometry(ctx)[0] > value


@condition("odometry_theta_bigger",
           params=[Param("value", ParamType.NUMBER, doc="degrees", minimum=0.0, maximum=180.0)],
           doc="True when the heading has turned more than `value` degrees (either way) since set_odometry.")
def odometry_theta_bigger(ctx, value: float) -> bool:
    return abs(math.degrees(_need_odometry(ctx)[2])) > value


@variable("odometry.x", ParamType.NUMBER, "odometry x since set_odometry (m)")
def _odometry_x(ctx):
    odo = _odometry(ctx)
    return None if odo is None else odo[0]


@variable("odometry.y", ParamType.NUMBER, "odometry y since set_odometry (m)")
def _odometry_y(ctx):
    odo = _odometry(ctx)
    return None if odo is None else odo[1]


@variable("odometry.theta", ParamType.NUMBER, "heading change since set_odometry (degrees, -180..180)")
def _odometry_theta(ctx):
    odo = _odometry(ctx)
    return None if odo is None else math.degrees(odo[2])


# --- variables: pose, sonars, bumper, buttons --------------------------------


def _pose(ctx) -> Odometry | None:
    """The localization estimate, or fresh wheel odometry when no localization runs."""
    estimate = ctx.runtime.bus.latest(topics.ODOM_FILTERED)
    return _fresh(ctx, topics.ODOM) if estimate is None else estimate.message


def _pose_field(name: str, field: str, doc: str):
    def read(ctx):
        odom = _pose(ctx)
        return None if odom is None else getattr(odom.pose, field)

    return variable(name, ParamType.NUMBER, doc)(read)


pose_x = _pose_field("pose.x", "x", "robot x (m): localization estimate, else wheel odometry")
pose_y = _pose_field("pose.y", "y", "robot y (m): localization estimate, else wheel odometry")
pose_theta = _pose_field("pose.theta", "theta", "robot heading (rad, CCW): localization estimate, else wheel odometry")


def _sonar_variable(name: str):
    def read(ctx):
        echo = _sonar_echo(ctx, name)
        return None if echo.blind else echo.range

    return variable(name, ParamType.NUMBER, f"sonar {name} range (m; inf = no echo; no value while its reading is "
                                            "stale or blind)")(read)


sonars = [_sonar_variable(n) for n in topics.SONAR_NAMES]


def _bumper():
    def read(ctx):
        msg: Bool | None = _fresh(ctx, topics.BUMPER)
        return None if msg is None else msg.data

    return read


def _green(msg: Buttons) -> bool:
    return msg.green


def _black(msg: Buttons) -> bool:
    return msg.black


def _button(pressed):
    def read(ctx):
        msg: Buttons | None = _fresh(ctx, topics.BUTTONS)
        return None if msg is None else pressed(msg)

    return read


sensor_toque = variable("sensor_toque", ParamType.BOOLEAN, "bumper pressed (original name)")(_bumper())
bumper = variable("bumper", ParamType.BOOLEAN, "bumper pressed")(_bumper())
botao_verde = variable("botao_verde", ParamType.BOOLEAN, "green button pressed (original name)")(_button(_green))
button_green = variable("button.green", ParamType.BOOLEAN, "green button pressed")(_button(_green))
botao_preto = variable("botao_preto", ParamType.BOOLEAN, "black button pressed (original name)")(_button(_black))
button_black = variable("button.black", ParamType.BOOLEAN, "black button pressed")(_button(_black))


@action("set_correcao", params=[Param("value", ParamType.BOOLEAN)],
        doc="Set the world-model flag `correcao` (the original's correction request).")
def set_correcao(ctx, value: bool) -> None:
    ctx.world.set("correcao", value)


@variable("correcao", ParamType.BOOLEAN, "the correction flag set by set_correcao (false until set)")
def _correcao(ctx):
    return bool(ctx.world.values.get("correcao", False))
