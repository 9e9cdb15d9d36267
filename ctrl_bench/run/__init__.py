"""Running experiments: S sessions x E episodes of a :class:`RunSpec` into a run folder.

The package, by seam:

- :mod:`.specs`: the typed settings of a run (:class:`RunSpec`, the agents) and its seeds;
- :mod:`.protocol`: the session protocol both deep engines follow (seeds, who acts, the
  episode record and its NaN checks, the greedy snapshot, the checkpoint payload);
- :mod:`.engines`: one session, by family and engine (:func:`run_session`): the scenario's
  tabular loop, a policy on the deep env, stable-baselines3 (:mod:`.engines.sb3`), the fast
  deep engine (:mod:`.engines.lockstep`);
- :mod:`.pool`: the process-pool driver, its progress bar and its signals;
- :mod:`.store`, :mod:`.rundir`, :mod:`.checkpoints`, :mod:`.records`: the run folder (session
  files, checkpoints and their resume log, the lock, fingerprints, the records' columns);
- :mod:`.provenance`: commit, versions, machine, trainer, the invocations' history;
- :mod:`.orchestrate`: :func:`run` and :func:`run_many`.

Names are imported on first use, so that ``import ctrl_bench.run.records`` loads no torch.
"""

from __future__ import annotations

_PUBLIC = {
    "RunSpec": "specs",
    "TabularAgent": "specs",
    "DeepAgent": "specs",
    "ENGINES": "specs",
    "session_seeds": "specs",
    "in_lockstep": "specs",
    "run_session": "engines",
    "run_group": "engines",
    "run": "orchestrate",
    "run_many": "orchestrate",
    "Interrupted": "orchestrate",
    "session_progress": "store",
    "RunDirError": "rundir",
}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_PUBLIC[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
