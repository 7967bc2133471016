"""``python -m robomagellan``."""

import os
import sys

from .cli import main

try:
    status = main()
    sys.stdout.flush()
except BrokenPipeError:
    # The reader went away (``... | head``): stop quietly, as command-line tools do. Point stdout
    # at /dev/null so that the interpreter's own flush at exit does not fail on the pipe again.
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    status = 128 + 13  # killed by SIGPIPE, as the shell reports it
sys.exit(status)
