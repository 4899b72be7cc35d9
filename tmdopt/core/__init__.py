"""Core utilities: argument checks, atomic files, small linear algebra, dispatch, the compile cache."""
