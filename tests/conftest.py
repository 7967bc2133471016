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
