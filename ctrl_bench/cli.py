"""The ``ctrl-bench`` command line; the only module that knows Hydra.

    ctrl-bench run [-m] KEY=VALUE ...     train (Hydra overrides; -m for a multirun sweep)
    ctrl-bench table 5.1 --runs DIR       a thesis table from run directories
    ctrl-bench plot 5.6 --runs DIR        a thesis figure from run directories

Bad input gets one line on stderr and exit code 2, before any work starts.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
GROUPS = ("env", "algo", "tutor", "experiment", "row")
EXIT_USAGE = 2
EXIT_FAULT = 3  # a numerical fault stopped a session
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


class UsageError(Exception):
    """Bad input: printed as one line, exit code 2."""


def fail(message: str) -> None:
    print(f"ctrl-bench: error: {message}", file=sys.stderr)
    sys.exit(EXIT_USAGE)


# --- run ---------------------------------------------------------------------------------------


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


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
        raise UsageError(str(e).splitlines()[0]) from None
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


def _compose(overrides: list[str], hydra_node: bool = False):
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        with initialize_config_dir(version_base=None, config_dir=str(CONF_DIR)):
            return compose("config", overrides=overrides, return_hydra_config=hydra_node)
    except (HydraException, OmegaConfBaseException) as e:
        msg = " ".join(str(e).split())
        raise UsageError(msg) from None


def validate_overrides(args: list[str]) -> int:
    """Compose and validate every job a ``run`` command would launch; returns the job count."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from ctrl_bench.config import ConfigError, validate

    overrides, multirun = _split_args(args)
    first = _job_overrides(overrides)[0]
    head = _compose(first, hydra_node=True)
    if multirun or str(head.hydra.mode).endswith("MULTIRUN"):  # a RunMode enum
        params = head.hydra.sweeper.get("params") or {}
        overrides = [f"{k}={v}" for k, v in params.items()] + overrides
    elif len(_job_overrides(overrides)) > 1:
        raise UsageError("a sweep (a=1,2) needs -m/--multirun")
    jobs = _job_overrides(overrides)
    for job in jobs:
        composed = _compose(job)
        try:
            cfg = OmegaConf.to_container(composed, resolve=True)
        except OmegaConfBaseException as e:
            what = f"algo={composed.algo.get('name')} with env={composed.env.get('name')}"
            msg = str(e).splitlines()[0]
            raise UsageError(
                f"{what} is not allowed: the config does not resolve ({msg})"
            ) from None
        try:
            validate(cfg)
        except ConfigError as e:
            raise UsageError(str(e)) from None
    return len(jobs)


def _hydra_task(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from ctrl_bench import runner
    from ctrl_bench.config import ConfigError, build_spec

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
    parallel = str(hc.mode) == "RunMode.MULTIRUN" and not hc.launcher._target_.endswith(
        "BasicLauncher"
    )
    if parallel and spec.jobs is None:
        spec = dataclasses.replace(spec, jobs=1)
    command = ["ctrl-bench", "run", *hc.overrides.task]
    try:
        summary = runner.run(
            spec, run_dir, plain, command=command, fresh=plain["fresh"], quiet=parallel
        )
    except runner.RunDirError as e:
        fail(str(e))
    except runner.NumericalFault as e:
        print(f"ctrl-bench: error: {run_dir}: {e}", file=sys.stderr)
        sys.exit(EXIT_FAULT)
    print(_summary_line(run_dir, summary), flush=True)


def _summary_line(run_dir: Path, summary: dict) -> str:
    import numpy as np

    s = summary["sessions"]
    e_t = [x["E_t"] for x in s if x["E_t"] is not None]
    j = np.mean([x["J_avg"] for x in s])
    et = f"{np.mean(e_t):.0f} ({len(e_t)}/{len(s)} sessions)" if e_t else "N.A."
    return f"{run_dir}: J_avg {j:.1f}, E_t {et}, {summary['wall_seconds']:.1f} s"


def cmd_run(args: list[str]) -> int:
    import hydra

    try:
        validate_overrides(args)
    except UsageError as e:
        fail(str(e))
    main = hydra.main(version_base=None, config_path=str(CONF_DIR), config_name="config")(
        _hydra_task
    )
    saved = sys.argv
    sys.argv = ["ctrl-bench run", *args]
    try:
        main()
    finally:
        sys.argv = saved
    return 0


# --- table and plot ----------------------------------------------------------------------------


def cmd_table(ns: argparse.Namespace) -> int:
    from ctrl_bench import tables

    try:
        text = tables.render(ns.table, ns.runs, fmt=ns.format, paper=ns.paper)
    except tables.TableError as e:
        fail(str(e))
    if ns.output:
        from ctrl_bench import io

        io.write_text(ns.output, text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_plot(ns: argparse.Namespace) -> int:
    from ctrl_bench import plots, tables

    try:
        path = plots.render(ns.figure, ns.runs, ns.output)
    except tables.TableError as e:
        fail(str(e))
    print(path)
    return 0


def cmd_progress(ns: argparse.Namespace) -> int:
    from ctrl_bench.runner import session_progress

    if not ns.runs.is_dir():
        fail(f"--runs {ns.runs}: no such directory")
    if ns.block < 1:
        fail(f"--block {ns.block}: must be a positive number of episodes")
    rows = session_progress(ns.runs, ns.block)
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "run":
        return cmd_run(argv[1:])

    from ctrl_bench import plots, tables

    ap = argparse.ArgumentParser(prog="ctrl-bench", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("run", help="train: ctrl-bench run [-m] KEY=VALUE ... (Hydra overrides)")
    t = sub.add_parser("table", help="build a thesis table from run directories")
    t.add_argument(
        "table",
        choices=[*sorted(tables.TABLES), "mpql", "herding"],
        help="table number, or mpql (4.3.1) or herding (5.4.1): the claims of those studies",
    )
    t.add_argument("--runs", required=True, type=Path, help="directory searched for runs")
    t.add_argument("--format", choices=["md", "tex", "csv"], default="md")
    t.add_argument("--paper", action="store_true", help="add the thesis's printed values")
    t.add_argument("--output", "-o", type=Path, help="write to this file instead of stdout")
    p = sub.add_parser("plot", help="draw a thesis figure from run directories")
    p.add_argument("figure", choices=sorted(plots.FIGURES), help="figure number")
    p.add_argument("--runs", type=Path, default=Path("."), help="directory searched for runs")
    p.add_argument("--output", "-o", type=Path, help="PNG file (default: fig<N>.png in --runs)")
    g = sub.add_parser("progress", help="how far saved sessions got (finished or checkpointed)")
    g.add_argument("--runs", type=Path, default=Path("."), help="directory searched for runs")
    g.add_argument("--block", type=int, default=25, help="episodes per mean return (25)")
    ns = ap.parse_args(argv)
    if ns.command == "table":
        return cmd_table(ns)
    if ns.command == "progress":
        return cmd_progress(ns)
    return cmd_plot(ns)


if __name__ == "__main__":
    sys.exit(main())
