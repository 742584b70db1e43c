"""IPOPT's own option list, for checking option settings before a solve starts.

`option_table()` asks the IPOPT library that cyipopt loads for the documentation of every option it
registers (``print_options_documentation``, doxygen mode, written to a temporary file by a one-variable
solve of a few milliseconds) and parses it once per process: name -> `IpoptOption` (type, bounds,
valid strings). `check_ipopt_options(settings, where)` checks a dict of settings against it, converts an
int given for a real option to float (IPOPT refuses 0 for 0.0), and raises `IpoptOptionError` (a
ValueError) with one line naming ``where.name``. Options IPOPT accepts but does not document (``sb``) are
tried on a throw-away cyipopt problem (IPOPT's complaints on stdout silenced), so the table never
rejects what IPOPT would accept.
"""
from __future__ import annotations

import difflib
import functools
import math
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from typing import Optional

#: Options of `IpoptDriver` (not IPOPT's) that may be given among the IPOPT settings of a mission
#: (``optimizer.options``): name -> allowed values.
DRIVER_OPTIONS = {"hessian": ("limited-memory", "fd-colored", "collocation", "auto")}

#: Options naming a library IPOPT loads at run time (HSL, Pardiso): accepted by add_option, they fail only
#: when the solve starts, so `check_ipopt_options` tries them on a one-variable solve.
LIBRARY_OPTIONS = ("linear_solver", "linear_system_scaling", "hsllib", "pardisolib")

#: IPOPT's integers are C ints.
_INT_MIN, _INT_MAX = -2 ** 31, 2 ** 31 - 1


class IpoptOptionError(ValueError):
    """A bad IPOPT option setting; the message is one line starting with the option's key path."""


@dataclass(frozen=True)
class IpoptOption:
    name: str
    kind: str                           # "real" | "integer" | "string"
    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_open: bool = False
    hi_open: bool = False
    values: tuple = ()                  # string options: the valid settings (() or "*": any string)
    default: str = ""

    def expected(self):
        if self.kind == "string":
            if self.values and "*" not in self.values:
                return "one of " + ", ".join(repr(v) for v in self.values)
            return "a string"
        what = "a number" if self.kind == "real" else "an integer"
        if self.lo is not None and self.hi is not None:
            return f"{what} in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"
        if self.lo is not None:
            return f"{what} {'>' if self.lo_open else '>='} {self.lo:g}"
        if self.hi is not None:
            return f"{what} {'<' if self.hi_open else '<='} {self.hi:g}"
        return what


_ENTRY = re.compile(r"\\anchor OPT_\w+\n<strong>(\w+)</strong>(.*?)</blockquote>", re.S)
_RANGE = re.compile(r"The valid range for this (real|integer) option is (.*?) and its default value is (.*?)\.\s*$",
                    re.S | re.M)
_STRING = re.compile(r'The default value for this string option is "(.*?)"')
_VALUE = re.compile(r"^ - ([^:\n]+):", re.M)
_INLINE_VALUES = re.compile(r"^Possible values: (\S.*)$", re.M)


def _number(text):
    text = re.sub(r"10<sup>([-+]?\d+)</sup>", r"1e\1", text.strip())
    return float(text)


def _parse_range(name, text):
    """'0 < tol', '0 &le; x &le; 12', 'x < 1', 'unrestricted' -> (lo, hi, lo_open, hi_open)."""
    text = text.replace("&le;", "<=").strip()
    lo = hi = None
    lo_open = hi_open = False
    if text == "unrestricted":
        return lo, hi, lo_open, hi_open
    parts = re.split(r"\s*(<=|<)\s*", text)       # [a, op, name, op, b] or [name, op, b] or [a, op, name]
    try:
        k = parts.index(name)
    except ValueError:
        return lo, hi, lo_open, hi_open
    try:
        if k >= 2:
            lo, lo_open = _number(parts[k - 2]), parts[k - 1] == "<"
        if k + 2 < len(parts):
            hi, hi_open = _number(parts[k + 2]), parts[k + 1] == "<"
    except ValueError:                          # a bound we cannot read: IPOPT itself decides
        return None, None, False, False
    return lo, hi, lo_open, hi_open


def parse_documentation(text):
    """name -> IpoptOption from IPOPT's doxygen option documentation."""
    table = {}
    for m in _ENTRY.finditer(text):
        name, body = m.group(1), m.group(2)
        r = _RANGE.search(body)
        if r:
            lo, hi, lo_open, hi_open = _parse_range(name, r.group(2))
            table[name] = IpoptOption(name, r.group(1), lo, hi, lo_open, hi_open, default=r.group(3))
            continue
        s = _STRING.search(body)
        if s:
            rest = body[s.end():]
            inline = _INLINE_VALUES.search(rest)         # "Possible values: yes, no" (the short form)
            values = (tuple(v.strip() for v in inline.group(1).split(",")) if inline
                      else tuple(v.strip() for v in _VALUE.findall(rest)))
            table[name] = IpoptOption(name, "string", values=values, default=s.group(1))
    return table


class _Quiet:
    """Divert the process's C-level stdout (IPOPT prints its option complaints there) into `text`."""

    text = ""

    def __enter__(self):
        try:
            sys.stdout.flush()
        except (OSError, ValueError):   # a closed sys.stdout
            pass
        self._file = tempfile.TemporaryFile()
        try:
            self._saved = os.dup(1)
        except OSError:                 # no fd 1 at all: nothing to divert
            self._saved = None
        else:
            os.dup2(self._file.fileno(), 1)
        return self

    def __exit__(self, *exc):
        if self._saved is None:
            self._file.close()
            return False
        try:
            import ctypes
            ctypes.CDLL(None).fflush(None)
        except Exception:  # noqa: BLE001 - best effort (no libc fflush on this platform)
            pass
        os.dup2(self._saved, 1)
        os.close(self._saved)
        self._file.seek(0)
        self.text = self._file.read().decode("utf-8", "replace")
        self._file.close()
        return False


class _Tiny:
    """min x^2 on [-1, 1]: the cheapest problem IPOPT will run."""

    def objective(self, x):
        return float(x[0] ** 2)

    def gradient(self, x):
        return 2.0 * x


def _tiny_problem():
    import cyipopt
    import numpy as np
    return cyipopt.Problem(n=1, m=0, problem_obj=_Tiny(), lb=np.array([-1.0]), ub=np.array([1.0]),
                           cl=np.zeros(0), cu=np.zeros(0)), np


@functools.lru_cache(maxsize=1)
def option_table():
    """name -> IpoptOption of every option the loaded IPOPT documents (computed once per process; about
    270 for IPOPT 3.14, in a few ms). Empty if this IPOPT writes no documentation: every setting is then
    tried on IPOPT itself."""
    nlp, np = _tiny_problem()
    with tempfile.TemporaryDirectory(prefix="mdo_ascent_ipopt_") as tmp:
        path = os.path.join(tmp, "options.txt")
        with _Quiet():
            for key, val in (("print_level", 0), ("sb", "yes"), ("output_file", path), ("file_print_level", 3),
                             ("print_options_documentation", "yes"), ("print_options_mode", "doxygen"),
                             ("print_advanced_options", "yes"), ("max_iter", 0)):
                nlp.add_option(key, val)
            try:
                nlp.solve(np.array([0.5]))
            finally:
                nlp.close()
        try:
            with open(path, encoding="utf-8", errors="replace") as fh:
                return parse_documentation(fh.read())
        except OSError:         # an IPOPT that wrote no documentation: IPOPT itself judges every option
            return {}


def _ipopt_accepts(settings):
    """({name: True/False}, {names IPOPT does not know}): IPOPT's add_option tried on a throw-away problem."""
    nlp, _ = _tiny_problem()
    out = {}
    with _Quiet() as quiet:
        for key, val in settings.items():
            try:
                nlp.add_option(key, val)
                out[key] = True
            except (TypeError, ValueError, OverflowError):
                out[key] = False
        nlp.close()
    unknown = set(re.findall(r"Tried to set Option: (\S+)\. It is not a valid option", quiet.text))
    return out, unknown


@functools.lru_cache(maxsize=16)
def _library_failure(items):
    """IPOPT's message when a one-variable solve with the settings `items` ((name, value) pairs) cannot load a
    library (status Invalid_Option), else None."""
    nlp, np = _tiny_problem()
    with _Quiet() as quiet:
        try:
            for key, val in (("sb", "yes"), ("max_iter", 0)) + items:
                nlp.add_option(key, val)
            _, info = nlp.solve(np.array([0.5]))
        finally:
            nlp.close()
    if int(info["status"]) != -12:              # Invalid_Option
        return None
    m = re.search(r"Exception message: (.*)", quiet.text)
    return " ".join(m.group(1).split()) if m else "Invalid_Option"


def _short(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_ipopt_options(settings, where="opt_settings", driver_options=True):
    """Check IPOPT settings; return them converted (int -> float for real options, IPOPT's names).

    `where` prefixes the key path in the message (``optimizer.options``). With `driver_options`, the
    `IpoptDriver` options of `DRIVER_OPTIONS` are allowed too. Raises IpoptOptionError (one line).
    """
    table = option_table()
    extra = DRIVER_OPTIONS if driver_options else {}
    known = len(table) + len(extra)
    if table and len(settings) > 2 * known:
        raise IpoptOptionError(f"{where}: {len(settings)} settings; IPOPT has about {known} options")
    out, unsure = {}, {}
    for key, val in settings.items():
        path = f"{where}.{key}"
        if not isinstance(key, str):
            raise IpoptOptionError(f"{where}: option name {key!r} is not a string")
        if key in extra:
            if val not in extra[key]:
                raise IpoptOptionError(f"{path} = {_short(val)}: expected one of "
                                       + ", ".join(repr(v) for v in extra[key]))
            out[key] = val
            continue
        opt = table.get(key)
        if opt is None and isinstance(val, bool):
            raise IpoptOptionError(f"{path} = {val!r}: expected a string or a number (IPOPT has no boolean "
                                   "options; its switches take \"yes\" or \"no\")")
        if opt is None:
            unsure[key] = val
            out[key] = val
            continue
        out[key] = _check_value(path, opt, val)
    if unsure:
        accepted, unknown = _ipopt_accepts({k: v for k, v in unsure.items()
                                            if isinstance(v, (str, int, float)) and not isinstance(v, bool)})
        for key, val in unsure.items():
            if accepted.get(key):
                continue
            if key in unknown or not isinstance(val, (str, int, float)):
                close = difflib.get_close_matches(key, list(table) + list(extra), n=1, cutoff=0.6)
                mean = f" (did you mean {close[0]!r}?)" if close else ""
                raise IpoptOptionError(f"{where}.{key}: not an IPOPT option{mean}; IPOPT's options: "
                                       "https://coin-or.github.io/Ipopt/OPTIONS.html")
            raise IpoptOptionError(f"{where}.{key} = {_short(val)}: IPOPT refuses this value")
    libs = tuple((k, out[k]) for k in LIBRARY_OPTIONS if k in out)
    if libs:
        failure = _library_failure(libs)
        if failure is not None:
            key, val = libs[0]
            raise IpoptOptionError(f"{where}.{key} = {_short(val)}: IPOPT cannot start with it ({failure})")
    return out


def _check_value(path, opt, val):
    if opt.kind == "string":
        if not isinstance(val, str):
            choice = opt.expected()
            raise IpoptOptionError(f"{path} = {_short(val)}: expected a string"
                                   + ("" if choice == "a string" else f": {choice}"))
        if opt.values and "*" not in opt.values:
            for v in opt.values:
                if v.lower() == val.lower():
                    return v
            close = difflib.get_close_matches(val, opt.values, n=1, cutoff=0.5)
            mean = f" (did you mean {close[0]!r}?)" if close else ""
            raise IpoptOptionError(f"{path} = {_short(val)}: expected {opt.expected()}{mean}")
        return val
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise IpoptOptionError(f"{path} = {_short(val)}: expected {opt.expected()}")
    if opt.kind == "integer":
        if not isinstance(val, int):
            raise IpoptOptionError(f"{path} = {_short(val)}: expected an integer (IPOPT's {opt.name} is an "
                                   f"integer option): {opt.expected()}")
        if not _INT_MIN <= val <= _INT_MAX:
            raise IpoptOptionError(f"{path} = {_short(val)}: expected {opt.expected()} within IPOPT's "
                                   f"integer range [{_INT_MIN}, {_INT_MAX}]")
        num = val
    else:
        try:
            num = float(val)
        except OverflowError:
            num = math.inf
        if not math.isfinite(num):
            raise IpoptOptionError(f"{path} = {_short(val)}: expected a finite number: {opt.expected()}")
    low_bad = opt.lo is not None and (num <= opt.lo if opt.lo_open else num < opt.lo)
    high_bad = opt.hi is not None and (num >= opt.hi if opt.hi_open else num > opt.hi)
    if low_bad or high_bad:
        raise IpoptOptionError(f"{path} = {_short(val)}: expected {opt.expected()}")
    return num
