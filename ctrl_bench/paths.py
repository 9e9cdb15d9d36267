"""Where ctrl-bench's Hydra configs are: ``conf/`` at the top of the source tree (a checkout,
an editable install), else the copy a wheel ships inside the package (``ctrl_bench/conf``,
pyproject.toml maps ``conf/`` there). Every module that reads the configs asks
:func:`conf_dir`; this module imports nothing heavy.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
SOURCE_CONF = PACKAGE.parent / "conf"  # a checkout: conf/ beside ctrl_bench/
PACKAGED_CONF = PACKAGE / "conf"  # an installed wheel: ctrl_bench/conf
PRIMARY = "config.yaml"  # the primary config: a folder without it is not a config folder


class ConfNotFound(LookupError):
    """No config folder: one line naming where ctrl-bench looked."""


def conf_dir() -> Path:
    """The config folder: the source tree's ``conf/`` where it is there, else the package's.

    :raises ConfNotFound: neither holds ``config.yaml``
    """
    for candidate in (SOURCE_CONF, PACKAGED_CONF):
        if (candidate / PRIMARY).is_file():
            return candidate
    raise ConfNotFound(
        f"no config folder: looked for {PRIMARY} in {SOURCE_CONF} (a source checkout) and "
        f"{PACKAGED_CONF} (an installed package); reinstall ctrl-bench"
    )


def project_root() -> Path:
    """The folder ``conf/`` is in (a checkout's root; the package in a wheel), against which
    paths like ``conf/calibration/G.yaml`` resolve; the source tree's root without configs."""
    try:
        return conf_dir().parent
    except ConfNotFound:
        return SOURCE_CONF.parent
