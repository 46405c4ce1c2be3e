"""``python -m train.study``: the study's report (``train.study.report``)."""

import sys

from train.study.report import main

sys.exit(main())
