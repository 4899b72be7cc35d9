"""``python -m tmdopt.validate``: the command ``tmdopt validate`` (:mod:`tmdopt.cli.validate`).

Only the command's entry point: the validation itself is :mod:`tmdopt.reproduce.validate`.
"""

if __name__ == "__main__":
    import sys

    from tmdopt.cli.validate import main

    sys.exit(main())
