"""``python -m tmdopt.optimize``: the command ``tmdopt optimize`` (:mod:`tmdopt.cli.optimize`).

Only the command's entry point (the design card's main job, ``python -m tmdopt.optimize --mu 0.2``):
nothing imports this module, so ``tmdopt.optimize`` stays the tuning function
(:func:`tmdopt.tuning.optimize.optimize`).
"""

if __name__ == "__main__":
    import sys

    from tmdopt.cli.optimize import main

    sys.exit(main())
