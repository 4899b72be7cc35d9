"""``python -m tmdopt.bench``: the command ``tmdopt bench`` (:mod:`tmdopt.cli.bench`)."""

import sys

from tmdopt.cli.bench import main

sys.exit(main())
