"""Generated benchmark sites: a forest, a maze of fences with gaps, a campus with narrow passages.

300 x 300 m at 0.2 m per cell, drawn with OpenCV into Nav2 occupancy values
(0 free, 100 lethal), seeded so that every run benchmarks the same maps.
"""

from __future__ import annotations

import numpy as np
import cv2

from robomagellan.geo.costmap import CostMap

SIZE_M = 300.0
RESOLUTION = 0.2


def _blank() -> np.ndarray:
    n = int(round(SIZE_M / RESOLUTION))
    return np.zeros((n, n), np.uint8)


def _px(metres: float) -> int:
    return int(round(metres / RESOLUTION))


def _costmap(grid: np.ndarray, name: str) -> CostMap:
    # Drawn with row 0 at the bottom already (y up), as CostMap stores it.
    return CostMap(grid.astype(np.int8), RESOLUTION, (0.0, 0.0, 0.0), extra={"name": name})


def forest(rng: np.random.Generator, trees: int = 400) -> CostMap:
    """Hundreds of round trees, 0.3 to 2.5 m in radius, scattered at random."""
    grid = _blank()
    for _ in range(trees):
        x, y = rng.uniform(5, SIZE_M - 5, 2)
        r = rng.uniform(0.3, 2.5)
        cv2.circle(grid, (_px(x), _px(y)), max(_px(r), 1), 100, -1)
    return _costmap(grid, "forest")


def maze(rng: np.random.Generator, cells: int = 10, loops: float = 0.2, gap_m: float = 3.0,
         fence_m: float = 0.4) -> CostMap:
    """Fences on a 30 m grid; neighbouring cells connect through a gap at a random place in the fence.

    A random spanning tree of the cells (a perfect maze) plus ``loops`` of
    the remaining fences opened too, so several routes exist and the
    shortest goes through a particular sequence of gaps.
    """
    grid = _blank()
    cell = SIZE_M / cells
    thick = max(_px(fence_m), 1)
    open_walls: set[tuple[int, int, int, int]] = set()
    seen = {(0, 0)}
    stack = [(0, 0)]
    while stack:
        cx, cy = stack[-1]
        options = [(cx + dx, cy + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
                   if 0 <= cx + dx < cells and 0 <= cy + dy < cells and (cx + dx, cy + dy) not in seen]
        if not options:
            stack.pop()
            continue
        nx, ny = options[int(rng.integers(len(options)))]
        open_walls.add((min(cx, nx), min(cy, ny), max(cx, nx), max(cy, ny)))
        seen.add((nx, ny))
        stack.append((nx, ny))
    walls = []
    for cx in range(cells):
        for cy in range(cells):
            if cx + 1 < cells:
                walls.append((cx, cy, cx + 1, cy))
            if cy + 1 < cells:
                walls.append((cx, cy, cx, cy + 1))
    for wall in walls:
        if wall not in open_walls and rng.random() < loops:
            open_walls.add(wall)
    for ax, ay, bx, by in walls:
        if bx > ax:  # vertical fence at x = bx * cell, spanning cell ay
            x = bx * cell
            y0, y1 = ay * cell, (ay + 1) * cell
            cv2.line(grid, (_px(x), _px(y0)), (_px(x), _px(y1)), 100, thick)
            if (ax, ay, bx, by) in open_walls:
                g = rng.uniform(y0 + 2, y1 - 2 - gap_m)
                grid[_px(g):_px(g + gap_m), _px(x) - thick:_px(x) + thick + 1] = 0
        else:  # horizontal fence at y = by * cell
            y = by * cell
            x0, x1 = ax * cell, (ax + 1) * cell
            cv2.line(grid, (_px(x0), _px(y)), (_px(x1), _px(y)), 100, thick)
            if (ax, ay, bx, by) in open_walls:
                g = rng.uniform(x0 + 2, x1 - 2 - gap_m)
                grid[_px(y) - thick:_px(y) + thick + 1, _px(g):_px(g + gap_m)] = 0
    return _costmap(grid, "maze")


def campus(rng: np.random.Generator, blocks: int = 5, road_m: float = 12.0, passage_m: float = 2.0) -> CostMap:
    """Blocks of four buildings split by narrow 2 m passages (some closed), between wide roads."""
    grid = _blank()
    block = (SIZE_M - road_m) / blocks - road_m
    for bx in range(blocks):
        for by in range(blocks):
            x0 = road_m + bx * (block + road_m)
            y0 = road_m + by * (block + road_m)
            sx = rng.uniform(0.3, 0.7) * block
            sy = rng.uniform(0.3, 0.7) * block
            cv2.rectangle(grid, (_px(x0), _px(y0)), (_px(x0 + block), _px(y0 + block)), 100, -1)
            # The passages: a cross through the block, each arm open with some probability.
            half = passage_m / 2
            arms = [
                (x0 + sx - half, y0, x0 + sx + half, y0 + sy),
                (x0 + sx - half, y0 + sy, x0 + sx + half, y0 + block),
                (x0, y0 + sy - half, x0 + sx, y0 + sy + half),
                (x0 + sx, y0 + sy - half, x0 + block, y0 + sy + half),
            ]
            for ax0, ay0, ax1, ay1 in arms:
                if rng.random() < 0.75:
                    grid[_px(ay0):_px(ay1), _px(ax0):_px(ax1)] = 0
            if rng.random() < 0.5:
                grid[_px(y0 + sy - half):_px(y0 + sy + half), _px(x0 + sx - half):_px(x0 + sx + half)] = 0
    # A few trees along the roads.
    for _ in range(60):
        x, y = rng.uniform(0, SIZE_M, 2)
        cv2.circle(grid, (_px(x), _px(y)), _px(rng.uniform(0.5, 1.5)), 100, -1)
    return _costmap(grid, "campus")


SITES = {"forest": forest, "maze": maze, "campus": campus}
