"""Test-wide settings.

Hypothesis draws the same examples on every run (``derandomize``): a CI run
is then reproducible, and a failure found once is found again. Explore new
examples locally with ``HYPOTHESIS_PROFILE=explore python -m pytest``.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_configure(config):
    """The planner's site cache (``storage/planner_sites.py``) lives in this session's own directory.

    So the suite neither reads tables an earlier checkout built nor leaves
    any behind: the first planner of each map builds, the rest load (both
    paths run). Subprocesses the tests start inherit it.
    """
    if "ROBOMAGELLAN_CACHE" not in os.environ:
        import tempfile

        os.environ["ROBOMAGELLAN_CACHE"] = tempfile.mkdtemp(prefix="robomagellan-test-cache-")
