"""The one place where tmdopt configures JAX.

tmdopt works in float64 throughout: H2 norms of lightly damped modes, matrix
exponentials over 1 ms steps and finite-difference checks all lose too many
digits in float32. Importing :mod:`tmdopt` (which imports this module first)
sets ``jax_enable_x64``. The only other JAX setting tmdopt makes is the persistent
compilation cache (:mod:`tmdopt.compile_cache`: on for the ``python -m tmdopt.*``
commands, opt-in for the library), which changes no result.

If you need float32 elsewhere in the same process, create arrays with an
explicit ``dtype=jnp.float32``; tmdopt's own functions cast their inputs to
float64.
"""

import jax

jax.config.update("jax_enable_x64", True)

DTYPE = "float64"
