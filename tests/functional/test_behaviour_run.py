"""A behaviour file drives localization and the trajectory controller end to end (no simulator yet).

The controller runs the file; its actions reach the real modules; the
trajectory's requests go through the velocity arbiter and the command gate
to the synthetic robot, which meets a box on the route.
"""

import math

from robomagellan.app import RunConfig, run
from robomagellan.executive.topics import ROUTE
from robomagellan.sim.synthetic import Box, UnicycleTruth
from robomagellan.runtime.messages import Path, Pose2D

from .helpers import SyntheticBackend

FOLLOW = """A route given from outside; follow it once localized; stop at its end.

@Actions
+ seguir: send_enable_path_follow
+ mudar: change_state
+ parar: set_velocity
+ imprimir: print

@Conditions
+ localizado: odom_ok
+ concluida: route_completed
+ longe: distant_from_route

@States
+ esperar
+ seguir_rota
+ fim

@FSM
+ esperar
\tlocalizado() >> mudar(next: seguir_rota)
+ seguir_rota
\tseguir(value: 1)
\tlonge(distance: 5) >> imprimir(message: longe da rota)
\tconcluida() >> seguir(value: 0) && mudar(next: fim)
+ fim
\tparar(linear: 0, angular: 0)
"""


def test_a_behaviour_follows_a_route_past_a_box_and_stops_at_its_end(tmp_path):
    path = tmp_path / "follow.fsm"
    path.write_text(FOLLOW, encoding="utf-8")
    backend = SyntheticBackend(boxes=[Box(x=6.0, y=0.1, half_length=0.3, half_width=0.5, angle=0.4)],
                               truth=UnicycleTruth(theta=0.0))

    def on_start(runtime, controller):
        async def give_route():
            loc = runtime.module_named("localization")
            while not loc.origin_received:
                await runtime.clock.sleep(0.1)
            # The route in the map frame: from where the robot stands, 12 m east.
            est = loc.estimate()
            runtime.bus.publish(ROUTE, Path(poses=(Pose2D(x=est.x, y=est.y), Pose2D(x=est.x + 12.0, y=est.y))))

        runtime.spawn(give_route(), "route giver")

    outcome = run(RunConfig(behaviour=str(path), time_limit=90.0), backend=backend, on_start=on_start)
    assert outcome.final_state == "fim" and outcome.end_reason == "settled"
    assert [(t["from"], t["to"]) for t in outcome.transitions] == [("esperar", "seguir_rota"), ("seguir_rota", "fim")]
    truth = outcome.ground_truth
    assert truth["min_clearance_m"] > 0.05
    # 12 m east of the start, to the localization's accuracy (GPS 1.5 m) plus the goal tolerance
    assert math.hypot(truth["pose"]["x"] - 12.0, truth["pose"]["y"]) < 4.0
    assert not [d for d in outcome.diagnostics if d["level"] == "error"]
