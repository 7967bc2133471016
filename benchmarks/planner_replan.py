"""A replan's temporary obstacles on the competition field: the windowed C-space update against a rebuild.

When the behaviour inserts sonar echoes, the planner's worker paints their
discs into a grid and derives the C-space with them before it searches; the
main loop waits for that at the replan's due time. This prints the CPU time
per replan of the update (``ConfigurationSpace.with_obstacles``) and of the
fresh build it must equal, over obstacle sets around random free cells (in
the open and beside mapped obstacles), and checks that both agree.

    python benchmarks/planner_replan.py [--sets 20] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from robomagellan.functional.planner.cspace import ConfigurationSpace, InflationSettings
from robomagellan.functional.planner.obstacles import disc_cells
from robomagellan.geo.costmap import load_map

FIELD = Path(__file__).resolve().parents[1] / "maps" / "competition_field" / "map.yaml"


def obstacle_sets(cs: ConfigurationSpace, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Sonar-like insertions: nine 1 m discs on an arc 2 m ahead of a free cell, half of them beside a wall."""
    beside = cs.free & ~np.roll(cs.free, 1, axis=1)
    beside[:, 0] = False
    pools = (np.argwhere(cs.free), np.argwhere(beside))
    out = []
    for k in range(count):
        pool = pools[k % 2]
        j, i = pool[rng.integers(len(pool))]
        x, y = cs.to_map(i + 0.5, j + 0.5)
        heading = rng.uniform(-np.pi, np.pi)
        angles = heading + np.linspace(-0.6, 0.6, 9)
        centres = np.column_stack([x + 2.0 * np.cos(angles), y + 2.0 * np.sin(angles)])
        out.append(disc_cells(cs.costmap, centres, 1.0))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    costmap = load_map(FIELD)
    cs = ConfigurationSpace(costmap, InflationSettings())
    sets = obstacle_sets(cs, args.sets, np.random.default_rng(0))

    def rebuild(extra: np.ndarray) -> ConfigurationSpace:
        return ConfigurationSpace(costmap, cs.settings, extra_obstacles=extra)

    for name, build in (("update (with_obstacles)", cs.with_obstacles), ("rebuild (fresh C-space)", rebuild)):
        began = time.process_time()
        for _ in range(args.repeats):
            for extra in sets:
                build(extra)
        per_call = (time.process_time() - began) / (args.repeats * len(sets))
        print(f"{name:26s} {per_call * 1e3:7.2f} ms CPU per replan")
    same = all(np.array_equal(cs.with_obstacles(e).component, rebuild(e).component)
               and cs.with_obstacles(e)._safe == rebuild(e)._safe for e in sets)
    print("update == rebuild:", same)


if __name__ == "__main__":
    main()
