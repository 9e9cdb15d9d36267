"""``ctrl-bench eval``: the trained agents a run kept (``save_model=true``) loaded again, their
greedy rollout replayed from the run's evaluation seed beside the control metrics the run
recorded, more episodes on request, and a video of one.

A deep session's agent is stable-baselines3's own zip (``sessions/agent_NNNN.zip``), loaded
with the tutored class's ``load`` (``CTDQN.load(path)`` opens it as well); a tabular one's is
its Q-table (``sessions/agent_NNNN.npz``), replayed by the scenario where it can
(:meth:`ctrl_bench.scenarios.base.Scenario.evaluate_table`).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench.run import protocol, store
from ctrl_bench.run.rundir import RunDirError
from ctrl_bench.run.specs import session_seeds

METRICS = ("J_greedy", "k_s", "e_s")  # the control metrics, as control.csv names them
FPS = 30  # the video's frames per second (gymnasium's render_fps where the env has none)


@dataclass
class Evaluated:
    """One session's evaluation: the replayed control metrics, those the run recorded, and
    the returns of the further episodes (empty without ``--episodes``)."""

    session: int
    kind: str
    control: dict | None
    recorded: dict | None
    returns: list[float] = field(default_factory=list)
    note: str = ""


def _spec(run_dir: Path):
    import yaml

    from ctrl_bench.config import build_spec
    from ctrl_bench.run.rundir import with_new_key_defaults

    path = run_dir / "config.yaml"
    if not path.is_file():
        raise RunDirError(f"{run_dir}: not a run folder (no config.yaml)")
    config = yaml.safe_load(path.read_text(encoding="utf-8"))
    return build_spec(with_new_key_defaults(config))


def _recorded(run_dir: Path) -> pd.DataFrame | None:
    for name in ("control.csv",):
        if (run_dir / name).exists():
            return pd.read_csv(run_dir / name).set_index("session")
    return None


def load_model(path: Path, meta: dict):
    """A saved deep agent: the tutored class of the class it was trained as, loaded on CPU."""
    from ctrl_bench.agents.tutored import tutored_class
    from ctrl_bench.checks import import_object

    return tutored_class(import_object(meta["class"])).load(path, device="cpu")


def _episodes(model, env, n: int, seed: int, deterministic: bool) -> list[float]:
    """The returns of ``n`` episodes (stable-baselines3's ``evaluate_policy``), the env seeded
    once with ``seed``."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([lambda: Monitor(env)])
    vec.seed(seed)
    returns, _ = evaluate_policy(
        model, vec, n_eval_episodes=n, deterministic=deterministic, return_episode_rewards=True
    )
    return [float(r) for r in returns]


def record_video(model, env, path: Path, seed: int, deterministic: bool) -> int:
    """One episode of ``model`` on ``env`` (rgb frames) written to ``path`` by ffmpeg
    (imageio-ffmpeg's encoder); the number of frames."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise RunDirError("--video needs imageio-ffmpeg: pip install 'ctrl-bench[video]'") from None
    obs, _ = env.reset(seed=seed)
    frames = [env.render()]
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, _, terminated, truncated, _ = env.step(action)
        frames.append(env.render())
        done = terminated or truncated
    env.close()
    h, w = frames[0].shape[:2]
    fps = int(env.metadata.get("render_fps") or FPS)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(str(path), (w, h), fps=fps, macro_block_size=1, quality=7)
    writer.send(None)  # start the encoder
    for frame in frames:
        writer.send(np.ascontiguousarray(frame[:h, :w, :3]))
    writer.close()
    return len(frames)


def evaluate(
    run_dir: Path,
    session: int | None = None,
    episodes: int = 0,
    deterministic: bool = False,
    video: Path | None = None,
) -> list[Evaluated]:
    """Every kept agent of the run in ``run_dir`` (or session ``session``'s): the greedy
    rollout from the session's evaluation seed (the run's own, so a run whose greedy record
    is its final policy's gives the same metrics), then ``episodes`` episodes of the policy
    (greedy with ``deterministic``, else as it acts without its tutor), and with ``video`` one
    episode of the first session to that file.

    :raises RunDirError: not a run folder, no agent kept, a foreign or unreadable agent file
    """
    run_dir = Path(run_dir)
    spec = _spec(run_dir)
    sc = spec.scenario
    wanted = [session] if session is not None else list(range(spec.sessions))
    if session is not None and not 0 <= session < spec.sessions:
        raise RunDirError(f"--session {session}: the run has sessions 0-{spec.sessions - 1}")
    seeds = session_seeds(spec.seed, spec.sessions)
    recorded = _recorded(run_dir)
    found = {k: a for k in wanted if (a := store.find_agent(run_dir, k)) is not None}
    if not found:
        raise RunDirError(
            f"{run_dir}: no saved agent for session{'s' if session is None else ''} "
            f"{', '.join(map(str, wanted))} (runs keep them with save_model=true; older runs "
            "and the tutor alone or random actions have none)"
        )
    out = []
    for k, (path, meta) in found.items():
        mine = store.session_fingerprint(run_dir, k)
        if mine is not None and meta.get("fingerprint") not in (None, mine):
            raise RunDirError(
                f"{path} was saved by another config or seed than the session beside it: "
                "move it away"
            )
        rec = None
        if recorded is not None and k in recorded.index:
            rec = {m: float(recorded.loc[k, m]) for m in METRICS if m in recorded.columns}
        _model_seed, eval_seed = protocol.split_seed(seeds[k])
        if meta["kind"] == "qtable":
            with np.load(path, allow_pickle=False) as z:
                Q = z["Q"]
            if episodes or video is not None:
                raise RunDirError(
                    "--episodes and --video take a deep agent's saved model; a Q-table is "
                    "replayed by its scenario's greedy rollout only"
                )
            replay = sc.evaluate_table(spec, Q)
            note = "" if replay is not None else (
                f"env={getattr(sc, 'name', '?')}: a Q-table cannot be replayed here (its "
                "greedy rollout needs the env's state after training)"
            )  # fmt: skip
            out.append(Evaluated(k, "qtable", replay[0] if replay else None, rec, note=note))
            continue
        model = load_model(path, meta)
        steps = sc.evaluation_steps(spec.steps)
        control, _ = sc.evaluate(_greedy(model), sc.make_deep_env(steps), steps, eval_seed)
        item = Evaluated(k, "model", control, rec)
        if _snapshot_before_end(spec):
            item.note = (
                f"the run's greedy record is the snapshot after episode "
                f"{spec.agent.snapshot_episode}, not this final agent"
            )
        if episodes:
            env = sc.make_deep_env(spec.steps)
            item.returns = _episodes(model, env, episodes, eval_seed + 1, deterministic)
        if video is not None and k == next(iter(found)):
            env = sc.make_video_env(spec.steps)
            if env is None:
                raise RunDirError(f"--video: env={getattr(sc, 'name', '?')} draws no frames")
            record_video(model, env, Path(video), eval_seed, deterministic)
        out.append(item)
    return out


def _greedy(model):
    from ctrl_bench.run.engines.sb3 import greedy

    return greedy(model)


def _snapshot_before_end(spec) -> bool:
    snap = getattr(spec.agent, "snapshot_episode", None)
    return snap is not None and 0 < snap <= spec.episodes


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.6g}"


def render(results: list[Evaluated], file=None) -> None:
    """One line per session: the replayed control metrics, the recorded ones in brackets, and
    the further episodes' mean and std of the return."""
    for r in results:
        cells = []
        for m in METRICS:
            ours = r.control.get(m) if r.control else None
            theirs = r.recorded.get(m) if r.recorded else None
            cells.append(f"{m} {_fmt(ours)} (run: {_fmt(theirs)})")
        line = f"session {r.session}: " + ", ".join(cells)
        if r.returns:
            arr = np.array(r.returns)
            line += f"; {len(arr)} episodes: return {arr.mean():.6g} ± {arr.std(ddof=0):.3g}"
        print(line + (f"  [{r.note}]" if r.note else ""), file=file or sys.stdout)
