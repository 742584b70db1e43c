"""mdo_ascent: multi-fidelity launch-vehicle trajectory optimization on OpenMDAO and Dymos."""

__version__ = "0.1.0"
