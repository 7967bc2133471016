"""Every case of the hostile corpus, run through the command line in this process: its exact outcome."""

import pytest

from .corpus import CASES
from .harness import judge, prepare, run_in_process, show


def test_the_corpus_is_large_and_every_case_is_named_once():
    ids = [c.id for c in CASES]
    assert len(ids) >= 300 and len(set(ids)) == len(ids)


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_a_hostile_input_gets_exactly_its_outcome(case, tmp_path):
    prepare(case, tmp_path)
    outcome = run_in_process(case.argv, tmp_path)
    problems = judge(case, outcome)
    assert not problems, "; ".join(problems) + "\n" + show(case, outcome)
