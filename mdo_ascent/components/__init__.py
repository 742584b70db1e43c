"""OpenMDAO components, one discipline per module. Each is an ExplicitComponent with `num_nodes`."""
