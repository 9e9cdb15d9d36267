"""What a study declares about itself (:class:`Study`): its key and title, its line of help on
the command line, the runs it reads, its table and its figures.

A study is a table of the thesis (Table 5.1), the claims of a section (the mpQL study), or the
study table of any env; the registry (:mod:`ctrl_bench.studies.registry`) collects the
declarations, and ``ctrl-bench table``, ``plot`` and ``report`` read them there. Only a
study's declaration knows which scenario and algorithms it is about: the table, figure and
report modules read none of their names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

from ctrl_bench.results import Run, SampleRun, find_runs, find_sample_runs

if TYPE_CHECKING:
    from ctrl_bench.studies.table import StudyTable

READS = ("episodes", "samples", "nothing")  # what a figure draws from


@dataclass(frozen=True)
class Options:
    """What ``ctrl-bench table`` passes to every study's table function; each reads the ones
    that apply to it.

    :param paper: put the thesis's printed values beside ours
    :param stats: ``welch`` (mean ± std, Welch's test as bold) or ``full`` (and a table of
        interval estimates)
    :param baseline: the algo of the row the others are tested against, for a study whose
        baseline is not fixed; None: the study's default
    """

    paper: bool = False
    stats: str = "full"
    baseline: str | None = None


class Found:
    """The runs under a folder: those with episodes (:func:`ctrl_bench.results.find_runs`) and
    those of samples (:func:`~ctrl_bench.results.find_sample_runs`), each kind read on first
    use, so that a study reading one kind is not stopped by damage in the other.

    :param root: the folder (``--runs``)
    :param runs: the runs with episodes, already read (None: read them from ``root``)
    :param samples: the runs of samples, already read (None: read them from ``root``)
    """

    def __init__(
        self,
        root: Path,
        runs: list[Run] | None = None,
        samples: list[SampleRun] | None = None,
    ):
        self.root = Path(root)
        if runs is not None:
            self.runs = runs
        if samples is not None:
            self.samples = samples

    @cached_property
    def runs(self) -> list[Run]:
        return find_runs(self.root)

    @cached_property
    def samples(self) -> list[SampleRun]:
        return find_sample_runs(self.root)


@dataclass(frozen=True)
class Select:
    """A declarative choice of runs: those of one env, one reward, some algorithms.

    :param env: the env's ``env.name``; None: any
    :param reward: its ``env.reward``; None: any
    :param algos: the ``algo.name`` of the runs read; None: any
    :param samples: read the runs of samples (``samples.csv``) instead of those with episodes
    """

    env: str | None = None
    reward: str | None = None
    algos: tuple[str, ...] | None = None
    samples: bool = False

    def matches(self, config: dict) -> bool:
        """Whether a run of this ``config`` is one of those chosen."""
        env = config["env"]
        if self.env is not None and env.get("name") != self.env:
            return False
        if self.reward and env.get("reward") != self.reward:
            return False
        return self.algos is None or config["algo"]["name"] in self.algos

    def __call__(self, found: Found) -> list:
        runs = found.samples if self.samples else found.runs
        return [r for r in runs if self.matches(r.config)]

    def describe(self) -> str:
        """The choice in words, for the message that finds no run."""
        algos = ", ".join(self.algos) if self.algos is not None else "any"
        return f"env={self.env}, env.reward={self.reward}, algo in {algos}"


@dataclass(frozen=True)
class Figure:
    """A figure drawn with a study.

    :param key: its number on the command line (``ctrl-bench plot KEY``), ``4.1``, ``study``
    :param draw: ``draw(runs, target)`` draws it; ``runs``: every run found (of the kind it
        ``reads``), from which it picks its own; ``target``: a matplotlib axes, or the whole
        figure where ``whole``; with ``band``, also the keyword ``band``
    :param band: a learning curve, drawn with the band ``--band`` asks for
    :param reads: ``episodes`` (the runs with episodes), ``samples`` (the runs of samples) or
        ``nothing`` (no runs: the report, a page of the runs, leaves it out)
    :param whole: ``draw`` lays out the whole figure (its own subplots)
    :param size: the figure's size in inches
    :param dpi: the resolution it is saved at
    :param rect: the area ``tight_layout`` fits the axes in (None: all of it)
    :param help: one line for ``ctrl-bench plot --help``: what it shows
    :param caption: its alternative text on the report page (empty: "Figure KEY")
    """

    key: str
    draw: Callable[..., None]
    help: str = ""
    band: bool = False
    reads: str = "episodes"
    whole: bool = False
    size: tuple[float, float] = (7, 4)
    dpi: int = 120
    rect: tuple[float, float, float, float] | None = None
    caption: str = ""

    def __post_init__(self):
        if self.reads not in READS:
            raise ValueError(f"Figure {self.key}: reads {self.reads!r} is not one of {READS}")


@dataclass(frozen=True)
class Study:
    """A study's declaration.

    :param key: its name on the command line (``ctrl-bench table KEY``): ``5.1``, ``mpql``
    :param title: its title (a report section's heading)
    :param help: one line for ``ctrl-bench table --help``
    :param select: the runs it reads out of those found under ``--runs``: a :class:`Select`,
        or any function of a :class:`Found` returning a list of runs
    :param table: ``table(runs, root, options)`` returns its :class:`StudyTable` from the runs
        ``select`` chose (``root``: the folder they were found in, for messages;
        ``options``: an :class:`Options`); a TableError says why it cannot
    :param figures: the figures drawn with it
    :param order: its place in the command line's list and on the report page
    :param leftover: the report gives it the runs no other study read, one section per env
        (the study table of any env)
    :param rows: ``rows(config)`` is the (sort key, label) of a run's row on the report page
        where rows are not (algo, omega); None for a run that is not the study's
    """

    key: str
    title: str
    help: str
    select: Callable[[Found], list]
    table: Callable[[list, Path, Options], StudyTable]
    figures: tuple[Figure, ...] = ()
    order: float = 100.0
    leftover: bool = False
    rows: Callable[[dict], tuple[tuple, str] | None] | None = None

    def __post_init__(self):
        for what in ("key", "title", "help"):
            value = getattr(self, what)
            if not isinstance(value, str) or not value.strip() or "\n" in value:
                raise ValueError(f"study {self.key!r}: {what} must be one line of text")
        object.__setattr__(self, "figures", tuple(self.figures))

    def build(self, found: Found, options: Options | None = None, runs: list | None = None):
        """Its :class:`StudyTable` from the runs ``select`` chooses among ``found`` (or from
        ``runs``, already chosen)."""
        chosen = self.select(found) if runs is None else runs
        return self.table(chosen, found.root, options or Options())
