"""``python -m tmdopt.road FILE``: the command ``tmdopt road`` (:mod:`tmdopt.cli.road`): read a
measured road profile, estimate its PSD and fit ISO 8608 (the library: :mod:`tmdopt.roads.measured`)."""

if __name__ == "__main__":
    import sys

    from tmdopt.cli.road import main

    sys.exit(main())
