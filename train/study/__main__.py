"""``python -m forcetrack.train.study``: the study's report (``train.study.report``)."""

import sys

from forcetrack.train.jobs import INTERRUPTED, interruptible
from forcetrack.train.study.report import main

try:
    with interruptible():
        code = main()
except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the staged files are gone, say so in one line
    print("python -m forcetrack.train.study: interrupted", file=sys.stderr)
    code = INTERRUPTED
sys.exit(code)
