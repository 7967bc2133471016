"""Uniform free-cell sampling: every free cell equally likely, never a blocked one, on dense and sparse maps."""

import numpy as np
import pytest

from robomagellan.functional.planner.rrt import FreeCells


@pytest.mark.parametrize("free_share", [0.9, 0.5, 0.1])  # rejection above a quarter free, ranks below
def test_draws_are_free_cells_spread_evenly(free_share):
    rng = np.random.default_rng(11)
    mask = rng.random((60, 70)) < free_share
    cells = FreeCells(mask)
    assert cells.size == mask.sum()
    drawn = cells.draw(rng.random(200_000), rng)
    assert mask.ravel()[drawn].all()
    counts = np.bincount(drawn, minlength=mask.size)[mask.ravel()]
    expected = drawn.size / cells.size
    # each free cell's count is binomial around the same mean: a skew toward some cells would show
    assert counts.min() > 0
    chi2 = ((counts - expected) ** 2 / expected).sum()
    dof = cells.size - 1
    assert abs(chi2 - dof) < 5 * np.sqrt(2 * dof)


def test_ranks_give_the_free_cells_in_order():
    mask = np.zeros((5, 200), bool)
    mask[1, 3] = mask[2, 150] = mask[4, 199] = True
    cells = FreeCells(mask)
    assert cells[np.array([0, 1, 2])].tolist() == [1 * 200 + 3, 2 * 200 + 150, 4 * 200 + 199]
