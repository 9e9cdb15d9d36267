"""Bad input and numerical faults, and the small validators every part of a config uses.

A validator reads one dotted key of a plain config dict and raises :class:`ConfigError`, whose
``str()`` is one line naming the key, the value and what is allowed; the command line prints it
and exits with code 2 before any work starts. Scenarios validate their own keys with these.
"""

from __future__ import annotations

import importlib
import math
import numbers


class ConfigError(ValueError):
    """A config value that is not allowed; ``str()`` is a one-line message."""

    def __init__(self, key: str, value, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key}={show(value)} is not allowed: {allowed}")


class NumericalFault(RuntimeError):
    """A NaN or infinite return or Q-value: the session stops, naming where it happened."""


def show(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if not isinstance(value, (int, float)) else str(value)


def get(cfg: dict, key: str):
    """The value at dotted ``key``; a missing key is bad input."""
    node = cfg
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(key, None, "the key is missing")
        node = node[part]
    return node


def is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def is_real(v) -> bool:
    """A finite number: NaN and infinities are never a valid setting."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def integer(cfg, key, lo=None, hi=None, optional=False):
    v = get(cfg, key)
    if v is None and optional:
        return
    if not is_int(v) or (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(key, v, f"an integer {rng}" + (" or null" if optional else ""))


def real(cfg, key, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False, optional=False):
    v = get(cfg, key)
    if v is None and optional:
        return
    ok = is_real(v)
    if ok:
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        brackets = ("(" if lo_open else "[", ")" if hi_open else "]")
        what = "a finite number" if lo == -math.inf and hi == math.inf else "a number in "
        if what.endswith("in "):
            what += f"{brackets[0]}{lo}, {hi}{brackets[1]}"
        raise ConfigError(key, v, what + (" or null" if optional else ""))


def choice(cfg, key, allowed):
    """One of ``allowed`` (strings, numbers or both); a bool is none of them (true is not 1),
    nor is a list."""
    v = get(cfg, key)
    try:
        ok = v in allowed and (isinstance(v, bool) == any(isinstance(a, bool) for a in allowed))
    except TypeError:  # unhashable: a list, a mapping
        ok = False
    if not ok:
        order = sorted(allowed, key=lambda a: (0, a, "") if is_real(a) else (1, 0, str(a)))
        raise ConfigError(key, v, "one of " + ", ".join(map(show, order)))


def is_matrix(K, rows: int, cols: int) -> bool:
    """A list of ``cols`` finite numbers (rows == 1), or ``rows`` such lists."""
    if rows == 1:
        return isinstance(K, (list, tuple)) and len(K) == cols and all(map(is_real, K))
    return isinstance(K, (list, tuple)) and len(K) == rows and all(is_matrix(r, 1, cols) for r in K)


def import_object(target: str):
    """The object a ``_target_`` names: ``package.module.name`` or ``package.module:name``
    (a nested attribute is allowed after the module: ``module.Class.method``).

    :raises ImportError: no importable module holds that name (the message says why)
    """
    if not isinstance(target, str) or not target.strip():
        raise ImportError("not a dotted name")
    if ":" in target:
        module_name, _, attr = target.partition(":")
        parts = [module_name, *attr.split(".")]
        candidates = [(module_name, attr.split("."))]
    else:
        parts = target.split(".")
        candidates = [(".".join(parts[:i]), parts[i:]) for i in range(len(parts) - 1, 0, -1)]
    last = None
    for module_name, attrs in candidates:
        try:
            obj = importlib.import_module(module_name)
        except ModuleNotFoundError as e:
            # keep going only while the missing module is the one we guessed, not one it imports
            if e.name is not None and not module_name.startswith(e.name):
                raise ImportError(f"importing {module_name}: {e}") from None
            last = e
            continue
        for a in attrs:
            if not hasattr(obj, a):
                raise ImportError(f"module {module_name} has no {'.'.join(attrs)}")
            obj = getattr(obj, a)
        return obj
    raise ImportError(f"no module {parts[0]!r} on the path ({last})")
