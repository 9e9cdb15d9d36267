"""The registry of studies: every :class:`~ctrl_bench.studies.base.Study` declared, found by
where its module lives, never by a list of scenarios.

A *study module* is a module whose name ends in ``_studies`` and which exposes ``STUDIES``, a
tuple of :class:`~ctrl_bench.studies.base.Study`. The registry reads, in this order:

1. every study module of the package :mod:`ctrl_bench.studies` (the study table of any env)
   and of :mod:`ctrl_bench.scenarios`, where each scenario's studies live beside it
   (``ctrl_bench/scenarios/pendulum_studies.py`` beside ``pendulum.py``), found with
   :func:`pkgutil.iter_modules`;
2. the modules installed packages name in the entry-point group ``ctrl_bench.studies``
   (``[project.entry-points."ctrl_bench.studies"] mylab = "mylab.studies"``);
3. the modules named in the environment variable ``CTRL_BENCH_STUDIES`` (comma-separated,
   importable: ``CTRL_BENCH_STUDIES=toy_studies`` with ``toy_studies.py`` on ``PYTHONPATH``).

The studies are ordered by their ``order`` (then key); two studies of one key, or two figures
of one key that are not the same declaration, are an error naming both modules. Only the
study modules are imported, not the scenarios beside them: ``ctrl-bench table --help`` loads
no engine.
"""

from __future__ import annotations

import functools
import importlib
import os
import pkgutil
import re
from importlib.metadata import entry_points
from types import ModuleType

from ctrl_bench.results import TableError
from ctrl_bench.studies.base import Figure, Study

PACKAGES = ("ctrl_bench.studies", "ctrl_bench.scenarios")  # searched for study modules
SUFFIX = "_studies"
ENTRY_POINTS = "ctrl_bench.studies"
ENV_VAR = "CTRL_BENCH_STUDIES"


class StudyError(TableError):
    """A study module that cannot be read, or two declarations of one key."""


def module_names() -> list[str]:
    """The names of the study modules, in the order they are read (module docstring)."""
    names = []
    for package in PACKAGES:
        path = importlib.import_module(package).__path__
        found = [m.name for m in pkgutil.iter_modules(path) if m.name.endswith(SUFFIX)]
        names += [f"{package}.{name}" for name in sorted(found)]
    names += [ep.module for ep in entry_points(group=ENTRY_POINTS)]
    names += [n.strip() for n in os.environ.get(ENV_VAR, "").split(",") if n.strip()]
    return list(dict.fromkeys(names))


@functools.lru_cache(maxsize=8)
def _collect(names: tuple[str, ...]) -> tuple[tuple[Study, ...], tuple[ModuleType, ...]]:
    studies: dict[str, tuple[Study, str]] = {}
    modules = []
    for name in names:
        try:
            module = importlib.import_module(name)
        except Exception as e:  # noqa: BLE001 - a user's module may fail any way on import
            raise StudyError(
                f"study module {name}: cannot import it ({type(e).__name__}: {e})"
            ) from None
        declared = getattr(module, "STUDIES", None)
        if not isinstance(declared, tuple) or not all(isinstance(s, Study) for s in declared):
            raise StudyError(f"study module {name}: STUDIES is not a tuple of Study declarations")
        modules.append(module)
        for study in declared:
            if study.key in studies:
                raise StudyError(
                    f"study {study.key!r} is declared twice, in {studies[study.key][1]} and {name}"
                )
            studies[study.key] = (study, name)
    ordered = tuple(s for s, _ in sorted(studies.values(), key=lambda v: (v[0].order, v[0].key)))
    figures: dict[str, Figure] = {}
    for study in ordered:
        for fig in study.figures:
            if figures.setdefault(fig.key, fig) != fig:
                raise StudyError(f"Figure {fig.key} is declared twice, with different draws")
    return ordered, tuple(modules)


def _current() -> tuple[tuple[Study, ...], tuple[ModuleType, ...]]:
    return _collect(tuple(module_names()))


def studies() -> tuple[Study, ...]:
    """Every study declared, in order."""
    return _current()[0]


def modules() -> tuple[ModuleType, ...]:
    """The study modules read, in order."""
    return _current()[1]


def study_keys() -> list[str]:
    """The studies' keys, in order (``ctrl-bench table``'s choices)."""
    return [s.key for s in studies()]


def get(key: str) -> Study:
    """The study of ``key``.

    :raises TableError: no study has it
    """
    for study in studies():
        if study.key == key:
            return study
    raise TableError(f"no study {key!r}: one of {', '.join(study_keys())}")


def _number(key: str) -> tuple:
    """Figure numbers in their numeric order (5.9 before 5.10), other keys after them."""
    if re.fullmatch(r"\d+(\.\d+)*", key):
        return (0, tuple(int(p) for p in key.split(".")), "")
    return (1, (), key)


def figures() -> dict[str, Figure]:
    """Every figure declared, by key, in numeric order."""
    found: dict[str, Figure] = {}
    for study in studies():
        for fig in study.figures:
            found.setdefault(fig.key, fig)
    return {k: found[k] for k in sorted(found, key=_number)}


def figure(key: str) -> Figure:
    """The figure of ``key``.

    :raises TableError: no study draws it
    """
    found = figures()
    if key not in found:
        raise TableError(f"no Figure {key}: one of {', '.join(found)}")
    return found[key]


def figure_keys() -> list[str]:
    """The figures' keys, in numeric order (``ctrl-bench plot``'s choices)."""
    return list(figures())


def describe_studies() -> str:
    """``ctrl-bench table --help``'s list: each study's key and its line of help."""
    width = max((len(k) for k in study_keys()), default=0)
    lines = [f"  {s.key:<{width}}  {s.help}" for s in studies()]
    return "studies (from their declarations, ctrl_bench.studies.registry):\n" + "\n".join(lines)


def describe_figures() -> str:
    """``ctrl-bench plot --help``'s list: each figure's key and the study it goes with."""
    owner: dict[str, Study] = {}
    for study in studies():
        for fig in study.figures:
            owner.setdefault(fig.key, study)
    width = max((len(k) for k in owner), default=0)
    lines = [
        f"  {k:<{width}}  {fig.help or 'a figure'} (study {owner[k].key})"
        for k, fig in figures().items()
    ]
    return "figures (each drawn with a study):\n" + "\n".join(lines)
