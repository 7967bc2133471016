"""Controller semantics, tick by tick: the expected trace is written as a comment, then asserted."""

import pytest

from robomagellan.runtime import Module

from robomagellan.organizational.controller import _positional_order

from . import harness
from .harness import HEADER, PERIOD, Trace, recording_library, tick_machine


def line_of(text: str, snippet: str) -> int:
    """1-based line number of the line containing ``snippet``."""
    return next(k for k, line in enumerate(text.split("\n"), 1) if snippet in line)


def machine(states: str, body: str) -> str:
    return HEADER + "@States\n" + "".join(f"+ {s}\n" for s in states.split()) + "@FSM\n" + body


def test_first_change_wins_rest_of_line_runs_later_lines_skipped():
    text = machine("a b c", """+ a
    mark(tag: a1)
    mark(tag: a2) && go(next: b) && mark(tag: a3) && go(next: c)
    mark(tag: a4)
+ b
    mark(tag: b1)
+ c
    mark(tag: c1)
""")
    # tick 1 (state a): a1, a2, a3   -> b (the second change_state, to c, loses; a4 skipped)
    # tick 2 (state b): b1
    # tick 3 (state b): b1
    run = tick_machine(text, 3)
    assert run.trace.by_tick() == {1: ["a1", "a2", "a3"], 2: ["b1"], 3: ["b1"]}
    assert [(t.source, t.target) for t in run.controller.transitions] == [("a", "b")]
    assert run.controller.transitions[0].line == line_of(text, "mark(tag: a2)")


def test_lines_run_in_file_order_and_conditions_are_not_short_circuited():
    text = machine("a b", """+ a
    never(tag: first) && flag(name: f) >> mark(tag: never_runs)
    mark(tag: between)
    flag(name: f) && never(tag: second) >> mark(tag: never_runs_either)
    raise_flag(name: f)
    flag(name: f) >> mark(tag: level)
    flag(name: f) >> mark(tag: still_level)
+ b
""")
    # tick 1: every condition of a line is evaluated even after one is false;
    #         lines run in file order (the original ran unconditional lines first)
    #   never first, flag f=False, between, flag f=False, never second, flag f=True, level,
    #   flag f=True, still_level   (reading the flag does not clear it: level-based)
    run = tick_machine(text, 1)
    assert run.trace.by_tick()[1] == [
        "never first", "flag f=False", "between", "flag f=False", "never second",
        "flag f=True", "level", "flag f=True", "still_level",
    ]


def test_last_state_is_one_level_history():
    text = machine("a b c", """+ a
    mark(tag: a)
    flag(name: in_b) >> go(next: c)
    raise_flag(name: in_b) && go(next: b)
+ b
    mark(tag: b)
    go(next: last_state)
+ c
    mark(tag: c)
    go(next_state: last_state)
""")
    # tick 1 a -> b; tick 2 b -> last_state = a; tick 3 a -> c (flag set); tick 4 c -> last_state = a
    run = tick_machine(text, 4)
    assert [(t.source, t.target) for t in run.controller.transitions] == [
        ("a", "b"), ("b", "a"), ("a", "c"), ("c", "a")]
    assert run.trace.by_tick() == {1: ["a", "flag in_b=False"], 2: ["b"], 3: ["a", "flag in_b=True"], 4: ["c"]}


def test_last_state_before_any_change_is_a_diagnostic_and_stays():
    text = machine("a", "+ a\n    mark(tag: a) && go(next: last_state)\n")
    run = tick_machine(text, 5)
    assert run.controller.current == "a" and run.controller.transitions == []
    assert run.trace.by_tick() == {k: ["a"] for k in range(1, 6)}
    errors = run.errors()
    assert len(errors) == 1  # reported once, not every tick
    assert errors[0].startswith(f"t.fsm:{line_of(text, 'last_state')}:21: error: go (change_state): last_state, but the machine has not")


def test_change_to_the_current_state_is_no_transition():
    run = tick_machine(machine("a", "+ a\n    go(next: a) && mark(tag: x)\n"), 3)
    assert run.controller.transitions == []
    assert run.trace.by_tick() == {1: ["x"], 2: ["x"], 3: ["x"]}


def test_terminate_ends_the_run_cleanly():
    text = machine("a", "+ a\n    count(name: n)\n    more(name: n, value: 2) >> go(next: terminate)\n")
    run = tick_machine(text, 100)
    # counts 1, 2, 3: the third tick's check (3 > 2) fires
    assert run.controller.terminated
    assert run.controller.tick_count == 3
    assert run.runtime.stop_reason == "terminated"
    assert [(t.source, t.target) for t in run.controller.transitions] == [("a", "terminate")]


def test_timers_use_the_runtime_clock_and_a_strict_comparison():
    text = machine("a b", """+ a
    timer(name: t)
    after(name: t, time: 1) >> go(next: b)
+ b
""")
    run = tick_machine(text, 40)
    # the timer starts at tick 1 (t = 0); at t = 1.00 elapsed == 1 is not > 1; t = 1.05 fires
    (transition,) = run.controller.transitions
    assert transition.t == pytest.approx(1.0 + PERIOD, abs=1e-9)
    assert run.controller.tick_count == 40


def test_a_raising_action_is_a_diagnostic_at_its_line_and_the_run_continues():
    text = machine("a", "+ a\n    boom() && mark(tag: after_boom)\n    mark(tag: next_line)\n")
    run = tick_machine(text, 4)
    assert run.trace.by_tick() == {k: ["after_boom", "next_line"] for k in range(1, 5)}
    # the message names the call's line and, for an action from outside the package, where it is written
    plugin = harness.__file__
    defined = line_of(open(plugin, encoding="utf-8").read(), '@action("boom"')
    assert run.errors() == [f"t.fsm:{line_of(text, 'boom()')}:5: error: action boom from {plugin}:{defined} failed: "
                            "ZeroDivisionError: plugin maths"]


def test_an_action_of_a_module_not_running_says_so():
    text = machine("a", "+ a\n    plan()\n")
    run = tick_machine(text, 3)
    (message,) = run.errors()
    assert message.startswith(f"t.fsm:{line_of(text, 'plan()')}:5: error: action plan (request_route_calculation) failed: "
                              "ModuleNotRunning: module planner is not running")


def test_a_variable_of_the_wrong_type_at_run_time_is_a_diagnostic_and_false():
    text = machine("a b", "+ a\n    bigger(first: test.value, second: 1) >> go(next: b)\n+ b\n")

    def feed(controller):
        # tick 1: no value yet; tick 2: a boolean; tick 3: a number (5 > 1 fires)
        world = controller.world
        world.values["raw"] = True if controller.tick_count == 1 else 5.0

    run = tick_machine(text, 3, between=feed)
    where = f"t.fsm:{line_of(text, 'bigger(')}:5"
    assert run.errors() == [
        f"{where}: error: parameter 'first' of bigger (is_bigger): variable 'test.value' has no value yet; "
        "counted as false",
        f"{where}: error: parameter 'first' of bigger (is_bigger): variable 'test.value' holds True "
        "(a boolean), not a number; counted as false",
    ]
    assert [(t.source, t.target) for t in run.controller.transitions] == [("a", "b")]


def test_calls_by_position_and_by_keyword_see_the_same_arguments_and_errors():
    """Library functions are called with positional arguments when their signature allows (faster);
    a keyword-only one goes by keyword. Both see the same values, fail the same way."""
    text = machine("a b", """+ a
    above(tag: p, value: test.value, low: 2) && above_kw(tag: k, value: test.value, low: 2) >> mark(tag: both)
    above(tag: p0, value: 1.5) && above_kw(tag: k0, value: 1.5) >> mark(tag: fixed)
+ b
""")

    def feed(controller):
        controller.world.values["raw"] = [True, 1.0, 5.0, 5.0][controller.tick_count - 1]  # (for the next tick)

    # tick 1: no value yet: both lines' variable reads fail; the fixed line runs (1.5 > 0)
    # tick 2: a boolean: both fail again (another message); tick 3: 1 > 2 is false for both
    # tick 4: 5 > 2 for both: both
    run = tick_machine(text, 4, between=feed)
    assert run.trace.by_tick() == {
        1: ["p0 1.5>0", "k0 1.5>0", "fixed"],
        2: ["p0 1.5>0", "k0 1.5>0", "fixed"],
        3: ["p 1>2", "k 1>2", "p0 1.5>0", "k0 1.5>0", "fixed"],
        4: ["p 5>2", "k 5>2", "both", "p0 1.5>0", "k0 1.5>0", "fixed"],
    }
    errors = [e.split(": error: ", 1)[1] for e in run.errors()]
    by_position = [e for e in errors if "of above:" in e]
    by_keyword = [e.replace("of above_kw:", "of above:") for e in errors if "of above_kw:" in e]
    assert len(by_position) == 2 and by_position == by_keyword
    # and the two did go the two ways
    library = recording_library(Trace())
    assert _positional_order(library.get("above").func, ["tag", "value", "low"]) == ("low", "value", "tag")
    assert _positional_order(library.get("above_kw").func, ["tag", "value", "low"]) is None


class Exploding(Module):
    name = "exploding"
    enabled_at_start = True

    async def run(self):
        await self.clock.sleep(0.12)
        raise RuntimeError("sensor driver crashed")


def test_a_failed_module_is_visible_through_module_failed():
    text = machine("watching recovering", """+ watching
    ok(name: exploding) >> mark(tag: ok)
    failed(name: exploding) >> go(next: recovering)
+ recovering
    mark(tag: recovering)
""")
    run = tick_machine(text, 6, modules=[Exploding])
    # the module fails at t = 0.12: ticks at 0, 0.05, 0.10 see it ok; 0.15 sees it failed
    assert run.trace.by_tick() == {1: ["ok"], 2: ["ok"], 3: ["ok"], 5: ["recovering"], 6: ["recovering"]}
    (transition,) = run.controller.transitions
    assert (transition.source, transition.target) == ("watching", "recovering")
    assert transition.t == pytest.approx(0.15)
    assert any(d.name == "exploding" and "sensor driver crashed" in d.message for d in run.diagnostics)


def test_a_sideways_velocity_is_one_warning_and_the_command_still_goes_out():
    from robomagellan.executive import topics
    from robomagellan.functional.velocity import VelocityArbiter

    text = machine("a", "+ a\n    vel(x: 0.5, y: 0.2, angular: 0)\n").replace("+ plan :", "+ vel : set_velocity\n+ plan :")
    run = tick_machine(text, 5, modules=[VelocityArbiter])
    assert run.errors() == [f"t.fsm:{line_of(text, 'vel(x')}:5: warning: set_velocity: y = 0.2 ignored: this robot "
                            "drives differentially and cannot move sideways"]
    assert run.runtime.bus.latest(topics.CMD_VEL).message.linear == 0.5


def test_a_condition_that_answers_anything_but_true_or_false_is_its_error_and_counts_as_false():
    """bool() of a numpy array raises, of a list is its length: a line's truth is True or False only (a
    numpy boolean is one), and any other answer is the condition's bug, said once at its line."""
    body = "".join(f"    answer(kind: {k}) >> mark(tag: {k})\n" for k in ("array", "list", "none", "numpy_true", "yes"))
    text = machine("a", "+ a\n" + body)
    run = tick_machine(text, 2)
    assert run.trace.by_tick() == {1: ["numpy_true", "yes"], 2: ["numpy_true", "yes"]}
    plugin = harness.__file__
    defined = line_of(open(plugin, encoding="utf-8").read(), '@condition("answer"')
    wrong = (("array", "a value of type ndarray (shape (2,))"), ("list", "a value of type list"),
             ("none", "a value of type NoneType"))
    assert run.errors() == [f"t.fsm:{line_of(text, f'kind: {kind})')}:5: error: condition answer from {plugin}:{defined} "
                            f"returned {what}, not true or false; counted as false" for kind, what in wrong]
