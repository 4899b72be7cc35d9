"""``python -m tmdopt [COMMAND] [options]``: the ``tmdopt`` command (:mod:`tmdopt.cli.main`); without a
command, ``tmdopt table`` (the paper's Eq. 11 TMDs and their H2 ride metrics)."""

import sys

from tmdopt.cli.main import main

sys.exit(main(default="table"))
