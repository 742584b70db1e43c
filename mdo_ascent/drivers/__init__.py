"""Optimizer drivers: `IpoptDriver` (IPOPT through cyipopt) and `make_driver`."""
from mdo_ascent.drivers.ipopt import IpoptDriver, make_driver, DEFAULT_OPT_SETTINGS

__all__ = ['IpoptDriver', 'make_driver', 'DEFAULT_OPT_SETTINGS']
