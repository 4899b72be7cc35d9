"""``python -m tmdopt.road FILE``: read a measured road profile, estimate its PSD and fit ISO 8608.

The command lives in :mod:`tmdopt.cli.road`; the library in :mod:`tmdopt.measured`.
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main(argv=None) -> int:
    """CLI entry point (:mod:`tmdopt.cli.road`); returns the exit code."""
    from tmdopt.cli.road import main as cli_main

    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
