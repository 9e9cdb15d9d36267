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


# what a run folder needs to go on, besides its checkpoints: its config, the sessions already
# finished (so that they are not trained again) and the resume log
RUN_FILES = ("config.yaml",)
SESSION_FILES = ("resumes.jsonl",)


def _runs(root: Path) -> list[Path]:
    """Run folders under ``root`` with a saved session (finished, checkpointed or packed)."""
    found = {p.parent.parent for p in root.rglob("sessions/session_*") if _is_session(p)}
    return sorted(found)


def _is_session(path: Path) -> bool:
    return path.name.endswith((".npz", ".ckpt", SUFFIX)) and not path.name.startswith(".")


def _carry(run: Path, out: Path, overwrite: bool) -> list[Path]:
    """Copy a run folder's config, finished sessions and resume log to ``out``."""
    files = [run / n for n in RUN_FILES]
    files += [*sorted((run / "sessions").glob("session_*.npz"))]
    files += [run / "sessions" / n for n in SESSION_FILES]
    copied = []
    for f in files:
        target = out / f.relative_to(run)
        if f.exists() and (overwrite or not target.exists()):
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, target)
            copied.append(target)
    return copied


def pack_runs(src: Path, dest: Path) -> list[Path]:
    """Copy every saved session under ``src`` to ``dest``, part-way ones packed.

    Each run folder with a saved session goes to the same relative path under ``dest``, with
    its ``config.yaml``, finished sessions (``.npz``, small) and resume log; each checkpoint
    becomes ``session_NNNN.ckpt.xz``, replacing an older copy, and the packed checkpoint of a
    session that has finished since is removed. Returns the checkpoints written.
    """
    import torch

    src, dest = Path(src), Path(dest)
    written = []
    for run in _runs(src):
        out = dest / run.relative_to(src)
        _carry(run, out, overwrite=True)
        for ckpt in sorted((run / "sessions").glob("session_*.ckpt")):
            try:  # the time first: a checkpoint replaced meanwhile then looks older, not newer
                saved = _dt.datetime.fromtimestamp(ckpt.stat().st_mtime, _dt.timezone.utc)
                state = torch.load(ckpt, weights_only=False)
            except FileNotFoundError:  # the session finished meanwhile: its .npz next time
                continue
            data = pack(state, saved.isoformat(timespec="seconds"))
            target = out / "sessions" / (ckpt.stem + SUFFIX)
            io.atomic_write(target, lambda tmp, d=data: tmp.write_bytes(d))
            written.append(target)
        for old in (out / "sessions").glob("session_*" + SUFFIX):
            if (out / "sessions" / (old.name[: -len(SUFFIX)] + ".npz")).exists():
                old.unlink()  # finished: its result is carried instead
    return written


def unpack_runs(src: Path, dest: Path) -> list[Path]:
    """Put what :func:`pack_runs` carried under ``src`` back into the runs folder ``dest``.

    Config, finished sessions and resume log are copied where ``dest`` lacks them. A packed
    checkpoint goes back only where ``dest`` holds neither that session's result (``.npz``) nor
    a checkpoint at least as far on, so newer local work is never overwritten; it keeps the
    time it was saved. Returns the checkpoints written.
    """
    import os

    src, dest = Path(src), Path(dest)
    written = []
    for run in _runs(src):
        out = dest / run.relative_to(src)
        _carry(run, out, overwrite=False)
        for packed in sorted((run / "sessions").glob("session_*" + SUFFIX)):
            target = out / "sessions" / (packed.name[: -len(SUFFIX)] + ".ckpt")
            if target.with_suffix(".npz").exists():
                continue
            state, saved = unpack_with_time(packed.read_bytes())
            if _episodes(target) >= int(state["e"]):
                continue
            io.atomic_write(target, lambda tmp, s=state: _torch_save(s, tmp))
            if saved is not None:
                t = _dt.datetime.fromisoformat(saved).timestamp()
                os.utime(target, (t, t))
            written.append(target)
    return written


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
