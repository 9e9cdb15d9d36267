"""The ``ctrl-bench`` command line; the only module that knows Hydra.

Bad input gets one line on stderr and exit code 2, before any work starts. A command imports
what it needs when it runs (Hydra, torch, the studies): ``--version``, ``--help`` and a bad
argument import none of them (``bench/bench_cli.py``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

from ctrl_bench.paths import ConfNotFound, conf_dir
from ctrl_bench.run.console import EXIT_FAULT, EXIT_INTERRUPTED, EXIT_USAGE, fail  # noqa: F401

GROUPS = ("env", "algo", "tutor", "experiment", "row")

DESCRIPTION = """\
Control-Tutored Reinforcement Learning experiments: a feedback controller (the tutor) steers
the exploration of a Q-learning or DQN agent. Train S sessions x E episodes from Hydra configs,
then build the thesis's tables and figures from the run folders.

  ctrl-bench run env=pendulum algo=ctql sessions=2 episodes=30 out=runs/ctql
  ctrl-bench run -m algo=ql,ctql,pctql out=runs/sweep      one run folder per combination
  ctrl-bench run experiment=table5_1 out=runs/table5_1     a thesis table at full scale
  ctrl-bench table 5.1 --runs runs/table5_1 --paper        the table, thesis values beside
  ctrl-bench plot 5.6 --runs runs/table5_1 -o fig5_6.png   a figure
  ctrl-bench run env=gym env.id=CartPole-v1 tutor=cartpole_lqr algo=ctdqn omega=0.1
                                                           any gymnasium env, any tutor
  ctrl-bench table study --runs runs/cartpole              its table, any env
  ctrl-bench progress --runs runs/table5_9                 how far saved sessions got

`ctrl-bench run --help` lists the config groups and keys (Hydra's help), and
`eval "$(ctrl-bench run -sc install=bash)"` completes them with Tab in bash. Exit codes: 0 done,
2 bad input or unusable run folder, 3 numerical fault, 130 interrupted (rerun to resume)."""
# nodes whose keys are arguments (of a tutor's factory, of gymnasium.make, of an algorithm's
# class): appending them (+key=...) is meaningful; so is appending a key that a config reads
# with oc.select when present (found in conf/ itself, :func:`appendable`)
ARGUMENT_NODES = ("tutor.", "env.kwargs.", "algo.kwargs.")  # "x.": any key under x


def appendable() -> tuple[str, ...]:
    """The keys ``+key=...`` may add: those the configs read with ``oc.select``, and any key
    under :data:`ARGUMENT_NODES`."""
    import re

    found = set()
    for path in _conf().rglob("*.yaml"):
        found |= set(re.findall(r"oc\.select:([A-Za-z_][\w.]*)", path.read_text()))
    return (*ARGUMENT_NODES, *sorted(found))


# Hydra flags that take a value (so the value is not read as an override).
_HYDRA_VALUE_FLAGS = {
    "--config-name",
    "-cn",
    "--config-path",
    "-cp",
    "--config-dir",
    "-cd",
    "--cfg",
    "-c",
    "--package",
    "-p",
    "--experimental-rerun",
}


# the sweeper of every sweep (conf/hydra/sweeper/, hydra_plugins/ctrl_bench_sweeper): Hydra's
# basic sweeper, but a job's overrides, and so its folder's name, keep a value as typed
# (env.id=highway_env:highway-fast-v0, where the basic sweeper writes highway_env\:...)
SWEEPER = "ctrl_bench"
# Hydra's shell completion (-sc install=bash, and the query=bash the installed script makes)
SHELL_COMPLETION = ("-sc", "--shell-completion")


class UsageError(Exception):
    """Bad input: printed as one line, exit code 2."""


def _conf() -> Path:
    """The config folder (:func:`ctrl_bench.paths.conf_dir`); none found is bad input."""
    try:
        return conf_dir()
    except ConfNotFound as e:
        raise UsageError(str(e)) from None


# --- run ---------------------------------------------------------------------------------------


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (_conf() / group).glob("*.yaml"))


def _split_args(args: list[str]) -> tuple[list[str], bool]:
    overrides, multirun, skip = [], False, False
    for a in args:
        if skip:
            skip = False
        elif a in ("-m", "--multirun"):
            multirun = True
        elif a in _HYDRA_VALUE_FLAGS:
            skip = True
        elif not a.startswith("-"):
            overrides.append(a)
    return overrides, multirun


def _job_overrides(overrides: list[str]) -> list[list[str]]:
    """Expand sweep overrides (``a=1,2 b=x,y``) into one override list per job, as Hydra does."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except HydraException as e:
        raise UsageError(_unparsed(e)) from None
    for o in parsed:
        group = o.key_or_group.lstrip("+~")
        if group in GROUPS and not o.is_delete():
            values = list(o.sweep_string_iterator()) if o.is_sweep_override() else [o.value()]
            allowed = group_options(group)
            for v in values:
                if v is not None and str(v) not in allowed:
                    raise UsageError(f"{group}={v} is not allowed: one of {', '.join(allowed)}")
    batches = BasicSweeper.split_arguments(parsed, None)
    return [list(job) for job in batches[0]] if batches else [[]]


def _unparsed(e) -> str:
    """One line for an override Hydra's grammar cannot read: the override, the character and
    the quoting that reads it (Hydra's own words name neither)."""
    import re

    override = getattr(e, "override", None)
    lines = str(e).splitlines()
    if not override:
        return lines[0]
    key, eq, value = override.partition("=")
    m = re.match(r"(LexerNoViableAltException: )", lines[0])
    if m and len(lines) > 1 and "^" in lines[1]:  # the caret under the character
        at = lines[1].index("^") - len(m.group(1))
        what = repr(override[at]) if 0 <= at < len(override) else "a character"
        quoted = f'{key}="{value}"' if eq else f'"{override}"'
        return (
            f"{override}: Hydra's override grammar cannot read {what} unquoted; quote the "
            f"value (in the shell too): '{quoted}'"
        )
    return f"{override}: {lines[0]} (Hydra's override grammar)"


def _compose(overrides: list[str], hydra_node: bool = False):
    import re

    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    config_dir = str(_conf())
    try:
        with initialize_config_dir(version_base=None, config_dir=config_dir):
            return compose("config", overrides=overrides, return_hydra_config=hydra_node)
    except (HydraException, OmegaConfBaseException) as e:
        msg = " ".join(str(e).split())
        m = re.match(r"Could not override '([^']+)'", msg)
        if m:  # Hydra's advice (append with +key) would add a key that nothing reads
            key = m.group(1)
            rest = [o for o in overrides if _override_key(o) != key]
            raise UsageError(_no_such_key(key, rest)) from None
        raise UsageError(msg) from None


def compose(overrides: list[str] | tuple[str, ...] = (), validate: bool = True) -> dict:
    """The config a ``ctrl-bench run`` with these overrides would run, composed by Hydra,
    resolved, as a plain dict (``ctrl_bench.compose``): what the tests and users build runs
    from (:func:`ctrl_bench.config.build_spec`).

    :param overrides: Hydra overrides, as on the command line (``["env=lunar", "omega=0.1"]``)
    :param validate: check every key (:func:`ctrl_bench.config.validate`)
    :raises UsageError: the overrides do not compose or resolve
    :raises ctrl_bench.config.ConfigError: a value is not allowed (``validate``)
    """
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    composed = _compose(list(overrides))
    try:
        cfg = OmegaConf.to_container(composed, resolve=True)
    except OmegaConfBaseException as e:
        raise UsageError(_unresolved(e, composed)) from None
    if validate:
        from ctrl_bench.config import validate as check

        check(cfg)
    return cfg


def _override_key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def _flat_keys(node) -> list[str]:
    """Every dotted key of a config, its nodes' too (``env``, ``env.dqn``, ``env.dqn.gamma``)."""
    from ctrl_bench.run.rundir import flat

    keys = {".".join(k.split(".")[: i + 1]) for k in flat(node) for i in range(k.count(".") + 1)}
    return sorted(keys)


def _no_such_key(key: str, overrides: list[str]) -> str:
    """One line for a key that no component reads, with the nearest real keys."""
    import difflib

    from omegaconf import OmegaConf

    try:
        cfg = OmegaConf.to_container(_compose(overrides), resolve=False)
        keys = _flat_keys(cfg)
    except UsageError:
        keys = []
    near = difflib.get_close_matches(key, keys, n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    return f"{key}: no such key (no part of ctrl-bench reads it){hint}"


def _check_appended(job: list[str]) -> None:
    """``+key=...`` and ``++key=...`` may only name keys that some component reads."""
    from omegaconf import OmegaConf

    added = [o for o in job if o.startswith("+") and "=" in o]
    added = [
        o
        for o in added
        if _override_key(o) not in GROUPS and _override_key(o).split(".")[0] != "hydra"
    ]
    if not added:
        return
    base = OmegaConf.to_container(_compose([o for o in job if o not in added]), resolve=False)
    allowed = appendable()
    known = set(_flat_keys(base)) | set(allowed)
    for o in added:
        key = _override_key(o)
        if key not in known and not any(p.endswith(".") and key.startswith(p) for p in allowed):
            raise UsageError(_no_such_key(_override_key(o), [x for x in job if x not in added]))


def _sweep_dirname_keys(jobs: list[list[str]], exclude: list[str]) -> list[str] | None:
    """The ``exclude_keys`` of the sweep's folder names, less the keys this sweep varies.

    Keys that change records but stay out of folder names by default (seed, sessions,
    episodes, ...) name the folder when they are swept, so that no two jobs share one;
    keys that cannot change records are refused as sweep keys. None when nothing changes.
    """
    from ctrl_bench.run.rundir import IGNORED_FOR_RESUME  # keys that cannot change records

    values: dict[str, set] = {}
    for job in jobs:
        for o in job:
            values.setdefault(_override_key(o), set()).add(o.split("=", 1)[1] if "=" in o else "")
    seen = set()
    for job in jobs:
        key = tuple(sorted(job))
        if key in seen:
            raise UsageError(f"the sweep repeats one job ({' '.join(job)}): each once")
        seen.add(key)
    swept = {
        k
        for k, v in values.items()
        if len(v) > 1 or any(not any(_override_key(o) == k for o in job) for job in jobs)
    }
    for k in sorted(swept):
        if k in IGNORED_FOR_RESUME:
            raise UsageError(
                f"{k} is swept ({k}={','.join(sorted(values[k]))}) but cannot change records: "
                "sweep keys that do, and give it one value"
            )
    named = [k for k in exclude if k in swept]
    if not named:
        return None
    return [k for k in exclude if k not in swept]


def validate_overrides(args: list[str]) -> tuple[int, list[str]]:
    """Compose and validate every job a ``run`` command would launch; returns the job count
    and the Hydra overrides to add (the folder-name rule of a sweep)."""

    from ctrl_bench.config import ConfigError

    overrides, multirun = _split_args(args)
    first = _job_overrides(overrides)[0]
    head = _compose(first, hydra_node=True)
    extra = []
    if multirun or str(head.hydra.mode).endswith("MULTIRUN"):  # a RunMode enum
        params = head.hydra.sweeper.get("params") or {}
        if not any(_override_key(o) == "hydra/sweeper" for o in overrides):
            extra.append(f"hydra/sweeper={SWEEPER}")  # folder names as the values are typed
        overrides = [f"{k}={v}" for k, v in params.items()] + overrides
    elif len(_job_overrides(overrides)) > 1:
        raise UsageError("a sweep (a=1,2) needs -m/--multirun")
    jobs = _job_overrides(overrides)
    if len(jobs) > 1:
        exclude = list(head.hydra.job.config.override_dirname.exclude_keys)
        keep = _sweep_dirname_keys(jobs, exclude)
        if keep is not None:
            extra.append(f"hydra.job.config.override_dirname.exclude_keys=[{','.join(keep)}]")
    for job in jobs:
        _check_appended(job)
        try:
            compose(job)
        except ConfigError as e:
            raise UsageError(str(e)) from None
    out = Path(str(_compose(jobs[0]).out))  # the run folder, or a sweep's root
    _check_out(out)
    return len(jobs), extra


def _unresolved(e, composed) -> str:
    key = getattr(e, "full_key", None)
    msg = str(e).splitlines()[0]
    where = f"{key}: " if key else ""
    if "Interpolation key" in msg:  # one group reads another's key: the pair does not fit
        what = f"algo={composed.algo.get('name')} with env={composed.env.get('name')}"
        return f"{what} is not allowed: the config does not resolve ({where}{msg})"
    return f"{where}the config does not resolve ({msg})"


def _check_out(out: Path) -> None:
    """``out`` must be a folder this process can create and write in."""
    import tempfile

    if out.exists() and not out.is_dir():
        raise UsageError(f"out={out} is not allowed: it is a file, and a run needs a folder")
    probe = out.absolute()
    while not probe.exists():  # the nearest folder that exists: the run's will be made in it
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise NotADirectoryError(20, f"{probe} is a file")
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as e:
        raise UsageError(
            f"out={out} is not allowed: cannot create or write the folder "
            f"({e.strerror or type(e).__name__})"
        ) from None


def _hydra_task(cfg) -> dict | None:
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from ctrl_bench import run as runner
    from ctrl_bench.config import ConfigError, build_spec
    from ctrl_bench.run import console
    from ctrl_bench.run.pool import die_with_parent

    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain["out"] = str(run_dir)
    try:
        spec = build_spec(plain)
    except ConfigError as e:
        fail(str(e))
    # Under a launcher that runs jobs in parallel (joblib, submitit, Ray), each job is one
    # process: its sessions run one after another unless jobs= says otherwise, and quietly.
    multirun = str(hc.mode) == "RunMode.MULTIRUN"
    set_aside = multirun and hc.launcher._target_.endswith("LockstepLauncher")
    parallel = multirun and not hc.launcher._target_.endswith(("BasicLauncher", "LockstepLauncher"))
    if parallel and spec.jobs is None:
        spec = dataclasses.replace(spec, jobs=1)
    if parallel and hc.launcher._target_.endswith("JoblibLauncher"):
        import os

        die_with_parent(os.getppid())  # a job of a local sweep ends with the sweep
    command = ["ctrl-bench", "run", *hc.overrides.task]
    together = set_aside and runner.in_lockstep(spec)
    if multirun:  # a sweep's job starts: its folder and budget, at once (under a pipe too)
        print(f"{run_dir}: {_budget(spec, together)}", flush=True)
    if together:  # trained with the sweep's others, by the launcher
        # handed back through Hydra's own return path (the job's return_value)
        return {"spec": spec, "run_dir": run_dir, "config": plain, "command": command,
                "fresh": plain["fresh"]}  # fmt: skip
    with console.run_errors(f"{run_dir}: "):
        summary = runner.run(
            spec, run_dir, plain, command=command, fresh=plain["fresh"], quiet=parallel
        )
    print(console.summary_line(run_dir, summary), flush=True)
    return None


def _budget(spec, together: bool = False) -> str:
    """A run's budget in a line: S x E x N (and the one session of a cluster's unit);
    ``together``: set aside, to train with the sweep's other jobs (the lockstep launcher)."""

    def n(count: int, what: str) -> str:
        return f"{count} {what}{'s' * (count != 1)}"

    one = f" (session {spec.session} only)" if spec.session is not None else ""
    what = "set aside to train with the sweep's others" if together else "starts"
    return (
        f"{what}, {n(spec.sessions, 'session')} x {n(spec.episodes, 'episode')} x "
        f"{n(spec.steps, 'step')}{one}"
    )


def _hydra(argv: list[str]) -> None:
    """Hand ``argv`` to Hydra's own command line (``hydra.main``), the task :func:`_hydra_task`;
    ``argv[0]`` is the program's name as Hydra shows it (its help, its completion script)."""
    import hydra

    main = hydra.main(version_base=None, config_path=str(_conf()), config_name="config")(
        _hydra_task
    )
    saved = sys.argv
    sys.argv = argv
    try:
        main()
    finally:
        sys.argv = saved


def cmd_complete(args: list[str]) -> int:
    """Hydra's shell completion of ``ctrl-bench run``'s overrides: ``-sc install=bash`` prints
    the script (``eval "$(ctrl-bench run -sc install=bash)"``); the script then asks
    ``ctrl-bench -sc query=bash`` with the line typed so far in ``COMP_LINE``. A line still on
    the command's name is completed with the commands; one of ``run`` goes to Hydra without
    the word ``run`` (Hydra reads every word after the program's name as an override)."""
    import os
    import re

    line = os.environ.get("COMP_LINE")
    if any(a.startswith("query=") for a in args):
        if line is None:
            fail("-sc query=SHELL is what the completion script asks, with the line in "
                 "COMP_LINE; install it: eval \"$(ctrl-bench run -sc install=bash)\"")  # fmt: skip
        words = line.split()
        if len(words) < 2 or (len(words) == 2 and not line[-1:].isspace()):
            word = words[1] if len(words) == 2 else ""
            sep = "\n" if "query=fish" in args else " "  # as Hydra's fish and bash queries
            print(sep.join(name for name in SUBCOMMANDS if name.startswith(word)))
            return 0
        if words[1] != "run":  # the other commands' arguments: the shell's own (file names)
            return 0
        os.environ["COMP_LINE"] = re.sub(r"^(\s*\S+)\s+run(?=\s|$)", r"\1", line, count=1)
    _hydra(["ctrl-bench", *args])  # the script names the program: `complete ... ctrl-bench`
    return 0


def cmd_run(args: list[str]) -> int:
    import signal

    if any(a in SHELL_COMPLETION for a in args):  # Hydra's, before any check of overrides
        return cmd_complete(args)
    old = signal.signal(signal.SIGTERM, _sigterm)  # until the runner holds a folder, too
    try:
        try:
            _, extra = validate_overrides(args)
            _hydra(["ctrl-bench run", *args, *extra])
        except UsageError as e:
            fail(str(e))
    except KeyboardInterrupt:
        print(
            "ctrl-bench: interrupted; finished sessions are saved: rerun the same command to "
            "resume",
            file=sys.stderr,
        )
        sys.exit(EXIT_INTERRUPTED)
    finally:
        signal.signal(signal.SIGTERM, old)
    return 0


def _sigterm(signum, frame):
    raise KeyboardInterrupt


# --- table and plot ----------------------------------------------------------------------------


def _runs_folder(runs: Path) -> None:
    """``--runs`` names a folder: a file, or nothing, is one line saying which."""
    if runs.is_file():
        fail(f"--runs {runs}: is a file, not a folder; name the folder the runs are in")
    if not runs.is_dir():
        fail(f"--runs {runs}: no such directory")


def _emit(text: str, output: Path | None) -> int:
    """Write a command's text to ``output`` (atomically), or to stdout without one."""
    from ctrl_bench import io

    if output:
        try:
            io.write_text(output, text)
        except io.WriteError as e:
            fail(f"--output: {e}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_table(ns: argparse.Namespace) -> int:
    from ctrl_bench import tables

    _runs_folder(ns.runs)
    if ns.output is not None and ns.output.is_dir():
        fail(f"--output {ns.output}: is a folder; name a file")
    try:  # every study takes every option and reads the ones that apply to it
        text = tables.render(
            ns.table,
            ns.runs,
            fmt=ns.format,
            paper=ns.paper,
            stats_shown=ns.stats,
            baseline=ns.baseline,
        )
    except tables.TableError as e:
        fail(str(e))
    return _emit(text, ns.output)


def cmd_plot(ns: argparse.Namespace) -> int:
    from ctrl_bench import plots, tables

    _runs_folder(ns.runs)
    if ns.output is not None:
        formats = _image_formats()
        suffix = ns.output.suffix.lstrip(".").lower()
        if ns.output.is_dir():
            fail(f"--output {ns.output}: is a folder; name a file")
        if suffix not in formats:
            fail(
                f"--output {ns.output}: .{suffix or '(none)'} is not an image format; "
                f"one of {', '.join(sorted(formats))}"
            )
    try:
        path = plots.render(ns.figure, ns.runs, ns.output, band=ns.band)
    except tables.TableError as e:
        fail(str(e))
    except OSError as e:
        where = ns.output or f"the figure in {ns.runs}"
        fail(f"--output {where}: cannot write it ({e.strerror or type(e).__name__})")
    print(path)
    return 0


def _image_formats() -> dict:
    """The file formats matplotlib writes (png, pdf, svg, ...)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backend_bases import FigureCanvasBase

    return FigureCanvasBase.get_supported_filetypes()


def cmd_progress(ns: argparse.Namespace) -> int:
    from ctrl_bench.run import RunDirError, session_progress

    _runs_folder(ns.runs)
    if ns.block < 1:
        fail(f"--block {ns.block}: must be a positive number of episodes")
    try:
        rows = session_progress(ns.runs, ns.block)
    except RunDirError as e:
        fail(str(e))
    if not rows:
        fail(f"no saved sessions under {ns.runs} (nothing has finished or checkpointed yet)")
    for r in rows:
        head = f"{r['run']}  session {r['session']}: "
        if "error" in r:
            print(head + r["error"])
            continue
        means = " ".join(f"{m:.1f}" for m in r["block_means"])
        print(
            head + f"{r['episodes']}/{r['of']} episodes, {r['state']} "
            f"{r['saved']:%Y-%m-%d %H:%M} UTC; mean return per {ns.block}: {means}"
        )
    return 0


def cmd_eval(ns: argparse.Namespace) -> int:
    from ctrl_bench.checks import ConfigError
    from ctrl_bench.run import RunDirError
    from ctrl_bench.run import evaluate as ev

    _runs_folder(ns.runs)
    if ns.episodes < 0:
        fail(f"--episodes {ns.episodes}: must be 0 or more")
    if ns.video is not None and ns.video.suffix.lower() != ".mp4":
        fail(f"--video {ns.video}: name an .mp4 file")
    try:
        results = ev.evaluate(ns.runs, ns.session, ns.episodes, ns.deterministic, ns.video)
    except (RunDirError, ConfigError) as e:
        fail(str(e))
    ev.render(results)
    if ns.video is not None:
        print(f"video: {ns.video}")
    return 0


def cmd_report(ns: argparse.Namespace) -> int:
    from ctrl_bench import io, report, tables

    _runs_folder(ns.runs)
    output = ns.output if ns.output is not None else ns.runs / "report.html"
    if output.is_dir():
        fail(f"--output {output}: is a folder; name a file")
    try:
        path = report.write(ns.runs, output)
    except tables.TableError as e:
        fail(str(e))
    except io.WriteError as e:
        fail(f"--output: {e}")
    print(path)
    return 0


def cmd_calibrate(ns: argparse.Namespace) -> int:
    from ctrl_bench import calibrate

    try:
        if ns.action == "run":
            only = None
            if ns.top is not None:
                if ns.from_ is None:
                    fail("calibrate run --top K needs --from SCREENING.csv")
                only = calibrate.top(ns.from_, calibrate.load_grid(ns.grid), ns.top)
            path = calibrate.run(ns.grid, ns.out, ns.sessions, ns.seed, only, ns.jobs)
            print(path)
            return 0
        if ns.action == "best":
            grid = calibrate.load_grid(ns.grid)
            ranked = calibrate.top(ns.results, grid, ns.rank)
            if not 1 <= ns.rank <= len(ranked) or len(ranked) < ns.rank:
                fail(f"--rank {ns.rank}: {ns.results} has {len(ranked)} points")
            print(" ".join(calibrate.overrides(grid, ranked[-1])))
            return 0
        text = calibrate.render(ns.grid, ns.screening, ns.candidates)
    except calibrate.CalibrationError as e:
        fail(str(e))
    return _emit(text, ns.output)


# --- the commands --------------------------------------------------------------------------
# Each command: its one-line help, the function adding its arguments to its parser (called only
# for the command given, so that a command's help may import what it lists: the studies) and
# the function running it. `run` takes its arguments unparsed (Hydra's overrides).


def _table_arguments(t: argparse.ArgumentParser) -> None:
    from ctrl_bench.studies import registry

    t.epilog = registry.describe_studies()
    t.add_argument(
        "table",
        nargs="?",
        default="study",
        choices=registry.study_keys(),
        help="the study (listed below; default: study, any runs' table)",
    )
    t.add_argument("--runs", required=True, type=Path, help="directory searched for runs")
    t.add_argument("--format", choices=["md", "tex", "csv"], default="md")
    t.add_argument("--paper", action="store_true", help="add the thesis's printed values")
    t.add_argument("--baseline", help="study: the algo of the row the others are tested against")
    t.add_argument(
        "--stats",
        choices=["welch", "full"],
        default="full",
        help="Markdown/LaTeX: mean ± std with Welch's test only (welch), or also the intervals, "
        "P(better), Kaplan-Meier medians and power (full, the default); the CSV has them all",
    )
    t.add_argument("--output", "-o", type=Path, help="write to this file instead of stdout")


def _plot_arguments(p: argparse.ArgumentParser) -> None:
    from ctrl_bench.studies import registry

    p.epilog = registry.describe_figures()
    p.add_argument("figure", choices=registry.figure_keys(), help="the figure (listed below)")
    p.add_argument("--runs", type=Path, default=Path("."), help="directory searched for runs")
    p.add_argument("--output", "-o", type=Path, help="PNG file (default: fig<N>.png in --runs)")
    p.add_argument(
        "--band",
        choices=["std", "ci"],
        default="std",
        help="learning curves: mean ± std across sessions (std, the default) or a 95%% "
        "bootstrap interval of the mean across sessions (ci)",
    )


def _progress_arguments(g: argparse.ArgumentParser) -> None:
    g.add_argument("--runs", type=Path, default=Path("."), help="directory searched for runs")
    g.add_argument("--block", type=int, default=25, help="episodes per mean return (25)")


def _report_arguments(r: argparse.ArgumentParser) -> None:
    from ctrl_bench.studies import registry

    r.epilog = registry.describe_studies()
    r.add_argument("--runs", required=True, type=Path, help="directory searched for runs")
    r.add_argument("--output", "-o", type=Path, help="HTML file (default: report.html in --runs)")


def _eval_arguments(e: argparse.ArgumentParser) -> None:
    e.add_argument("--runs", required=True, type=Path, help="a run folder (its config.yaml)")
    e.add_argument("--session", type=int, help="only this session (default: every one)")
    e.add_argument("--episodes", type=int, default=0, help="more episodes per session (0)")
    e.add_argument(
        "--deterministic",
        action="store_true",
        help="those episodes greedy (default: the policy's own exploration, no tutor)",
    )
    e.add_argument("--video", type=Path, help="record one episode of the first session (.mp4)")


def _calibrate_arguments(c: argparse.ArgumentParser) -> None:
    cs = c.add_subparsers(dest="action", required=True)
    cr = cs.add_parser("run", help="train every point (resumes an existing --out)")
    cr.add_argument("--grid", required=True, type=Path, help="grid file, conf/calibration/*.yaml")
    cr.add_argument("--out", required=True, type=Path, help="CSV of per-session metrics")
    cr.add_argument("--sessions", type=int, default=2, help="S per point and reward (2)")
    cr.add_argument("--seed", type=int, default=1, help="root seed (1)")
    cr.add_argument("--top", type=int, help="only the K points of lowest loss in --from")
    cr.add_argument("--from", dest="from_", type=Path, help="a screening CSV, for --top")
    cr.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    ct = cs.add_parser("table", help="rank the points of a screening (and candidates) CSV")
    ct.add_argument("--grid", required=True, type=Path)
    ct.add_argument("--screening", required=True, type=Path)
    ct.add_argument("--candidates", type=Path)
    ct.add_argument("--output", "-o", type=Path, help="write to this file instead of stdout")
    cb = cs.add_parser(
        "best", help="print the ctrl-bench run overrides of a results CSV's best point"
    )
    cb.add_argument("--grid", required=True, type=Path)
    cb.add_argument("--results", required=True, type=Path, help="a calibration CSV")
    cb.add_argument("--rank", type=int, default=1, help="1: the best, 2: the runner-up, ...")


def _tune():
    from ctrl_bench import tune

    return tune


@dataclasses.dataclass(frozen=True)
class Subcommand:
    """A command of ``ctrl-bench``: ``arguments`` adds its options to its parser (None: it
    takes its arguments unparsed, as ``run`` passes Hydra's overrides on), ``run`` runs it
    (with the parsed namespace, or the unparsed arguments)."""

    help: str
    run: Callable
    arguments: Callable[[argparse.ArgumentParser], None] | None = None


SUBCOMMANDS = {
    "run": Subcommand("train: ctrl-bench run [-m] KEY=VALUE ... (Hydra overrides)", cmd_run),
    "table": Subcommand(
        "build a study's table (a thesis table, ...) from run directories",
        cmd_table,
        _table_arguments,
    ),
    "plot": Subcommand("draw a study's figure from run directories", cmd_plot, _plot_arguments),
    "progress": Subcommand(
        "how far saved sessions got (finished or checkpointed)", cmd_progress, _progress_arguments
    ),
    "report": Subcommand(
        "one self-contained HTML page: every table, figure and run under --runs",
        cmd_report,
        _report_arguments,
    ),
    "eval": Subcommand(
        "load a run's saved agents: replay their greedy rollout beside the recorded control "
        "metrics, play more episodes, record a video",
        cmd_eval,
        _eval_arguments,
    ),
    "tune": Subcommand(
        "hyperparameter search with Optuna: each trial a run folder, the study in a database",
        lambda ns: _tune().main(ns),
        lambda p: _tune().arguments(p),
    ),
    "calibrate": Subcommand(
        "train a declared grid of settings, score it against the thesis's rows (conf/calibration/)",
        cmd_calibrate,
        _calibrate_arguments,
    ),
}


def parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser, with the arguments of ``command`` only (the others' are not
    needed to parse it, and listing the studies imports them)."""
    from ctrl_bench import __version__

    ap = argparse.ArgumentParser(
        prog="ctrl-bench",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--version", action="version", version=f"ctrl-bench {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    for name, c in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=c.help, formatter_class=argparse.RawDescriptionHelpFormatter)
        if name == command and c.arguments is not None:
            c.arguments(p)
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] in SHELL_COMPLETION:  # the completion script's query
            return cmd_complete(argv)
        command = next((a for a in argv if not a.startswith("-")), None)
        chosen = SUBCOMMANDS.get(command)
        if chosen is not None and chosen.arguments is None and argv[0] == command:
            return chosen.run(argv[1:])
        ns = parser(command).parse_args(argv)
        return SUBCOMMANDS[ns.command].run(ns)
    except (UsageError, ConfNotFound) as e:  # no config folder, say
        fail(str(e))


if __name__ == "__main__":
    sys.exit(main())
