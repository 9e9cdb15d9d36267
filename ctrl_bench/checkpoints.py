"""Portable session checkpoints: carry a part-trained session to another machine or sitting.

A deep session's checkpoint (``sessions/session_NNNN.ckpt``, see :mod:`ctrl_bench.runner`) is a
torch pickle of weights, optimiser, replay buffer, RNG states and records. For car racing it is
several hundred MB, almost all of it the replay buffer's stacked frames: each grey frame sits in
up to six places (three stack slots of ``observations`` and of ``next_observations``).
:func:`pack` keeps every distinct frame once, with an index, and LZMA-compresses the whole;
:func:`unpack` rebuilds a state equal to the original, array for array and bit for bit, so a
session resumed from it continues exactly as it would have from the ``.ckpt``.

``pack_runs`` / ``unpack_runs`` do this for every part-way session under a runs folder, with
the run's ``config.yaml`` and resume log, so that the copy can be committed and a later sitting
can put it back and rerun the same command.
"""

from __future__ import annotations

import datetime as _dt
import io as _io
import lzma
import shutil
from pathlib import Path

import numpy as np

from ctrl_bench import io

SUFFIX = ".ckpt.xz"
_FRAMES = "__frames__"  # marks a deduplicated array inside a packed state
_SAVED = "__saved__"  # when the packed checkpoint was written, ISO 8601 UTC


def _dedupe(buffer: dict) -> dict:
    """Replace the buffer's uint8 image arrays (..., H, W) by one table of distinct frames."""
    images = {k: v for k, v in buffer.items() if v.dtype == np.uint8 and v.ndim >= 3}
    shapes = {v.shape[-2:] for v in images.values()}
    if not images or len(shapes) != 1:
        return dict(buffer)
    (hw,) = shapes
    seen: dict[bytes, int] = {}
    table = []
    out = dict(buffer)
    for key, arr in images.items():
        flat = arr.reshape(-1, hw[0] * hw[1])
        index = np.empty(len(flat), np.int32)
        for i, row in enumerate(flat):
            j = seen.setdefault(row.tobytes(), len(table))
            if j == len(table):
                table.append(row)
            index[i] = j
        out[key] = {_FRAMES: key, "shape": arr.shape, "index": index}
    out[_FRAMES] = np.stack(table).reshape(-1, *hw) if table else np.zeros((0, *hw), np.uint8)
    return out


def _redupe(buffer: dict) -> dict:
    if _FRAMES not in buffer:
        return dict(buffer)
    table = buffer[_FRAMES]
    out = {}
    for key, v in buffer.items():
        if key == _FRAMES:
            continue
        if isinstance(v, dict) and v.get(_FRAMES) == key:
            v = np.ascontiguousarray(table[v["index"]].reshape(v["shape"]))
        out[key] = v
    return out


def pack(state: dict, saved: str | None = None) -> bytes:
    """A runner checkpoint state (``{"training": {..., "buffer": {...}}, ...}``) as bytes;
    ``saved``, when the checkpoint was written (ISO time), travels with it."""
    import torch

    packed = dict(state)
    training = dict(state["training"])
    training["buffer"] = _dedupe(training["buffer"])
    packed["training"] = training
    packed[_SAVED] = saved
    raw = _io.BytesIO()
    torch.save(packed, raw)
    return lzma.compress(raw.getvalue(), preset=6)


def unpack(data: bytes) -> dict:
    """Inverse of :func:`pack`: the state as it was."""
    return unpack_with_time(data)[0]


def unpack_with_time(data: bytes) -> tuple[dict, str | None]:
    """The state and when its checkpoint was written (``saved`` of :func:`pack`)."""
    import torch

    state = torch.load(_io.BytesIO(lzma.decompress(data)), weights_only=False)
    saved = state.pop(_SAVED, None)
    state["training"] = dict(state["training"])
    state["training"]["buffer"] = _redupe(state["training"]["buffer"])
    return state, saved


# files of a run folder that a part-way session needs to resume (besides its checkpoint)
RUN_FILES = ("config.yaml",)
SESSION_FILES = ("resumes.jsonl",)


def pack_runs(src: Path, dest: Path) -> list[Path]:
    """Copy every part-way session under ``src`` to ``dest`` as a packed checkpoint.

    A run folder with ``sessions/session_NNNN.ckpt`` goes to the same relative path under
    ``dest`` with its ``config.yaml``, finished sessions (``.npz``) and resume log; each
    checkpoint becomes ``session_NNNN.ckpt.xz``, replacing an older copy. A packed checkpoint
    of a session that has since finished under ``src`` is removed. Returns the files written.
    """
    import torch

    src, dest = Path(src), Path(dest)
    for old in dest.rglob("sessions/session_*" + SUFFIX):
        done = src / old.relative_to(dest).parent / (old.name[: -len(SUFFIX)] + ".npz")
        if done.exists():
            old.unlink()
    written = []
    for ckpt in sorted(src.rglob("sessions/session_*.ckpt")):
        run, out = ckpt.parent.parent, dest / ckpt.parent.parent.relative_to(src)
        state = torch.load(ckpt, weights_only=False)
        saved = _dt.datetime.fromtimestamp(ckpt.stat().st_mtime, _dt.timezone.utc)
        data = pack(state, saved.isoformat(timespec="seconds"))
        target = out / "sessions" / (ckpt.stem + SUFFIX)
        io.atomic_write(target, lambda tmp, d=data: tmp.write_bytes(d))
        written.append(target)
        for name in RUN_FILES:
            _copy(run / name, out / name)
        for f in _session_files(run):
            _copy(f, out / "sessions" / f.name)
    return written


def unpack_runs(src: Path, dest: Path) -> list[Path]:
    """Put the packed checkpoints under ``src`` back into the runs folder ``dest``.

    A checkpoint goes back only where ``dest`` holds neither that session's result (``.npz``)
    nor a checkpoint at least as far on, so a newer local state is never overwritten. Returns the
    checkpoints written.
    """
    src, dest = Path(src), Path(dest)
    written = []
    for packed in sorted(src.rglob("sessions/session_*" + SUFFIX)):
        run, out = packed.parent.parent, dest / packed.parent.parent.relative_to(src)
        name = packed.name[: -len(SUFFIX)]
        target = out / "sessions" / (name + ".ckpt")
        if target.with_suffix(".npz").exists():
            continue
        state = unpack(packed.read_bytes())
        if _episodes(target) >= int(state["e"]):
            continue
        io.atomic_write(target, lambda tmp, s=state: _torch_save(s, tmp))
        written.append(target)
        for name in RUN_FILES:
            if not (out / name).exists():
                _copy(run / name, out / name)
        for f in _session_files(run):
            if not (out / "sessions" / f.name).exists():
                _copy(f, out / "sessions" / f.name)
    return written


def _session_files(run: Path) -> list[Path]:
    folder = run / "sessions"
    return [*sorted(folder.glob("session_*.npz")), *(folder / n for n in SESSION_FILES)]


def _episodes(ckpt: Path) -> int:
    """Episodes done in a local checkpoint; -1 when absent or unreadable."""
    import torch

    if not ckpt.exists():
        return -1
    try:
        return int(torch.load(ckpt, weights_only=False)["e"])
    except Exception:  # noqa: BLE001 - a torn file counts as none
        return -1


def _torch_save(state: dict, path: Path) -> None:
    import torch

    torch.save(state, path)


def _copy(src: Path, dest: Path) -> None:
    if src.exists():
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest)
