"""``python -m tmdopt.reproduce``: the command ``tmdopt reproduce`` (:mod:`tmdopt.cli.reproduce`)."""

import sys

from tmdopt.cli.reproduce import main

sys.exit(main())
