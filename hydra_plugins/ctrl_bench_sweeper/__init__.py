"""A sweeper whose jobs' overrides read as they were typed: ``hydra/sweeper=ctrl_bench``
(``ctrl-bench run`` chooses it for every sweep; conf/hydra/sweeper/ctrl_bench.yaml).

Hydra's basic sweeper writes each job's overrides anew, every special character of a value
escaped with a backslash, and a job's folder is named by those strings
(``hydra.job.override_dirname``): ``env.id=highway_env\\:highway-fast-v0``. This sweeper is the
basic one, but it writes a value without the backslashes wherever that reads back as the same
value (``env.id=highway_env:highway-fast-v0``), and keeps Hydra's string where it would not (a
comma, which would make a sweep) or where a folder of Hydra's name is already under the
sweep's root and none of the new one (a sweep begun before: its rerun resumes that folder).
Only the names change: each job's config is the same, and so are its records.
"""

from __future__ import annotations

import re
from pathlib import Path

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

ESCAPED = re.compile(r"\\(.)")


def as_typed(override: str) -> str:
    """``key=value`` without the backslashes of Hydra's escaping, where the line reads back as
    the same single value; else ``override`` itself."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    key, eq, value = override.partition("=")
    if not eq or "\\" not in value:
        return override
    plain = key + "=" + ESCAPED.sub(r"\1", value)
    parser = OverridesParser.create()
    try:
        [was], [now] = parser.parse_overrides([override]), parser.parse_overrides([plain])
    except HydraException:
        return override
    if now.is_sweep_override() or was.is_sweep_override():
        return override
    same = type(now.value()) is type(was.value()) and now.value() == was.value()
    return plain if same and now.key_or_group == was.key_or_group else override


class CtrlBenchSweeper(BasicSweeper):
    """Hydra's basic sweeper (``max_batch_size``, ``params``), its jobs' overrides as typed."""

    def split_arguments(self, overrides, max_batch_size):  # an instance's: it reads the config
        batches = BasicSweeper.split_arguments(overrides, max_batch_size)
        return [[self._typed(list(job)) for job in batch] for batch in batches]

    def _typed(self, job: list[str]) -> list[str]:
        typed = [as_typed(o) for o in job]
        if typed != job and self._begun(job) and not self._begun(typed):
            return job  # the folder a run of this sweep began under Hydra's name: resume it
        return typed

    def _begun(self, job: list[str]) -> bool:
        """Whether the folder these overrides name is under the sweep's root."""
        from hydra._internal.config_loader_impl import get_overrides_dirname
        from hydra.core.override_parser.overrides_parser import OverridesParser

        if self.config is None:
            return False
        named = self.config.hydra.job.config.override_dirname
        name = get_overrides_dirname(
            overrides=OverridesParser.create().parse_overrides(job),
            exclude_keys=list(named.exclude_keys),
            item_sep=named.item_sep,
            kv_sep=named.kv_sep,
        )
        return (Path(str(self.config.hydra.sweep.dir)) / name).is_dir()
