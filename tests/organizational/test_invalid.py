"""A corpus of invalid behaviour files, one distinct mistake each: exact position and message.

Every file under ``data/invalid/`` is a small valid behaviour with one
mistake; ``check`` must report exactly one error, at the line and column
given here, with this message (warnings may follow from the same mistake).
"""

from pathlib import Path

import pytest

from robomagellan.cli import main

DATA = Path(__file__).parent / "data" / "invalid"

CASES = [
    ('action_before_arrow', 22, 2, "'go' is an action: only conditions go before '>>'"),
    ('action_declared_as_condition', 13, 10, "'set_velocity' is an action, not a condition: declare it under @Actions"),
    ('alias_in_both_sections', 13, 3, "'go' is already declared under @Actions (line 2)"),
    ('alias_without_colon', 3, 7, "expected ':' after 'say', found 'print' (write '+ say : library_name'; names are one word of letters, digits and '_')"),
    ('bad_character_in_call_name', 22, 5, "unexpected '-it' after 'say': expected '(' (names are letters, digits and '_')"),
    ('below_minimum', 22, 19, "parameter 'min_times' of touch (check_touch_sensor) must be >= 1, got 0 (consecutive evaluations with the bumper pressed)"),
    ('binary', 2, 20, 'this is a binary file, not a behaviour text (NUL byte at line 2, column 20)'),
    ('body_for_undeclared_state', 25, 3, "body for undeclared state 'extra' (declare it under @States: '+ extra')"),
    ('body_line_outside_fsm', 18, 1, "unexpected text in @States: declarations start with '+' (only @FSM has state bodies)"),
    ('boolean_variable_for_number', 22, 23, "parameter 'time' of after (check_timer) expects a number; variable 'sensor_toque' is boolean"),
    ('call_of_undeclared_alias', 21, 2, "'timre' is not declared in @Actions; did you mean 'timer'?"),
    ('call_without_parentheses', 22, 5, "expected '(' after 'say': a call is written 'say(...)', even without parameters"),
    ('compare_booleans_ordered', 22, 76, 'booleans can only be compared with e (equal) or d (different)'),
    ('compare_literal_type_with_variable', 22, 12, "parameter 'arg1' of cmp (compare): 'pose.x' is not a number; arg1Type: float means a literal float: to compare a world-model variable write arg1Type: v_float"),
    ('compare_number_with_boolean', 22, 54, 'cannot compare float with bool: compare numbers with numbers and booleans with booleans'),
    ('compare_unknown_operator', 22, 71, "parameter 'comparation' of cmp (compare) must be one of e, d, g, s, ge, se; got 'gt'; did you mean 'g'?"),
    ('compare_variable_type_with_literal', 22, 12, "'3' is not a world-model variable; arg1Type: v_float means a world-model variable: for a literal write arg1Type: float"),
    ('condition_after_arrow', 22, 29, "'touch' is a condition: only actions go after '>>' (join conditions with '&&' before '>>')"),
    ('condition_alone_on_a_line', 22, 2, "'touch' is a condition: alone on a line it does nothing; write 'touch(...) >> action(...)'"),
    ('condition_declared_as_action', 6, 9, "'check_green_button' is a condition, not an action: declare it under @Conditions"),
    ('duplicate_alias', 5, 3, "'say' is already declared (line 3)"),
    ('duplicate_section', 15, 1, "section '@Conditions' appears twice (each section at most once; its declarations are still read)"),
    ('duplicate_state', 18, 3, "state 'start' is declared twice"),
    ('empty_file', 1, 1, 'the file is empty: a behaviour needs @States and @FSM sections (see docs/behaviour-language.md)'),
    ('empty_section_name', 15, 1, "missing section name after '@' (one of @Actions, @Conditions, @States, @FSM)"),
    ('integer_expected', 22, 19, "parameter 'min_times' of touch (check_touch_sensor) expects an integer, got '2.5'"),
    ('library_name_used_without_alias', 24, 2, "'set_velocity' is not declared in @Actions (to use the library's action declare it under @Actions: '+ set_velocity : set_velocity')"),
    ('line_before_any_state', 20, 2, "this line belongs to no state: start a state's body with '+ state_name'"),
    ('missing_colon_in_argument', 21, 13, "expected ':' after parameter name 'name' (write 'name: value')"),
    ('missing_fsm_section', 18, 1, "missing section '@FSM' (it holds the state bodies)"),
    ('missing_parameter', 21, 2, "timer (add_timer) needs parameter 'name': name (the timer's name)"),
    ('missing_states_section', 20, 28, "missing section '@States' (it declares the states)"),
    ('missing_value', 21, 14, "missing value for parameter 'name'"),
    ('misspelt_section', 9, 1, "unknown section '@Condition'; did you mean '@Conditions'? (sections: @Actions, @Conditions, @States, @FSM)"),
    ('name_with_space', 21, 14, "parameter 'name' of timer (add_timer) expects a name (letters, digits and '_', not starting with a digit), got 'my timer'"),
    ('no_states', 4, 1, "the behaviour has no states: declare at least one under @States ('+ name') and give it its lines under @FSM"),
    ('non_ascii_digits', 22, 23, "parameter 'time' of after (check_timer) expects a number, got '\u0662': write numbers with the digits 0-9, a '.' and an exponent (e.g. 1500 or 1.5e3), nothing else"),
    ('no_sections', 1, 1, 'the file has no sections: a behaviour needs @States and @FSM sections (see docs/behaviour-language.md)'),
    ('not_utf8', 17, 6, 'the file is not UTF-8 text (byte 0xe7 at line 17, column 6); save it as UTF-8'),
    ('nothing_after_and', 21, 19, "expected a call after '&&'"),
    ('nothing_after_arrow', 22, 28, "expected an action after '>>'"),
    ('number_expected_got_junk', 22, 23, "parameter 'time' of after (check_timer) expects a number or a world-model variable, got '2s'"),
    ('number_expected_got_unknown_name', 22, 23, "parameter 'time' of after (check_timer) expects a number or a world-model variable; 'soon' is neither (python -m robomagellan library lists the variables)"),
    ('number_not_finite', 22, 23, "parameter 'time' of after (check_timer) must be a finite number, got 'nan'"),
    ('old_grammar', 1, 1, 'this file uses the older bruce_main grammar (@Declarations with \'function_name:\' and \'next_state:\' entries), which bruce_main_2 and robomagellan do not read; rewrite it with @Actions, @Conditions, @States and @FSM sections (see docs/behaviour-language.md, "The older bruce_main grammar")'),
    ('parameter_given_twice_by_alias', 22, 52, "parameter 'next_state' of go (change_state) is given twice ('next_state' and 'next' are the same parameter)"),
    ('parenthesis_in_value', 22, 18, "'(' cannot appear in an unquoted value; put the text in double quotes"),
    ('positional_argument', 24, 6, "expected a parameter name, found '1' (parameters are named: 'name: value')"),
    ('quoted_boolean', 21, 13, 'parameter \'value\' of fix (set_correcao) expects true or false or a world-model variable, got "true" (true and false are written without quotes)'),
    ('reserved_state_name', 18, 3, "'terminate' is a reserved target of change_state; choose another state name"),
    ('second_body_for_state', 25, 3, "state 'start' already has a body (line 20); put all its lines under one '+ start'"),
    ('section_line_with_extra_text', 15, 9, "unexpected 'please' after the section name (a section line is just '@Name')"),
    ('sonar_index_out_of_range', 22, 18, "parameter 'us_number' of near (us_reading_smaller) must be between 0 and 10, got 11 (sonar index, 0 = us1 (right, -90 deg) .. 10 = us11 (left))"),
    ('state_declared_with_colon', 17, 9, "a state is declared as '+ state_name'; 'local : library_name' belongs in @Actions and @Conditions"),
    ('state_name_of_two_words', 17, 10, "unexpected 'here' after the state name (a state name is one word of letters, digits and '_'; the state's lines go on the following lines)"),
    ('state_name_starting_with_digit', 18, 3, "'2start' is not a state name (names are letters, digits and '_', not starting with a digit)"),
    ('text_after_call', 21, 17, "unexpected 'extra' after the call; join calls with '&&' and put conditions before '>>'"),
    ('text_after_quoted_value', 22, 20, "unexpected 'there' after the quoted value; expected ',' or ')'"),
    ('three_arrows', 22, 28, "only one '>>' per line: 'conditions >> actions' (a third '>' or a second arrow is an error)"),
    ('trailing_comma', 21, 16, "expected a parameter after ','; remove the trailing ','"),
    ('two_arrows', 22, 52, "only one '>>' per line: 'conditions >> actions' (a third '>' or a second arrow is an error)"),
    ('unclosed_paren', 22, 7, "missing ')': this '(' is never closed"),
    ('unclosed_paren_before_next_call', 21, 7, "missing ')': this '(' is never closed"),
    ('unknown_escape', 22, 17, 'unknown escape \'\\q\' in string (use \\\\ \\" \\n or \\t)'),
    ('unknown_library_action', 3, 9, "unknown action 'prnt'; did you mean 'print'? (python -m robomagellan library lists them)"),
    ('unknown_library_condition', 11, 11, "unknown condition 'check_tuch_sensor'; did you mean 'check_touch_sensor'? (python -m robomagellan library lists them)"),
    ('unknown_parameter', 21, 8, "timer (add_timer) has no parameter 'nam'; did you mean 'name'? (parameters: name)"),
    ('unknown_section', 26, 1, "unknown section '@Variables' (sections: @Actions, @Conditions, @States, @FSM)"),
    ('unknown_state', 22, 44, "'finsh' is not a declared state; did you mean 'finish'?"),
    ('unknown_variable', 21, 12, "unknown world-model variable 'pose.z'; did you mean 'pose.y'?"),
    ('unmatched_close_paren', 21, 16, "unmatched ')'"),
    ('unterminated_string', 22, 15, 'unterminated string: add the closing \'"\''),
]


def test_corpus_is_large_and_complete():
    assert len(CASES) >= 40
    assert sorted(f"{name}.fsm" for name, *_ in CASES) == sorted(p.name for p in DATA.glob("*.fsm"))


@pytest.mark.parametrize("name, line, column, message", CASES, ids=[c[0] for c in CASES])
def test_invalid_file(name, line, column, message, monkeypatch, capsys):
    monkeypatch.chdir(DATA)
    status = main(["check", f"{name}.fsm"])
    out = capsys.readouterr().out
    errors = [text for text in out.splitlines() if ": error: " in text and text.startswith(name)]
    assert status == 2
    assert errors == [f"{name}.fsm:{line}:{column}: error: {message}"]
    # the caret line under the source line points at the reported column
    lines = out.splitlines()
    caret = lines[lines.index(errors[0]) + 2] if name not in ("empty_file",) else None
    if caret is not None:
        assert caret.index("^") == column - 1


def test_a_change_state_to_a_state_with_a_body_but_not_declared_is_refused(monkeypatch, capsys):
    """With an @States section, a body does not declare its state: a transition to it is an error at the
    transition (not only at the body), so the machine is never built with a state @States does not name."""
    from robomagellan.app import build_library
    from robomagellan.organizational.checker import check_source
    from robomagellan.organizational.source import decode_source

    text = (DATA / "body_for_undeclared_state.fsm").read_text().replace("go(next_state: finish)",
                                                                         "go(next_state: extra)")
    result = check_source(decode_source(text.encode(), "t.fsm"), build_library())
    errors = sorted((p.line, p.column, p.message) for p in result.problems if p.is_error)
    assert result.machine is None and errors[0] == (
        22, 44, "'extra' is not a declared state (declare it under @States, or use last_state or terminate)")
