"""What the command does, in its own process only, about its dependencies' import-time costs and noise
(`main` calls these before a command runs): matplotlib's backend, OpenMDAO's report plugins, the modOpt driver's
matplotlib, SMT's neural-network dependency, warnings that say nothing about the user's run. A library must not
do any of this: a user's own script may want OpenMDAO's reports or another backend."""
from __future__ import annotations

import sys
import types


#: Warnings of the dependencies that say nothing about the user's run (OpenMDAO 3.45, Dymos 1.15): the
#: model-level DirectSolver always puts the whole model in the iteration (intended here), and Dymos imports
#: OpenMDAO's deprecated INF_BOUND.
_QUIET_WARNINGS = ("The top level group has a nonlinear solver that computes gradients",
                   "The INF_BOUND sentinel in OpenMDAO is deprecated")


def _headless_matplotlib():
    """Matplotlib's Agg backend for the command (``MPLBACKEND=Agg``) unless the user chose one: it writes PNG
    files only, and never through pyplot (plots/base.py). Without a choice, OpenMDAO 3.45's ``openmdao.api``
    asks matplotlib for its backend while it is imported (drivers/modopt_driver.py), and matplotlib then
    imports pyplot and its figure machinery to resolve it: in a single solve, whose figures the figure server
    draws, that was the only import of them left in the command's process (docs/drivers.md). Where modOpt is
    missing that module no longer sees matplotlib at all (`_modopt_driver_without_matplotlib`); the choice still
    matters where modOpt is installed, for the ladder's figures and for the processes the command starts, which
    inherit it (an aero code's own figures: Agg too)."""
    import os
    if "matplotlib" not in sys.modules:
        os.environ.setdefault("MPLBACKEND", "Agg")


def _no_report_plugins():
    """Every problem a command builds has OpenMDAO's reports off (`trajectory.new_problem`), but OpenMDAO 3.45's
    first ``om.Problem()`` loads every report plugin whatever its ``reports`` (the 'openmdao_report' entry
    points: OpenMDAO's own and Dymos'), importing their modules, matplotlib.pyplot among them: 0.4-0.6 s of
    every command that builds a problem (docs/drivers.md). The command's process marks them loaded. Only here:
    a library must not, a user's own problems may want their reports."""
    try:
        from openmdao.utils import reports_system
    except ImportError:         # pragma: no cover - OpenMDAO is a dependency
        return
    if hasattr(reports_system, "_plugins_loaded"):
        reports_system._plugins_loaded = True


def _modopt_driver_without_matplotlib():
    """OpenMDAO 3.45's ``openmdao.api`` imports ``drivers/modopt_driver.py``, which imports matplotlib (to put
    its backend back after importing modOpt, which would change it) before it finds modOpt missing: 0.15-0.2 s
    of matplotlib and its dependencies in every command that builds a problem, whose figures the figure server
    draws in another process (docs/drivers.md). Where modOpt is not installed, that module is imported with
    matplotlib hidden (`_HiddenMatplotlib`): it then skips the backend dance, finds modOpt missing, as before.
    Nothing else is imported without matplotlib: the module's own imports are made first, as usual. Only the
    command does this; a library must not."""
    import importlib.util
    if "openmdao.drivers.modopt_driver" in sys.modules or "matplotlib" in sys.modules:
        return
    try:
        if importlib.util.find_spec("modopt") is not None:
            return
    except (ImportError, ValueError):       # pragma: no cover - a broken modopt: leave OpenMDAO alone
        return
    if not any(isinstance(f, _HiddenMatplotlib) for f in sys.meta_path):
        sys.meta_path.insert(0, _HiddenMatplotlib())


class _HiddenMatplotlib:
    """A meta-path finder for the one module ``openmdao.drivers.modopt_driver``: its body runs with
    ``sys.modules["matplotlib"] = None`` (an ImportError there, which the module catches), after the modules it
    imports from OpenMDAO are imported normally. Removes itself once used."""

    NAME = "openmdao.drivers.modopt_driver"
    #: what modopt_driver.py imports (OpenMDAO 3.45), imported with matplotlib visible
    NEEDS = ("openmdao.core.constants", "openmdao.core.driver", "openmdao.utils.om_warnings", "openmdao.utils.mpi",
             "openmdao.core.group")

    def find_spec(self, name, path=None, target=None):
        if name != self.NAME:
            return None
        import importlib.machinery
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or not hasattr(spec.loader, "exec_module"):
            return spec
        spec.loader = _ExecWithoutMatplotlib(spec.loader, self.NEEDS)
        return spec


class _ExecWithoutMatplotlib:
    """The loader of `_HiddenMatplotlib`: the real loader's module, executed with matplotlib hidden."""

    def __init__(self, loader, needs):
        self._loader, self._needs = loader, needs

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        import importlib
        for name in self._needs:
            importlib.import_module(name)
        if "matplotlib" in sys.modules:         # imported meanwhile: nothing left to save
            return self._loader.exec_module(module)
        sys.modules["matplotlib"] = None
        try:
            return self._loader.exec_module(module)
        finally:
            if "matplotlib" in sys.modules and sys.modules["matplotlib"] is None:
                del sys.modules["matplotlib"]

    def __getattr__(self, name):                # get_code, get_source, is_package, ...: the real loader's
        return getattr(self._loader, name)


def _quiet_dependency_warnings():
    import warnings
    for text in _QUIET_WARNINGS:
        warnings.filterwarnings("ignore", message=text)


def _jenn_on_first_use():
    """SMT 2.15's ``smt.surrogate_models`` imports every model it has, GENN among them, whose ``import jenn``
    imports jenn's plotting and with it matplotlib and pyplot: 0.55 s of the command's critical path before the
    first Kriging fit (0.80 -> 0.25 s for ``import smt.surrogate_models``, docs/drivers.md), for a model the
    package never uses. The command's process gets a stand-in for ``jenn`` (`_LoadOnUse`) that imports the real
    module at the first use of any of its names, by anyone (SMT's GENN included), and then is it."""
    import importlib.util
    if "jenn" in sys.modules or "smt.surrogate_models" in sys.modules:
        return
    try:
        spec = importlib.util.find_spec("jenn")
    except (ImportError, ValueError):       # pragma: no cover - a broken jenn: leave it to SMT
        return
    if spec is not None:
        sys.modules["jenn"] = _LoadOnUse(spec)


class _LoadOnUse(types.ModuleType):
    """A stand-in in ``sys.modules`` holding a module's spec, name, package and path (all that ``import`` and the
    import of its submodules read) that, asked for any other name, imports the real module, takes its names
    (so that references to the stand-in see them) and leaves the real module in ``sys.modules``."""

    def __init__(self, spec):
        super().__init__(spec.name)
        self.__spec__, self.__loader__, self.__package__ = spec, spec.loader, spec.parent
        if spec.origin:
            self.__file__ = spec.origin
        if spec.submodule_search_locations is not None:
            self.__path__ = list(spec.submodule_search_locations)

    def __getattr__(self, name):            # only names the stand-in does not have
        import importlib
        if sys.modules.get(self.__name__) is self:
            del sys.modules[self.__name__]
        real = importlib.import_module(self.__name__)
        self.__dict__.update(real.__dict__)
        return getattr(real, name)
