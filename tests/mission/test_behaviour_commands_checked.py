"""A behaviour's own commands (``set_velocity``) near what the sonars cannot see: checked, not driven into.

The sonars look ahead. A behaviour that backs off (``recuar``) or turns on
the spot to look for the cone (``procurar_cone``) drives where they do not
look; on forest_park generated-hard-3 the robot backed off from the final
cone into a mapped tree and then turned on the spot against it (two
contacts). The map knows the tree: the route follower's collision monitor
checks those commands against the map's obstacles where the estimate puts
the robot. Each case is a course of its own (a wall right behind, or right
beside, the robot) and a behaviour that plans a route (so the map is placed)
and then drives the one command; asserted on the simulator's ground truth.
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from robomagellan.app import RunConfig, run
from robomagellan.sim import SimBackend

from ..sim.simkit import write_course

BEHAVIOUR = """Plan a route (the map is placed), then drive one command of the behaviour's own.

@Actions
+ mudar_estado: change_state
+ requisitar_origem: request_set_origin
+ publicar_origem_mapa: publish_map_bottom_left_corner
+ definir_alvo_gps: set_map_path_goal_gps
+ calcular_rota: request_route_calculation
+ calculando_rota: set_calculating_route
+ definir_velocidade: set_velocity

@Conditions
+ botao_preto: check_black_button
+ origem_recebida: check_origin_received
+ rota_calculada: route_calculated

@States
+ esperar_botao
+ esperar_origem
+ configuracao
+ planejar
+ mover

@FSM
+ esperar_botao
\tdefinir_velocidade(linear: 0, angular: 0)
\tbotao_preto() >> mudar_estado(next: esperar_origem)
+ esperar_origem
\trequisitar_origem()
\torigem_recebida() >> mudar_estado(next: configuracao)
+ configuracao
\tpublicar_origem_mapa(latitude: map.bottom_left.latitude, longitude: map.bottom_left.longitude)
\torigem_recebida() >> mudar_estado(next: planejar)
+ planejar
\tdefinir_alvo_gps(latitude: waypoint.latitude, longitude: waypoint.longitude)
\tcalcular_rota()
\tcalculando_rota(value: true)
\trota_calculada() >> calculando_rota(value: false) & mudar_estado(next: mover)
+ mover
\tdefinir_velocidade(linear: LINEAR, angular: ANGULAR)
"""

#: a wall 0.2 m thick at x 9.8..10.0 m, y 5..15 m, on a 20 m x 20 m site
WALL = ((9.8, 5.0, 10.0, 15.0),)


def drive(tmp_path: Path, start: str, linear: float, angular: float, extra: str = "", walls=WALL):
    course = write_course(tmp_path / "site", f"""
time_limit: 40
start: {start}
cones:
  - {{name: final, x: 17.0, y: 10.0, final: true}}
gps: {{cep: 0.3}}
buttons:
  - {{at: 0.5, press: black}}
""" + extra, walls=walls, width_m=20.0, height_m=20.0)
    fsm = tmp_path / "command.fsm"
    fsm.write_text(BEHAVIOUR.replace("LINEAR", str(linear)).replace("ANGULAR", str(angular)), encoding="utf-8")
    backend = SimBackend(course, "bruce")
    report = run(RunConfig(behaviour=str(fsm), time_limit=backend.course.time_limit), backend=backend,
                 out=io.StringIO()).as_dict()
    return report, backend


@pytest.mark.parametrize("start, linear, angular, what", [
    # facing east, the robot's rear 0.15 m from the wall's face: backing off at 0.3 m/s reaches it in 0.5 s
    ("{x: 10.365, y: 10.0, heading: 90}", -0.3, 0.0, "backing off"),
    # facing north, its left side 0.1 m from the wall's face: a turn on the spot swings its corners into it
    ("{x: 10.25, y: 10.0, heading: 0}", 0.0, 0.5, "turning on the spot"),
])
def test_a_behaviours_own_command_does_not_drive_the_robot_into_a_mapped_wall_no_sonar_sees(
        tmp_path, start, linear, angular, what):
    report, backend = drive(tmp_path, start, linear, angular)
    assert report["final_state"] == "mover"  # the command was given (the route was planned, the map placed)
    assert backend.truth.collisions == [], what
    x, _, _ = backend.world.pose()
    assert x > 10.2  # still clear of the wall's face (x = 10)


def test_backing_off_from_a_mapped_wall_ahead_is_driven(tmp_path):
    # the check stops what would hit, not what would not: facing the wall 0.15 m off, backing off moves away
    report, backend = drive(tmp_path, "{x: 10.365, y: 10.0, heading: 270}", -0.3, 0.0)
    assert report["final_state"] == "mover"
    assert backend.truth.collisions == []
    x, _, _ = backend.world.pose()
    assert x > 12.0


@pytest.mark.parametrize("linear, angular, what", [(0.0, 0.6, "turning on the spot (procurar_cone)"),
                                                   (-0.2, 0.0, "backing off (recuar)")])
def test_a_behaviours_own_command_steps_out_of_the_way_of_someone_walking_into_the_robot(
        tmp_path, linear, angular, what):
    """A behaviour's ``set_velocity`` outranks the route follower's, and the person walking at the robot does
    not know it: while someone is about to walk into it, the robot steps out of their way as the route
    follower's dodge would, then the behaviour's command goes on. (Before: only a stopped route follower
    stepped aside; turning on the spot to look for the cone, or backing off slower than they walk, the robot
    was walked into.)"""
    report, backend = drive(tmp_path, "{x: 10.0, y: 10.0, heading: 0}", linear, angular, """
movers:
  - {name: walker, path: [[10.0, 19.0], [10.0, 1.0]], speed: 1.2}
""", walls=())
    assert report["final_state"] == "mover"
    assert backend.truth.collisions == [], what
