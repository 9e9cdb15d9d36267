"""A Hydra launcher that trains the jobs of a sweep together: ``hydra/launcher=lockstep``.

Each job of the sweep is composed and checked as Hydra's basic launcher does it, one after
another in this process, but instead of training, the job is set aside; once all are, the
fast deep engine's sessions of every job (the rows of one table: DQN and CT-DQN at each
omega) are trained in shared stacks by :func:`ctrl_bench.run.run_many`, in ``workers``
processes, and each job's run folder gets the files a run of its own would write. Jobs the
fast deep engine does not train run at once, one after another, each with its sessions on
every core, as under Hydra's basic launcher. Without a sweep (no ``-m``) the launcher is not
used: the run runs as it would without it.

    ctrl-bench run experiment=table5_7 hydra/launcher=lockstep out=runs/table5_7_fast
"""

from __future__ import annotations

from hydra._internal.core_plugins.basic_launcher import BasicLauncher


class LockstepLauncher(BasicLauncher):
    """:param workers: processes, one stack each (null: one per usable core)"""

    def __init__(self, workers: int | None = None) -> None:
        super().__init__()
        self.workers = None if workers is None else int(workers)

    def launch(self, job_overrides, initial_job_idx):
        from ctrl_bench.run.console import run_set_aside

        runs = super().launch(job_overrides, initial_job_idx)
        # a job whose config failed raises here, before training; a job the fast engine trains
        # came back as its run's arguments (ctrl_bench.cli's task returns them)
        jobs = [r.return_value for r in runs if r.return_value is not None]
        run_set_aside(jobs, self.workers)
        return runs
