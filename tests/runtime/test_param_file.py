"""Module parameters from a YAML file: checked against the modules' declarations, mistakes with file and line."""

import pytest

from robomagellan.fileio import ConfigError
from robomagellan.runtime.module import Module
from robomagellan.runtime.param_file import merged, read_parameter_file
from robomagellan.runtime.params import Param, ParamType


class Mover(Module):
    name = "mover"
    PARAMETER_ORDER = (("min_speed", "max_speed"),)
    PARAMETERS = (Param("max_speed", ParamType.NUMBER, 1.0, "m/s", minimum=0.05),
                  Param("min_speed", ParamType.NUMBER, 0.1, "m/s", minimum=0.0),
                  Param("laps", ParamType.INTEGER, 1),
                  Param("mode", ParamType.CHOICE, "fast", choices=("fast", "slow")),
                  Param("reverse", ParamType.BOOLEAN, False))


class Looker(Module):
    name = "looker"
    PARAMETERS = (Param("rate", ParamType.NUMBER, 15.0),)


MODULES = (Mover, Looker)


def write(tmp_path, text):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


def test_values_are_checked_and_normalised_by_their_declaration(tmp_path):
    path = write(tmp_path, "mover:\n  max_speed: 2\n  laps: 3.0\n  mode: slow\n  reverse: true\nlooker:\n")
    assert read_parameter_file(path, MODULES) == {"mover": {"max_speed": 2.0, "laps": 3, "mode": "slow",
                                                            "reverse": True}}
    value = read_parameter_file(path, MODULES)["mover"]["max_speed"]
    assert type(value) is float


@pytest.mark.parametrize("text, line, says", [
    ("movr:\n  max_speed: 2\n", 1, "field 'movr': no module of that name; did you mean 'mover'? "
                                   "(modules: looker, mover)"),
    ("mover:\n  laps: 2\n  max_sped: 2\n", 3, "field 'mover.max_sped': unknown parameter 'max_sped'; "
                                             "did you mean 'max_speed'?"),
    ("mover:\n  max_speed: fast\n", 2, "field 'mover.max_speed': parameter 'max_speed' expects a number, got 'fast'"),
    ("mover:\n  max_speed: 0.01\n", 2, "field 'mover.max_speed': parameter 'max_speed' must be >= 0.05, got 0.01"),
    ("mover:\n  mode: medium\n", 2, "parameter 'mode' must be one of fast, slow; got 'medium'"),
    ("mover:\n  reverse: 1\n", 2, "parameter 'reverse' expects true or false, got 1"),
    ("mover: 3\n", 1, "field 'mover': expected the module's parameters as 'name: value' lines, got 3"),
    ("mover:\n max_speed: 1\n  laps: 2\n", 3, "is not valid YAML"),
    ("mover:\n  min_speed: 0.5\n  laps: 2\n  max_speed: 0.3\n", 4,
     "field 'mover.max_speed': parameter 'min_speed' (0.5) must be at most 'max_speed' (0.3)"),
    ("mover:\n  max_speed: 0.3\n  min_speed: 0.5\n", 2, "parameter 'min_speed' (0.5) must be at most 'max_speed'"),
])
def test_a_mistake_names_the_file_the_line_and_the_field(tmp_path, text, line, says):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        read_parameter_file(path, MODULES)
    assert str(err.value).startswith(f"{path}:{line}: ") and says in str(err.value)


def test_a_file_that_is_missing_or_not_a_mapping_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="parameter file not found"):
        read_parameter_file(tmp_path / "none.yaml", MODULES)
    with pytest.raises(ConfigError, match="must be a YAML mapping"):
        read_parameter_file(write(tmp_path, "- mover\n"), MODULES)


def test_the_users_values_win_over_the_robot_profiles():
    profile = {"mover": {"max_speed": 0.8, "laps": 2}, "looker": {"rate": 10.0}}
    user = {"mover": {"max_speed": 1.5}, "other": {"x": 1}}
    assert merged(profile, user) == {"mover": {"max_speed": 1.5, "laps": 2}, "looker": {"rate": 10.0},
                                     "other": {"x": 1}}


def test_a_pair_out_of_order_with_a_default_is_refused_when_the_module_is_made_or_reconfigured():
    from robomagellan.runtime import Runtime
    from robomagellan.runtime.params import ParameterError

    path_values = {"min_speed": 1.5}  # alone in a file it is fine: the profile may raise max_speed
    runtime = Runtime(seed=0)
    with pytest.raises(ParameterError, match=r"parameter 'min_speed' \(1.5\) must be at most 'max_speed' \(1\)"):
        Mover(runtime, **path_values)
    mover = Mover(runtime, min_speed=0.2, max_speed=2.0)
    with pytest.raises(ParameterError, match=r"'min_speed' \(0.2\) must be at most 'max_speed' \(0.1\)"):
        mover.configure(max_speed=0.1)
    assert mover.params["max_speed"] == 2.0  # refused whole: nothing changed
    mover.configure(max_speed=0.5, min_speed=0.4)
    assert (mover.params["min_speed"], mover.params["max_speed"]) == (0.4, 0.5)
