"""Linear systems: the model builder, H2 norms (with delays), Riccati equations, discretization."""
