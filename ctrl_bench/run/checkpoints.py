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

Every checkpoint is read by :func:`load_state` / :func:`unpack_with_time`: ``torch.load`` with
``weights_only=True`` and nothing allowed beyond tensors, plain Python values and the numpy
arrays the states hold (:data:`ALLOWED_NUMPY`), so a file with a planted pickle payload raises
:class:`CheckpointError` instead of running it. Carrying copies regular files only: a symlink
under a runs folder is skipped, never followed.
"""

from __future__ import annotations

import datetime as _dt
import io as _io
import lzma
import pickle
import re
import shutil
from pathlib import Path
from typing import IO

import numpy as np

from ctrl_bench import io

SUFFIX = ".ckpt.xz"
_FRAMES = "__frames__"  # marks a deduplicated array inside a packed state
_SAVED = "__saved__"  # when the packed checkpoint was written, ISO 8601 UTC
_ADVICE = "delete it to start that session over"


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded safely: torn, not a checkpoint, or one whose pickle
    would run code. ``str()`` is one line naming the file, why, and what to do."""

    def __init__(self, path: str | Path, why: str, unsafe: bool = False, cause: str = ""):
        self.path, self.why = str(path), " ".join(str(why).split())
        self.unsafe = unsafe  # its pickle asks for more than weights: it would run code
        self.cause = cause or type(self).__name__  # what torch raised, or what was missing
        super().__init__(f"{self.path}: {self.why}; {_ADVICE}")

    def __reduce__(self):  # crosses a process pool intact
        return (type(self), (self.path, self.why, self.unsafe, self.cause))


# numpy dtypes of the arrays a checkpoint holds: the replay buffer (float32 observations and
# flags, int64 actions; uint8 frames for car racing), records and trajectories (float64), the
# MT19937 key of numpy's global RNG (uint32), a packed buffer's frame index (int32)
_DTYPES = ("float32", "float64", "int32", "int64", "uint8", "uint32")


def _allowed_numpy() -> list:
    """What ``torch.load(weights_only=True)`` must be allowed to rebuild numpy arrays, numpy
    scalars and their dtypes: the rebuilding functions (under numpy 2's ``numpy._core`` name
    and numpy 1's ``numpy.core``, for files written under either), ``ndarray``, ``dtype`` and
    the dtype classes of :data:`_DTYPES`. Nothing here runs code of the file's choosing."""
    try:
        from numpy._core import multiarray
    except ImportError:  # numpy 1.x
        from numpy.core import multiarray
    allowed: list = [np.ndarray, np.dtype, *(type(np.dtype(t)) for t in _DTYPES)]
    for name in ("_reconstruct", "scalar"):
        func = getattr(multiarray, name)
        allowed += [(func, f"numpy.{core}.multiarray.{name}") for core in ("_core", "core")]
    return allowed


ALLOWED_NUMPY = tuple(_allowed_numpy())  # the whole allow-list, beyond torch's own weights-only set


def _why(e: BaseException) -> str:
    """One line on why torch could not load a file."""
    text = str(e)
    if isinstance(e, pickle.UnpicklingError) and text.startswith("Weights only load failed"):
        found = (
            re.search(r"GLOBAL (\S+)", text)
            or re.search(r"but got <class '([^']+)'>", text)
            or re.search(r"reduce for callable (\S+)", text)
        )
        what = f"it needs {found.group(1)}" if found else "it holds more than weights"
        return f"not a ctrl-bench checkpoint that loads without running code ({what})"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    first = lines[0].split(". ")[0] if lines else ""
    return f"torn or not a checkpoint ({type(e).__name__}: {first})".replace(": )", ")")


def _torch_load(f: IO[bytes], name: str | Path, require=("training", "e")) -> dict:
    """``torch.load`` with weights only and :data:`ALLOWED_NUMPY`; a state dict with the keys
    ``require`` (by default those this module reads), or :class:`CheckpointError`."""
    import warnings

    import torch

    try:
        with torch.serialization.safe_globals(list(ALLOWED_NUMPY)), warnings.catch_warnings():
            # a plain pickle of another protocol: torch warns before it refuses it, and the
            # refusal below is the one line the user gets
            warnings.filterwarnings("ignore", "Detected pickle protocol", UserWarning)
            state = torch.load(f, weights_only=True, map_location="cpu")
    except Exception as e:  # noqa: BLE001 - refused, torn or foreign: whatever torch raises
        why = _why(e)
        unsafe = why.startswith("not a ctrl-bench checkpoint that loads without running code")
        raise CheckpointError(name, why, unsafe, type(e).__name__) from None
    for key in require:
        if not isinstance(state, dict) or key not in state:
            raise CheckpointError(name, f"not a ctrl-bench checkpoint (no {key!r})")
    if "training" in require and not isinstance(state["training"], dict):
        raise CheckpointError(name, "not a ctrl-bench checkpoint (its 'training' or 'e')")
    if not isinstance(state["e"], int | np.integer):
        raise CheckpointError(name, "not a ctrl-bench checkpoint (its 'training' or 'e')")
    return state


def _open(path: str | Path) -> IO[bytes]:
    try:
        return open(path, "rb")  # noqa: SIM115 - the caller closes it
    except FileNotFoundError:
        raise
    except OSError as e:
        raise CheckpointError(path, f"cannot read it ({e.strerror or type(e).__name__})") from None


def save_state(path: str | Path, state: dict) -> Path:
    """Write a session checkpoint (``torch.save``), atomically: ``path`` is always absent, its
    previous version, or complete. Returns ``path``."""
    import torch

    def write(tmp):
        try:
            torch.save(state, tmp)
        except RuntimeError as e:  # torch's writer reports a full disk so, not as OSError
            raise OSError(f"torch.save: {' '.join(str(e).split())[:120]}") from None

    return io.atomic_write(path, write)


def load_state(path: str | Path, require=("training", "e")) -> dict:
    """A session checkpoint written by :func:`save_state`, loaded without running any of its
    code (tensors on the CPU); ``require``: the keys it must hold.

    :raises FileNotFoundError: there is no such file
    :raises CheckpointError: it is torn, not a checkpoint, or would run code
    """
    with _open(path) as f:
        return _torch_load(f, path, require)


def load_state_bytes(data: bytes, name: str | Path) -> dict:
    """:func:`load_state` of a checkpoint's bytes; ``name`` (its file) goes in the error."""
    return _torch_load(_io.BytesIO(data), name)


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


def unpack(data: bytes, name: str | Path = "packed checkpoint") -> dict:
    """Inverse of :func:`pack`: the state as it was.

    :raises CheckpointError: as :func:`unpack_with_time`
    """
    return unpack_with_time(data, name)[0]


def unpack_with_time(
    data: bytes, name: str | Path = "packed checkpoint"
) -> tuple[dict, str | None]:
    """The state and when its checkpoint was written (``saved`` of :func:`pack`), loaded as
    :func:`load_state` loads, without running any of its code.

    :param name: the packed file, for the error message
    :raises CheckpointError: not a complete ``.ckpt.xz`` of a checkpoint, or one that would
        run code
    """
    try:
        raw = lzma.decompress(data)
    except lzma.LZMAError as e:
        raise CheckpointError(name, f"torn or not a packed checkpoint (LZMAError: {e})") from None
    state = load_state_bytes(raw, name)
    saved = state.pop(_SAVED, None)
    try:
        state["training"] = dict(state["training"])
        state["training"]["buffer"] = _redupe(state["training"]["buffer"])
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
        why = f"not a packed checkpoint (its replay buffer: {type(e).__name__}: {e})"
        raise CheckpointError(name, why) from None
    if saved is not None and not isinstance(saved, str):
        raise CheckpointError(name, "not a packed checkpoint (its saving time is no text)")
    return state, saved


def load_packed(path: str | Path) -> tuple[dict, str | None]:
    """:func:`unpack_with_time` of the file ``path`` (``session_NNNN.ckpt.xz``).

    :raises FileNotFoundError: there is no such file
    :raises CheckpointError: as :func:`unpack_with_time`, or the file cannot be read
    """
    with _open(path) as f:
        try:
            data = f.read()
        except OSError as e:
            why = f"cannot read it ({e.strerror or type(e).__name__})"
            raise CheckpointError(path, why) from None
    return unpack_with_time(data, path)


# what a run folder needs to go on, besides its checkpoints: its config, the sessions already
# finished (so that they are not trained again) and the resume log
RUN_FILES = ("config.yaml",)
SESSION_FILES = ("resumes.jsonl",)


def _runs(root: Path) -> list[Path]:
    """Run folders under ``root`` with a saved session (finished, checkpointed or packed)."""
    found = {
        p.parent.parent
        for p in root.rglob("sessions/session_*")
        if _is_session(p) and _regular(p, root)
    }
    return sorted(found)


def _is_session(path: Path) -> bool:
    return path.name.endswith((".npz", ".ckpt", SUFFIX)) and not path.name.startswith(".")


def _regular(path: Path, root: Path) -> bool:
    """Whether ``path`` is a regular file inside ``root``: not a symlink (nor reached through
    one that leads outside), a folder, a device or a pipe. Only these are carried."""
    try:
        return (
            not path.is_symlink()
            and path.is_file()
            and path.resolve().is_relative_to(root.resolve())
        )
    except OSError:
        return False


def _sessions(run: Path, pattern: str) -> list[Path]:
    """The regular files of ``run/sessions`` that match ``pattern``, sorted."""
    return sorted(p for p in (run / "sessions").glob(pattern) if _regular(p, run))


def _copy(src: Path, target: Path) -> None:
    """Copy ``src`` to ``target`` with its times, never writing through a symlink there."""
    io.atomic_write(target, lambda tmp: shutil.copy2(src, tmp))


def _carry(run: Path, out: Path, overwrite: bool) -> list[Path]:
    """Copy a run folder's config, finished sessions and resume log to ``out`` (regular files
    only: a symlink is skipped)."""
    files = [run / n for n in RUN_FILES]
    files += _sessions(run, "session_*.npz")
    files += [run / "sessions" / n for n in SESSION_FILES]
    copied = []
    for f in files:
        target = out / f.relative_to(run)
        if _regular(f, run) and (overwrite or not (target.exists() or target.is_symlink())):
            _copy(f, target)
            copied.append(target)
    return copied


def pack_runs(src: Path, dest: Path) -> list[Path]:
    """Copy every saved session under ``src`` to ``dest``, part-way ones packed.

    Each run folder with a saved session goes to the same relative path under ``dest``, with
    its ``config.yaml``, finished sessions (``.npz``, small) and resume log; each checkpoint
    becomes ``session_NNNN.ckpt.xz``, replacing an older copy, and the packed checkpoint of a
    session that has finished since is removed. Symlinks are skipped. Returns the checkpoints
    written.

    :raises CheckpointError: a checkpoint under ``src`` is torn or would run code (nothing of
        it runs; what was written before stays)
    """
    src, dest = Path(src), Path(dest)
    written = []
    for run in _runs(src):
        out = dest / run.relative_to(src)
        _carry(run, out, overwrite=True)
        for ckpt in _sessions(run, "session_*.ckpt"):
            try:  # the time first: a checkpoint replaced meanwhile then looks older, not newer
                saved = _dt.datetime.fromtimestamp(ckpt.stat().st_mtime, _dt.timezone.utc)
                state = load_state(ckpt)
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
    time it was saved. Symlinks under ``src`` are skipped. Returns the checkpoints written.

    :raises CheckpointError: a packed checkpoint under ``src`` is torn or would run code
    """
    import os

    src, dest = Path(src), Path(dest)
    written = []
    for run in _runs(src):
        out = dest / run.relative_to(src)
        _carry(run, out, overwrite=False)
        for packed in _sessions(run, "session_*" + SUFFIX):
            target = out / "sessions" / (packed.name[: -len(SUFFIX)] + ".ckpt")
            if target.with_suffix(".npz").exists():
                continue
            state, saved = load_packed(packed)
            if _episodes(target) >= int(state["e"]):
                continue
            save_state(target, state)
            if saved is not None:
                t = _dt.datetime.fromisoformat(saved).timestamp()
                os.utime(target, (t, t))
            written.append(target)
    return written


def _episodes(ckpt: Path) -> int:
    """Episodes done in a local checkpoint; -1 when absent, torn or unsafe (it is replaced)."""
    try:
        return int(load_state(ckpt)["e"])
    except (FileNotFoundError, CheckpointError, TypeError, ValueError):
        return -1
