"""S sessions x E episodes: seeding, parallel sessions, per-episode records, results files."""

from __future__ import annotations

import datetime as _dt
import multiprocessing as mp
import os
import platform
import queue
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench import io, metrics, records, rundir
from ctrl_bench.agents import tabular as tab
from ctrl_bench.checks import NumericalFault  # noqa: F401 - re-exported: the runner's vocabulary
from ctrl_bench.design import Design
from ctrl_bench.records import (  # noqa: F401 - re-exported: the results files' columns
    CONTROL_COLUMNS,
    EPISODE_COLUMNS,
    GREEDY_COLUMNS,
    TRACK_COLUMNS,
)
from ctrl_bench.rundir import (  # noqa: F401 - re-exported: the runner's vocabulary
    IGNORED_FOR_RESUME,
    NEW_KEY_DEFAULTS,
    SESSIONS_DIR,
    RunDirError,
)
from ctrl_bench.tutors import TutorSpec

ENGINES = ("fast", "gym")
DISCRETE_DEEP = frozenset({"dqn", "ctdqn", "qrdqn", "ctqrdqn"})  # on a Discrete action space
CONTINUOUS_DEEP = frozenset({"sac", "ctsac", "td3", "cttd3"})  # on a Box action space
FAST_ALGOS = frozenset({"dqn", "ctdqn"})  # the ones the fast deep engine trains


@dataclass(frozen=True)
class TabularAgent:
    """Parameters of the tabular Q-learning core and its switching rule.

    :param name: ql, ctql, pctql, mpql, tutor or random
    :param alpha: learning rate of (5.4)
    :param gamma: discount factor of (5.4)
    :param epsilon: epsilon^rl of the epsilon-greedy policy (5.3)
    :param epsilon_c: epsilon^c of the tutor policy (5.2)
    :param omega: pCTQL's probability of the tutor's action (5.10)
    :param d_bar: mpQL's goal region G = {x : ||x - x*|| < d_bar} (4.1)
    :param k_s: mpQL's settling time requirement (4.1)
    :param k_p: mpQL's presence time requirement (4.2)
    :param sigma: mpQL's threshold on the return (4.7) and on max_u Q (Algorithm 1)
    """

    name: str
    alpha: float
    gamma: float
    epsilon: float
    epsilon_c: float
    omega: float = 0.0
    d_bar: float = 0.0
    k_s: int = 0
    k_p: int = 0
    sigma: float = 0.0

    @property
    def rule(self) -> int:
        return tab.RULES[self.name]

    @property
    def beta(self) -> float:
        if self.rule == tab.PCTQL:
            return tab.pctql_beta(self.omega, self.epsilon_c)
        return 1.0

    def params(self) -> tab.AgentParams:
        return tab.AgentParams(
            rule=self.rule,
            alpha=self.alpha,
            gamma=self.gamma,
            epsilon=self.epsilon,
            epsilon_c=self.epsilon_c,
            beta=self.beta,
            sigma=self.sigma,
        )


@dataclass(frozen=True)
class DeepAgent:
    """A deep off-policy agent: DQN or CT-DQN (Section 5.3, Appendix A.1), QR-DQN, SAC or TD3,
    tutored (``ct*``) or not (:mod:`ctrl_bench.agents.tutored`).

    :param name: dqn, ctdqn, qrdqn, ctqrdqn, sac, ctsac, td3 or cttd3 (each untutored one is
        its tutored class with omega = 0)
    :param omega: probability of the tutor's action at a training step (5.10)
    :param net_arch: hidden layer sizes of the Q-network (ReLU)
    :param learning_rate: Adam learning rate
    :param gamma: discount factor
    :param epsilon: epsilon^rl, constant (DQN, QR-DQN)
    :param buffer_size: replay buffer size N_b
    :param batch_size: minibatch sampled at every step
    :param learning_starts: steps of random actions before learning (the thesis has none: 0)
    :param snapshot_episode: the greedy policy's control metrics are taken after this episode
    :param policy: mlp (dense layers ``net_arch``) or cnn (A.1's convolutional body, then a
        dense layer of ``net_arch[0]``)
    :param action_noise: TD3's Gaussian exploration noise, std on the [-1, 1]-scaled action
    :param kwargs: the algorithm's other constructor arguments, as (name, value) pairs
    """

    name: str
    omega: float
    net_arch: tuple[int, ...]
    learning_rate: float
    gamma: float
    epsilon: float
    buffer_size: int
    batch_size: int
    learning_starts: int
    snapshot_episode: int
    policy: str = "mlp"
    action_noise: float = 0.0
    kwargs: tuple = ()

    @property
    def q_learner(self) -> bool:
        """DQN's family (a Q-network, epsilon-greedy, A.1's target copy per episode)."""
        return self.name in DISCRETE_DEEP


@dataclass(frozen=True)
class RunSpec:
    """One run: a scenario (:class:`ctrl_bench.scenarios.base.Scenario`), an agent, a tutor
    and the runner's settings."""

    scenario: object
    agent: TabularAgent | DeepAgent
    tutor: TutorSpec | None
    sessions: int
    episodes: int
    steps: int
    seed: int
    engine: str = "fast"
    jobs: int | None = None
    design: Design | None = None  # mpQL's reward design (Chapter 4)
    session: int | None = None  # run only this session of the S (a unit of work for a cluster)
    checkpoint_every: int = 0  # deep agents: save the session every this many episodes (0: off)
    checkpoint_dir: str | None = None  # set by :func:`run`: the run's sessions/ folder


def session_seeds(seed: int, sessions: int) -> list[np.random.SeedSequence]:
    """One independent seed sequence per session, spawned from the run's root seed."""
    return np.random.SeedSequence(seed).spawn(sessions)


class Interrupted(Exception):
    """Ctrl-C or SIGTERM stopped the run; ``str()`` says what is saved (exit code 130)."""


def run_session(
    spec: RunSpec,
    session: int,
    seed: np.random.SeedSequence,
    progress=None,
    fingerprint: str | None = None,
) -> dict:
    """Train one session and roll out its final policy; returns raw arrays.

    :param progress: called with (session, number of episodes just finished)
    :param fingerprint: what produced the session (:func:`ctrl_bench.rundir.fingerprint`),
        carried by its checkpoints
    :raises NumericalFault: when a return or a Q-value becomes NaN or infinite
    """
    if isinstance(spec.agent, DeepAgent):
        if lockstep(spec):
            prints = {session: fingerprint} if fingerprint is not None else None
            return run_group(spec, [(session, seed)], progress, prints)[0]
        return run_deep_session(spec, session, seed, progress, fingerprint)
    if spec.scenario.tabular:
        return spec.scenario.run_tabular(spec, session, seed, progress)
    return run_policy_session(spec, session, seed, progress)


def lockstep(spec: RunSpec) -> bool:
    """Whether the run's sessions train together on the fast deep engine
    (:mod:`ctrl_bench.agents.lockstep`): DQN / CT-DQN with ``engine=fast``."""
    return (
        isinstance(spec.agent, DeepAgent)
        and spec.agent.name in FAST_ALGOS
        and spec.engine == "fast"
    )


def run_group(spec: RunSpec, items: list, progress=None, fingerprints=None) -> list[dict]:
    """Sessions ``items`` ((index, seed sequence), ...) trained together on the fast deep
    engine; their raw results in the order they finished."""
    from ctrl_bench.agents.lockstep import run_sessions

    return list(run_sessions(spec, items, progress, fingerprints, STORE))


def greedy(model):
    """obs -> the model's greedy action (``deterministic=True``: the tutor never acts)."""
    if model.action_space.shape:  # a Box: the action vector
        return lambda obs: model.predict(obs, deterministic=True)[0]
    return lambda obs: int(model.predict(obs, deterministic=True)[0])


def run_policy_session(spec: RunSpec, session: int, seed: np.random.SeedSequence, progress=None):
    """The tutor alone or uniformly random actions on the deep agents' env (a scenario without
    a tabular view): E episodes recorded as a learner's are, then one evaluation rollout."""
    sc = spec.scenario
    env_seed, eval_seed = (int(v) for v in seed.generate_state(2) % (2**31))
    rng = np.random.default_rng(seed)
    env = sc.make_deep_env(spec.steps)
    eval_steps = sc.evaluation_steps(spec.steps)
    eval_env = sc.make_deep_env(eval_steps)
    space = env.action_space
    if spec.agent.rule == tab.TUTOR:
        tutor = sc.make_tutor(spec.tutor)
        if space.shape:  # a Box: the tutor's vector clipped to it, as the tutored agents take it

            def act(obs):
                a = np.asarray(tutor(obs), dtype=space.dtype).reshape(space.shape)
                return np.clip(a, space.low, space.high)
        else:

            def act(obs):
                return int(tutor(obs))

        source = tab.SRC_TUTOR
    elif space.shape:  # uniform on the Box, from the session's generator

        def act(obs):
            return rng.uniform(space.low, space.high).astype(space.dtype)

        source = tab.SRC_RANDOM
    else:
        n = int(space.n)
        act, source = (lambda obs: tab.random_action(n, rng)), tab.SRC_RANDOM
    out = records.empty(spec.episodes)
    for e in range(spec.episodes):
        obs, _ = env.reset(seed=env_seed if e == 0 else None)
        ret, k, info = 0.0, 0, {}
        for k in range(1, spec.steps + 1):  # noqa: B007 - k: the episode's length
            obs, r, terminated, truncated, info = env.step(act(obs))
            ret += float(r)
            if terminated or truncated:
                break
        out[e, records.RETURN], out[e, records.LENGTH] = ret, k
        out[e, records.GOAL] = float(bool(info.get("goal", False)))
        out[e, records.SOURCES + source] = k
        records.check_finite(-1 if np.isfinite(ret) else 0, session, e, out)
        if progress is not None:
            progress(session, 1)
    control, traj = sc.evaluate(act, eval_env, eval_steps, eval_seed)
    return records.raw(session, out, traj, control)


def build_model(a: DeepAgent, env, tutor, seed: int):
    """The stable-baselines3 (or sb3-contrib) model of a deep agent on ``env``: DQN's family
    trained as A.1 trains DQN (a minibatch at every step, a constant epsilon, the target copied
    at each episode end by a callback), SAC and TD3 with their own settings (``a.kwargs``)."""
    from stable_baselines3.common.noise import NormalActionNoise

    from ctrl_bench.agents import tutored
    from ctrl_bench.agents.ctdqn import CTDQN

    kwargs = dict(a.kwargs)
    policy_kwargs: dict = {"net_arch": list(a.net_arch), **kwargs.pop("policy_kwargs", {})}
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])  # [1, episode] from YAML
    common = dict(
        tutor=tutor,
        omega=a.omega,
        learning_rate=a.learning_rate,
        buffer_size=a.buffer_size,
        learning_starts=a.learning_starts,
        batch_size=a.batch_size,
        gamma=a.gamma,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    if a.q_learner:
        if a.policy == "cnn":
            from ctrl_bench.agents.cnn import ThesisCNN

            policy_kwargs = {
                "features_extractor_class": ThesisCNN,
                "features_extractor_kwargs": {"features_dim": int(a.net_arch[0])},
                "net_arch": [],
                # the fused CPU Adam: a quarter of the default's time on this network, same maths
                "optimizer_kwargs": {"fused": True},
                **{k: v for k, v in policy_kwargs.items() if k != "net_arch"},  # n_quantiles
            }
        cls = CTDQN if a.name in FAST_ALGOS else tutored.CTQRDQN
        return cls(
            "CnnPolicy" if a.policy == "cnn" else "MlpPolicy",
            env,
            train_freq=1,  # a minibatch at every step (A.1)
            gradient_steps=1,
            target_update_interval=2**62,  # the target is updated per episode, by a callback
            exploration_initial_eps=a.epsilon,  # constant epsilon^rl
            exploration_final_eps=a.epsilon,
            policy_kwargs=policy_kwargs,
            **common,
            **kwargs,
        )
    if a.name in ("td3", "cttd3"):
        n = int(np.prod(env.action_space.shape))
        if a.action_noise > 0:
            kwargs["action_noise"] = NormalActionNoise(np.zeros(n), a.action_noise * np.ones(n))
        cls = tutored.CTTD3
    else:
        cls = tutored.CTSAC
    return cls("MlpPolicy", env, policy_kwargs=policy_kwargs, **common, **kwargs)


def run_deep_session(
    spec: RunSpec,
    session: int,
    seed: np.random.SeedSequence,
    progress=None,
    fingerprint: str | None = None,
):
    """Train DQN / CT-DQN for E episodes; control metrics of the greedy snapshot (A.1, 5.4).

    With ``spec.checkpoint_every`` and ``spec.checkpoint_dir`` the session saves its whole
    training state every so many episodes and, when started again, continues from the last
    save: the records equal an uninterrupted run's.
    """
    import torch

    from ctrl_bench.agents.ctdqn import (
        Checkpoint,
        EpisodeRecorder,
        EpisodeTargetUpdate,
        restore_training_state,
    )

    torch.set_num_threads(1)  # one thread per session process
    a, sc = spec.agent, spec.scenario
    model_seed, eval_seed = (int(v) for v in seed.generate_state(2) % (2**31))
    env = sc.make_deep_env(spec.steps)
    eval_steps = sc.evaluation_steps(spec.steps)
    eval_env = sc.make_deep_env(eval_steps)
    tutor = sc.make_tutor(spec.tutor) if spec.tutor is not None else None

    def evaluate(model):
        return sc.evaluate(greedy(model), eval_env, eval_steps, eval_seed)

    model = build_model(a, env, tutor, model_seed)
    snapshot = {}

    def on_episode(e, rec):
        if not np.isfinite(rec.out[e - 1, 0]):
            raise NumericalFault(f"session {session}, episode {e}: a NaN or infinite return")
        if not all(torch.isfinite(w).all() for w in model.policy.parameters()):
            raise NumericalFault(
                f"session {session}, episode {e}: a NaN or infinite network weight (the loss "
                "diverged); the session stops"
            )
        if e == a.snapshot_episode:
            snapshot["control"], snapshot["traj"] = evaluate(model)
        if progress is not None:
            progress(session, 1)

    rec = EpisodeRecorder(spec.episodes, on_episode)
    # A.1: DQN's target copied at each episode end; SAC and TD3 keep their own soft updates
    callbacks = [EpisodeTargetUpdate(), rec] if a.q_learner else [rec]
    resumed = False
    if spec.checkpoint_every and spec.checkpoint_dir:
        path = Path(spec.checkpoint_dir) / f"session_{session:04d}.ckpt"
        state = _load_checkpoint(path, spec, fingerprint)
        if state is not None:
            restore_training_state(model, env, state["training"])
            rec.out[:] = state["out"]
            rec.e = int(state["e"])
            snapshot.update(state["snapshot"])
            resumed = True
            _log_resume(path.parent, session, rec.e)
            if progress is not None:
                progress(session, rec.e)

        def save(training):
            _save_checkpoint(
                path,
                {
                    "training": training,
                    "out": rec.out.copy(),
                    "e": rec.e,
                    "snapshot": dict(snapshot),
                    "shape": rec.out.shape,
                    "fingerprint": fingerprint,
                },  # fmt: skip
            )

        callbacks.append(Checkpoint(spec.checkpoint_every, save, rec, env))
    remaining = (spec.episodes - rec.e) * spec.steps
    model.learn(total_timesteps=remaining, callback=callbacks, reset_num_timesteps=not resumed)
    if not snapshot:  # fewer episodes than the snapshot episode: the final policy
        snapshot["control"], snapshot["traj"] = evaluate(model)
    return records.raw(session, rec.out, snapshot["traj"], snapshot["control"])


RESUMES_FILE = "resumes.jsonl"  # in sessions/: one line per session continued from a checkpoint


def _log_resume(folder: Path, session: int, episode: int) -> None:
    """Note that ``session`` continued from its checkpoint after ``episode`` (for run.json)."""
    import json

    line = {
        "session": session,
        "from_episode": episode,
        "at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "git_commit": git_commit(),
        "cpu": machine()["cpu"],  # a checkpoint carried to another kind of CPU may round apart
    }
    try:
        with open(folder / RESUMES_FILE, "a") as f:
            f.write(json.dumps(line) + "\n")
    except OSError as e:
        raise io.WriteError(f"cannot write {folder / RESUMES_FILE}: {e.strerror}") from None


def _read_resumes(folder: Path) -> list[dict]:
    import json

    try:
        text = (folder / RESUMES_FILE).read_text()
    except OSError:
        return []
    lines = []
    for ln in text.splitlines():
        try:
            lines.append(json.loads(ln))
        except ValueError:  # a line torn by a stop mid-write: the others still count
            continue
    return lines


def _save_checkpoint(path: Path, state: dict) -> None:
    from ctrl_bench import checkpoints

    checkpoints.save_state(path, state)


def _load_checkpoint(path: Path, spec: RunSpec, fingerprint: str | None = None) -> dict | None:
    """A session checkpoint of this spec's shape, or None (absent, or of another shape: the
    session starts over, with a warning).

    It is read without running code (:func:`ctrl_bench.checkpoints.load_state`).

    :raises RunDirError: the file does not load that way (torn, foreign, or carrying code),
        or it carries the fingerprint of another config or seed
    """
    from ctrl_bench import checkpoints

    if not path.exists():
        return None
    try:
        state = checkpoints.load_state(path)
    except checkpoints.CheckpointError as e:
        raise RunDirError(str(e)) from None  # a plain error: it crosses the process pool
    found = state.get("fingerprint")
    if found is not None and fingerprint is not None and found != fingerprint:
        raise RunDirError(_foreign_session(path, found, fingerprint))
    if tuple(state.get("shape", ())) != (spec.episodes, records.N_OUT):
        _warn(f"{path} does not fit this run's shape: the session starts over")
        return None
    return state


class _Store:
    """The fast deep engine's access to the runner's session checkpoints and resume log."""

    @staticmethod
    def load(path, spec, fingerprint):
        return _load_checkpoint(path, spec, fingerprint)

    @staticmethod
    def save(path, state):
        _save_checkpoint(path, state)

    @staticmethod
    def resumed(folder, session, episode):
        _log_resume(folder, session, episode)


STORE = _Store()


def session_progress(root: Path, block: int = 25) -> list[dict]:
    """Where every saved session under ``root`` stands: finished (its ``.npz``) or part-way (its
    checkpoint, or a packed one of :mod:`ctrl_bench.checkpoints`), with the episodes done and
    the mean return over each ``block`` of them.

    For long resumable runs (car racing): it reads the files the runner writes and trains
    nothing, so it can watch a study while the study goes on.
    """
    from ctrl_bench import checkpoints

    rows = []
    for path in sorted(Path(root).rglob(f"{SESSIONS_DIR}/session_*")):
        packed = path.name.endswith(checkpoints.SUFFIX)
        if path.suffix not in (".npz", ".ckpt") and not packed:
            continue
        name = rundir.SESSION_NAME.match(path.name)
        if name is None or not path.is_file():
            raise RunDirError(rundir.foreign_file(path))
        row = {
            "run": str(path.parent.parent.relative_to(root)),
            "session": int(name.group(1)),
            "state": {".npz": "finished", ".ckpt": "checkpoint"}.get(path.suffix, "packed"),
            "saved": _dt.datetime.fromtimestamp(path.stat().st_mtime, _dt.timezone.utc),
        }
        try:
            if path.suffix == ".npz":
                with np.load(path) as z:
                    out = z["out"]
                done = len(out)
            elif packed:  # a carried checkpoint: its own time, not the file's (a clone's)
                state, saved = checkpoints.load_packed(path)
                out, done = state["out"], int(state["e"])
                if saved is not None:
                    row["saved"] = _dt.datetime.fromisoformat(saved)
            else:
                state = checkpoints.load_state(path, require=("out", "e"))
                out, done = state["out"], int(state["e"])
        except checkpoints.CheckpointError as e:
            if e.unsafe:  # a file that would run code: refused, never read on
                raise RunDirError(str(e)) from None
            rows.append({**row, "error": f"unreadable ({e.cause})"})
            continue
        except Exception as e:  # noqa: BLE001 - a torn file: say so and go on
            rows.append({**row, "error": f"unreadable ({type(e).__name__})"})
            continue
        returns = np.asarray(out)[:done, records.RETURN]
        row.update(
            episodes=done,
            of=len(out),
            block_means=[float(returns[i : i + block].mean()) for i in range(0, done, block)],
        )
        rows.append(row)
    return rows


def session_records(spec: RunSpec, raw: dict) -> dict:
    """The tidy records of one session: its episodes, control metrics and the scenario's
    per-run files (greedy.csv, tracks.csv, ...)."""
    session = raw["session"]
    sc = spec.scenario
    if not sc.episodic:  # a scenario of its own records (the epidemic's Monte Carlo)
        return {"session": session, "files": sc.records(session, raw)}
    extra = sc.extra_episode_columns if raw["out"].shape[1] > records.N_OUT else ()
    episodes = records.episodes_frame(session, raw["out"], extra)
    control = {
        k: (None if np.isnan(v) else (int(v) if k == "k_s" else float(v)))
        for k, v in zip(CONTROL_COLUMNS[1:], raw["control"], strict=True)
    }
    return {
        "session": session,
        "episodes": episodes,
        "control": control,
        "files": sc.records(session, raw),
    }


# --- per-session files: the unit of resume -----------------------------------------------------


def _session_path(run_dir: Path, session: int) -> Path:
    return run_dir / SESSIONS_DIR / f"session_{session:04d}.npz"


def save_session(run_dir: Path, raw: dict, fingerprint: str | None = None) -> None:
    """Write a finished session's arrays, with the fingerprint of what produced it."""
    arrays = {k: v for k, v in raw.items() if k != "session"}
    if fingerprint is not None:
        arrays["fingerprint"] = np.array(fingerprint)

    def write(tmp: Path):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    io.atomic_write(_session_path(run_dir, raw["session"]), write)


def traj_shape(spec: RunSpec) -> tuple[int, int]:
    """Shape of a session's greedy record (the scenario's :meth:`traj_shape`)."""
    return spec.scenario.traj_shape(spec.steps)


def load_session(
    run_dir: Path, session: int, spec: RunSpec, fingerprint: str | None = None
) -> dict | None:
    """A finished session's raw arrays, or None when absent or damaged (redo it).

    A file carrying another fingerprint than ``fingerprint`` was made by another config or
    seed: refused. A file without one (written before fingerprints) is taken when its shape
    fits, the run folder's config having matched already.

    :raises RunDirError: the file belongs to another config or seed
    """
    path = _session_path(run_dir, session)
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            raw = {k: z[k] for k in z.files if k != "fingerprint"}
            found = str(z["fingerprint"]) if "fingerprint" in z.files else None
    except Exception as e:  # noqa: BLE001 - torn, empty or not an npz: BadZipFile, EOFError, ...
        _warn(f"{path} is damaged ({type(e).__name__}): session {session} is trained again")
        return None
    if found is not None and fingerprint is not None and found != fingerprint:
        raise RunDirError(_foreign_session(path, found, fingerprint))
    if not spec.scenario.fits(raw, spec):
        _warn(f"{path} does not fit this run's shape: session {session} is trained again")
        return None
    return {"session": session, **raw}


def _foreign_session(path: Path, found: str, expected: str) -> str:
    return (
        f"{path} was made by another config or seed than this run's (its fingerprint "
        f"{found[:12]} is not {expected[:12]}): move it away, or add fresh=true"
    )


def _warn(message: str) -> None:
    print(f"ctrl-bench: warning: {message}", file=sys.stderr, flush=True)


def _config_diff(old: dict, new: dict, prefix: str = "", defaults=None) -> list[str]:
    """The record-changing differences of two configs; a key the old one lacks equals its
    default there (:func:`ctrl_bench.rundir.key_defaults`)."""
    defaults = rundir.key_defaults(old) if defaults is None else defaults
    diffs = []
    for key in sorted(set(old) | set(new)):
        full = f"{prefix}{key}"
        if full in IGNORED_FOR_RESUME:
            continue
        if key not in old and full in defaults and new[key] == defaults[full]:
            continue
        a, b = old.get(key, "<missing>"), new.get(key, "<missing>")
        if isinstance(a, dict) and isinstance(b, dict):
            diffs += _config_diff(a, b, prefix=f"{full}.", defaults=defaults)
        elif a != b:
            diffs.append(f"{full}: {a} -> {b}")
    return diffs


def prepare_run_dir(run_dir: Path, config: dict, fresh: bool = False) -> None:
    """Refuse a directory that holds a run of another config; ``fresh`` clears it instead."""
    import yaml

    cfg_path = run_dir / "config.yaml"
    if fresh:
        rundir.clear(run_dir)
    elif cfg_path.exists():
        try:
            old = yaml.safe_load(cfg_path.read_text(encoding="utf-8")) or {}
        except (yaml.YAMLError, UnicodeDecodeError, OSError) as e:
            raise RunDirError(
                f"{cfg_path}: not a ctrl-bench run config ({type(e).__name__}): choose another "
                "out= or add fresh=true to start afresh there"
            ) from None
        if not isinstance(old, dict):
            old = {"<config.yaml>": old}
        diffs = _config_diff(old, config)
        if diffs:
            shown = "; ".join(diffs[:3]) + ("; ..." if len(diffs) > 3 else "")
            raise RunDirError(
                f"{run_dir} holds a run with another config ({shown}): choose another out= "
                "or add fresh=true to start afresh there"
            )


_PROGRESS_QUEUE = None  # in a session worker process: where its progress goes


class _QueueProgress:
    """Picklable progress callback: forwards (session, episodes) to the parent process through
    the queue the worker was started with (:func:`_init_worker`)."""

    def __call__(self, session, n):
        _PROGRESS_QUEUE.put((session, n))


def _init_worker(q, parent: int) -> None:
    """A session worker: Ctrl-C is the parent's to handle (it stops the workers itself), and
    the worker dies with its parent however the parent dies (SIGKILL included). The parent
    started it with SIGINT and SIGTERM blocked, so neither could land during start-up."""
    global _PROGRESS_QUEUE
    _PROGRESS_QUEUE = q
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def die_with_parent(parent: int) -> None:
    """Ask the kernel to kill this process when its parent ``parent`` dies (Linux)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the line above: do not outlive it
        os._exit(1)


def usable_cores() -> int:
    """The cores this process may run on (a SLURM or cgroup limit counts)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class Progress:
    """Sessions and episodes done: a bar on a terminal; without the bar (stderr is a log file,
    or ``quiet``: parallel jobs), one plain line every ``log_every`` seconds, so a short run
    logs nothing and a long background run says how far it got.
    """

    def __init__(
        self, sessions: int, episodes: int, label: str, quiet: bool = False, log_every=300.0
    ):
        from tqdm import tqdm

        self.sessions, self.label, self.total = sessions, label, sessions * episodes
        self.done = self.n = 0
        bar = not quiet and sys.stderr.isatty()
        self.bar = tqdm(
            total=self.total, unit="ep", desc=label, disable=not bar, dynamic_ncols=True
        )
        self.log_every = None if bar else log_every
        self.t0 = self._last = time.monotonic()
        self._postfix()

    def _postfix(self):
        self.bar.set_postfix_str(f"sessions {self.done}/{self.sessions}")

    def episodes(self, session, n):
        self.bar.update(n)
        self.n += n
        now = time.monotonic()
        if self.log_every is not None and now - self._last >= self.log_every:
            self._last = now
            elapsed = _dt.timedelta(seconds=round(now - self.t0))
            print(
                f"{self.label}: {self.n}/{self.total} episodes, sessions {self.done}/"
                f"{self.sessions} done, {elapsed} elapsed",
                file=sys.stderr,
                flush=True,
            )

    def session_done(self):
        self.done += 1
        self._postfix()

    def close(self):
        self.bar.close()


class _signals_held:
    """Hold Ctrl-C and SIGTERM back for a moment (they land right after): while a worker
    starts, so that it never sees one before it ignores it; while a session is saved."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self):
        self.old = signal.pthread_sigmask(signal.SIG_BLOCK, self.SIGNALS)

    def __exit__(self, *exc):
        signal.pthread_sigmask(signal.SIG_SETMASK, self.old)


def _iter_sessions(
    spec: RunSpec, todo: dict, progress: Progress, fingerprints=None, rescued=None, run_dir=None
):
    """Yield raw session results as they finish, in parallel processes when jobs > 1.

    Sessions are submitted as workers free up (at most ``jobs`` in flight), so the parent's
    queue of work does not grow with S. Every session that finished is yielded before a fault
    of another one is raised. If anything stops the loop (Ctrl-C, SIGTERM, a fault), the
    workers are killed before the exception goes on, and the sessions that had completed
    meanwhile are put in ``rescued`` for the caller to save.

    :param todo: session index -> its seed sequence
    :param fingerprints: session index -> its fingerprint (for its checkpoints)
    :param rescued: a list that receives, when the loop is stopped, the finished sessions it
        had not yielded yet
    :param run_dir: the run's folder, where the fast deep engine's workers save each session
        as it finishes (they hand their results back only when their whole stack is done)
    """
    fingerprints = fingerprints or {}
    if not todo:
        return
    jobs = min(spec.jobs or usable_cores(), len(todo))
    if lockstep(spec):  # the fast deep engine: the sessions in ``jobs`` stacks, one a process
        entries = [(run_dir, spec, i, seq, fingerprints.get(i)) for i, seq in todo.items()]
        tagged: list = []
        try:
            for _tag, raw in _iter_stacks(entries, jobs, progress, tagged):
                yield raw
        finally:
            if rescued is not None:
                rescued += [raw for _tag, raw in tagged]
        return
    if jobs <= 1:
        for i, s in todo.items():
            yield run_session(spec, i, s, progress.episodes, fingerprints.get(i))
        return
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    pool = ProcessPoolExecutor(
        jobs, mp_context=ctx, initializer=_init_worker, initargs=(q, os.getpid())
    )
    items = iter(todo.items())
    pending: set = set()
    unsaved: set = set()  # finished, not yet handed on
    try:
        while True:
            while len(pending) < jobs and (item := next(items, None)) is not None:
                with _signals_held():  # a worker may start here
                    fut = pool.submit(
                        run_session, spec, *item, _QueueProgress(), fingerprints.get(item[0])
                    )
                pending.add(fut)
            if not pending:
                break
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, progress)
            unsaved = {f for f in done if f.exception() is None}
            for f in list(unsaved):
                yield f.result()
                unsaved.discard(f)
            failed = [f for f in done if f.exception() is not None]
            if failed:
                raise failed[0].exception()
        _drain(q, progress)
    except BaseException:  # noqa: B036 - Ctrl-C, SIGTERM, GeneratorExit: stop the workers
        _kill(pool)
        if rescued is not None:
            left = unsaved | {f for f in pending if f.done() and not f.cancelled()}
            rescued += [f.result() for f in left if f.exception() is None]
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        q.close()
        q.join_thread()


def _kill(pool: ProcessPoolExecutor) -> None:
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.kill()
    for p in procs:
        p.join(timeout=5)


def _drain(q, progress: Progress):
    while True:
        try:
            session, n = q.get_nowait()
        except queue.Empty:
            return
        progress.episodes(session, n)


def run(
    spec: RunSpec,
    run_dir: str | Path,
    config: dict,
    command: list[str] | None = None,
    fresh: bool = False,
    quiet: bool = False,
) -> dict:
    """Run the sessions of ``spec`` into ``run_dir``; returns the run summary.

    Files: ``config.yaml`` (the resolved config), ``episodes.csv``, ``control.csv``,
    ``greedy.csv`` and ``run.json`` (provenance and per-session learning metrics), each written
    atomically, plus ``sessions/session_NNNN.npz`` as each session finishes. Rerunning over the
    same directory with the same config keeps the finished sessions and runs only the others,
    so an interrupted run ends with the records an uninterrupted one would have. The folder is
    held by this process for the whole run (:class:`ctrl_bench.rundir.RunLock`), and
    ``run.json`` records the invocation as it starts, so a killed run still says who trained
    its first sessions.

    :param fresh: discard what the directory holds and start again
    :param quiet: no progress bar (a line every five minutes instead)
    :raises RunDirError: the directory holds a run of another config (and not ``fresh``),
        another live process holds it, a file in it is not this run's, or it cannot be written
    :raises Interrupted: Ctrl-C or SIGTERM; finished sessions are saved
    """
    run_dir = Path(run_dir)
    command = command if command is not None else sys.argv
    with rundir.RunLock(run_dir, command), _sigterm_as_interrupt():
        try:
            return _run_locked(spec, run_dir, config, command, fresh, quiet)
        except io.WriteError as e:
            _set_status(run_dir, "failed")
            raise RunDirError(f"{e}; {_saved_line(run_dir)}") from None
        except KeyboardInterrupt:
            _set_status(run_dir, "interrupted")
            raise Interrupted(
                f"interrupted: {_saved_line(run_dir)}; rerun the same command to resume"
            ) from None
        except Exception:
            _set_status(run_dir, "failed")
            raise


def _saved_line(run_dir: Path) -> str:
    folder = run_dir / SESSIONS_DIR
    n = len(list(folder.glob("session_*.npz"))) if folder.is_dir() else 0
    ckpt = len(list(folder.glob("session_*.ckpt"))) if folder.is_dir() else 0
    text = f"{n} session{'s' if n != 1 else ''} saved in {run_dir}"
    return text + (f" ({ckpt} more part-way, checkpointed)" if ckpt else "")


class _sigterm_as_interrupt:
    """SIGTERM (what ``timeout``, SLURM and systemd send) stops the run as Ctrl-C does."""

    def __enter__(self):
        self.old = None
        if threading.current_thread() is threading.main_thread():
            self.old = signal.signal(signal.SIGTERM, _raise_interrupt)
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@dataclass
class _Job:
    """One run folder between :func:`_begin` and :func:`_finish`."""

    spec: RunSpec
    run_dir: Path
    config: dict
    command: list
    wanted: list
    prints: dict
    raws: dict
    todo: dict
    started: _dt.datetime
    t0: float
    commit: str | None
    history: list


def _keep(job: _Job, raw: dict, progress: Progress) -> None:
    """Save a finished session in its run folder (and drop its checkpoint)."""
    with _signals_held():  # a stop lands after the save, not half-way through it
        save_session(job.run_dir, raw, job.prints[raw["session"]])
        _session_path(job.run_dir, raw["session"]).with_suffix(".ckpt").unlink(missing_ok=True)
    job.raws[raw["session"]] = raw
    progress.session_done()


def run_many(jobs: list[dict], workers: int | None = None, quiet: bool = False) -> list[dict]:
    """Several runs at once, their fast-engine deep sessions stacked together (the rows of a
    table, under ``hydra/launcher=lockstep``); returns each run's summary.

    ``jobs``: dicts of :func:`run`'s arguments (spec, run_dir, config, command, fresh). Every
    folder is locked and checked before any training; the sessions left in all of them are
    grouped by :func:`ctrl_bench.agents.lockstep.stack_key`, each group dealt round-robin into
    ``workers`` stacks (one process each), and a run whose sessions are all done gets the
    files :func:`run` writes. When a session's numbers turn NaN, the others go on; the runs
    they complete are written, the faulted one is marked failed and the fault, naming its run
    folder, is raised. Jobs the fast deep engine does not train run one after another
    afterwards, each as :func:`run` runs it.
    """
    import contextlib

    from ctrl_bench.agents.lockstep import stack_key

    workers = min(workers or usable_cores(), usable_cores())
    stacked = [j for j in jobs if lockstep(j["spec"])]
    alone = [j for j in jobs if not lockstep(j["spec"])]
    summaries: dict = {}
    with contextlib.ExitStack() as held:
        for j in stacked:
            held.enter_context(rundir.RunLock(Path(j["run_dir"]), j["command"]))
        held.enter_context(_sigterm_as_interrupt())
        begun: dict = {}  # run folder (the sessions' tag) -> its _Job
        finished: set = set()  # run folders whose files are written

        def mark(status: str) -> None:
            for tag, job in begun.items():
                if tag not in finished:
                    _set_status(job.run_dir, status)

        try:
            for j in stacked:
                job = _begin(j["spec"], Path(j["run_dir"]), j["config"], j["command"], j["fresh"])
                if job.spec.checkpoint_every:
                    job.spec = replace(job.spec, checkpoint_dir=str(job.run_dir / SESSIONS_DIR))
                begun[str(job.run_dir)] = job
            total = sum(len(job.todo) for job in begun.values())
            episodes = max((job.spec.episodes for job in begun.values()), default=0)
            progress = Progress(total, episodes, label="lockstep", quiet=quiet)
            groups: dict = {}
            for tag, job in begun.items():
                for i, seq in job.todo.items():
                    entry = (tag, job.spec, i, seq, job.prints[i])
                    groups.setdefault(stack_key(job.spec), []).append(entry)
            fault = None
            rescued: list = []
            try:
                for entries in groups.values():
                    try:
                        for tag, raw in _iter_stacks(entries, workers, progress, rescued):
                            _keep(begun[tag], raw, progress)
                    except NumericalFault as e:  # the other sessions of its stacks are kept
                        fault = fault or e
            except BaseException:
                for tag, raw in rescued:
                    _keep(begun[tag], raw, progress)
                raise
            finally:
                progress.close()
            for j in stacked:
                tag = str(Path(j["run_dir"]))
                job = begun[tag]
                if len(job.raws) == len(job.wanted):
                    summaries[id(j)] = _finish(job)
                    finished.add(tag)
                else:
                    _set_status(job.run_dir, "failed")
            if fault is not None:
                where = getattr(fault, "tag", None)
                raise NumericalFault(f"{where}: {fault}" if where else str(fault))
        except io.WriteError as e:
            mark("failed")
            raise RunDirError(str(e)) from None
        except KeyboardInterrupt:
            mark("interrupted")
            raise Interrupted(
                "interrupted: finished sessions are saved; rerun the same command to resume"
            ) from None
        except NumericalFault:
            raise  # the runs it left unfinished are marked failed above
        except Exception:
            mark("failed")
            raise
    for j in alone:
        summaries[id(j)] = run(j["spec"], j["run_dir"], j["config"], j["command"], j["fresh"],
                               quiet)  # fmt: skip
    return [summaries[id(j)] for j in jobs]


def _iter_stacks(entries: list, workers: int, progress: Progress, rescued: list | None = None):
    """(tag, raw) of the fast deep engine's ``entries`` (tag, spec, index, seed, fingerprint;
    the tag is the session's run folder), in ``workers`` stacks: in this process when one,
    else one worker process each. A worker saves each session in its run folder as it
    finishes and hands its results back when its stack is done; a NaN fault of one session is
    raised once the sessions of every stack that finished are yielded. If the loop is
    stopped, the results that had come back meanwhile go to ``rescued``.
    """
    from ctrl_bench.agents.lockstep import run_stack

    n = min(workers, len(entries))
    if n == 0:
        return
    if n <= 1:
        yield from run_stack(entries, progress.episodes, STORE)
        return
    stacks = [entries[g::n] for g in range(n)]
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    pool = ProcessPoolExecutor(
        n, mp_context=ctx, initializer=_init_worker, initargs=(q, os.getpid())
    )
    pending: set = set()
    back: list = []  # results handed back, not yet yielded
    fault = None
    try:
        with _signals_held():
            for s in stacks:
                pending.add(pool.submit(_run_stack_list, s, _QueueProgress()))
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, progress)
            failed = [f for f in done if f.exception() is not None]
            for f in done:
                if f.exception() is None:
                    results, f_fault = f.result()
                    back += results
                    fault = fault or f_fault
            while back:
                yield back.pop(0)
            if failed:
                raise failed[0].exception()
        _drain(q, progress)
    except BaseException:  # noqa: B036 - Ctrl-C, SIGTERM, GeneratorExit: stop the workers
        _kill(pool)
        if rescued is not None:
            rescued += back
            for f in pending:
                if f.done() and not f.cancelled() and f.exception() is None:
                    rescued += f.result()[0]
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        q.close()
        q.join_thread()
    if fault is not None:
        tag, message = fault
        err = NumericalFault(message)
        err.tag = tag
        raise err


def _run_stack_list(entries: list, progress) -> tuple[list, tuple | None]:
    """A worker's stack: its (tag, raw) results, each session saved in its run folder as it
    finishes, and the (tag, message) of a NaN fault (exceptions lose their attributes on the
    way back)."""
    from ctrl_bench.agents.lockstep import run_stack

    prints = {(e[0], e[2]): e[4] for e in entries}
    out = []
    try:
        for tag, raw in run_stack(entries, progress, STORE):
            if tag is not None:
                save_session(Path(tag), raw, prints[(tag, raw["session"])])
            out.append((tag, raw))
    except NumericalFault as e:
        return out, (getattr(e, "tag", None), str(e))
    return out, None


def _run_locked(spec, run_dir, config, command, fresh, quiet) -> dict:
    job = _begin(spec, run_dir, config, command, fresh)
    progress = Progress(len(job.todo), job.spec.episodes, label=run_dir.name, quiet=quiet)
    rescued: list = []
    try:
        for raw in _iter_sessions(
            job.spec, job.todo, progress, job.prints, rescued, run_dir=str(job.run_dir)
        ):
            _keep(job, raw, progress)
    except BaseException:
        for raw in rescued:  # finished in a worker as the run was stopped: saved all the same
            _keep(job, raw, progress)
        raise
    finally:
        progress.close()
    return _finish(job)


def _begin(spec, run_dir, config, command, fresh) -> _Job:
    """A locked run folder made ready: its config checked, its finished sessions loaded, its
    ``run.json`` saying who runs it now; the sessions left to train in ``todo``."""
    import yaml

    prepare_run_dir(run_dir, config, fresh)
    rundir.check_sessions_dir(run_dir)
    _check_trainer(run_dir, spec)
    cores = usable_cores()
    if spec.jobs is not None and spec.jobs > cores:
        _warn(
            f"jobs={spec.jobs} is more than the {cores} cores this process may use: using {cores}"
        )
        spec = replace(spec, jobs=cores)
    seeds = session_seeds(spec.seed, spec.sessions)
    wanted = [spec.session] if spec.session is not None else list(range(spec.sessions))
    prints = {i: rundir.fingerprint(config, i, seeds[i]) for i in wanted}
    # every refusal (a foreign session file) comes before this invocation writes anything
    raws = {i: r for i in wanted if (r := load_session(run_dir, i, spec, prints[i])) is not None}
    todo = {i: seeds[i] for i in wanted if i not in raws}

    io.write_text(run_dir / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    started = _dt.datetime.now(_dt.timezone.utc)
    t0 = time.perf_counter()
    commit = git_commit()  # the code as it was when this run started
    history = _earlier_runs(run_dir / "run.json")  # before this invocation's own record
    invocation = {
        "status": "running",
        "command": command,
        "trainer": trainer(spec),
        "git_commit": commit,
        "started": started.isoformat(timespec="seconds"),
        "pid": os.getpid(),
    }
    io.write_json(run_dir / "run.json", {**invocation, "history": history})

    if spec.checkpoint_every:
        spec = replace(spec, checkpoint_dir=str(run_dir / SESSIONS_DIR))
    return _Job(spec, run_dir, config, command, wanted, prints, raws, todo, started, t0, commit,
                history)  # fmt: skip


def _finish(job: _Job) -> dict:
    """The run folder's records and ``run.json``, from every session of the run."""
    spec, run_dir, raws, wanted, todo = job.spec, job.run_dir, job.raws, job.wanted, job.todo
    command, commit, started, t0, history = (
        job.command,
        job.commit,
        job.started,
        job.t0,
        job.history,
    )
    ordered = [session_records(spec, raws[i]) for i in wanted]

    per_session = []
    if spec.scenario.episodic:
        episodes = pd.concat([r["episodes"] for r in ordered], ignore_index=True)
        control = pd.DataFrame([{"session": r["session"], **r["control"]} for r in ordered])
        per_session = [
            {
                "session": r["session"],
                **metrics.learning_metrics(r["episodes"]["return"], r["episodes"]["goal"]),
            }
            for r in ordered
        ]
    summary = {
        "status": "finished",
        "command": command,
        "git_commit": commit,
        "versions": package_versions(),
        "machine": machine(),
        "started": started.isoformat(timespec="seconds"),
        "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "wall_seconds": round(time.perf_counter() - t0, 3),
        "cpu_count": os.cpu_count(),
        "engine": spec.engine,
        "trainer": trainer(spec),
        "sessions_resumed": sorted(set(wanted) - set(todo)),
        "spec": asdict(spec),
        "sessions": per_session,
    }
    if spec.design is not None:
        summary["design"] = spec.design.as_dict()
    resumes = _read_resumes(run_dir / SESSIONS_DIR)
    if resumes:  # sessions continued from a checkpoint, when and by which code
        summary["checkpoint_resumes"] = resumes
    if history:  # a resumed run keeps who trained its sessions before, and when
        summary["history"] = history
    if spec.scenario.episodic:
        extra = [c for c in episodes.columns if c not in EPISODE_COLUMNS]
        io.write_csv(run_dir / "episodes.csv", episodes[EPISODE_COLUMNS + extra])
        io.write_csv(run_dir / "control.csv", control[CONTROL_COLUMNS])
    for name in ordered[0]["files"]:  # the scenario's: greedy.csv, tracks.csv, ...
        frames = [r["files"][name] for r in ordered]
        io.write_csv(run_dir / name, pd.concat(frames, ignore_index=True))
    summary["files"] = [*(("episodes.csv", "control.csv") if spec.scenario.episodic else ()),
                        *ordered[0]["files"]]  # fmt: skip
    io.write_json(run_dir / "run.json", summary)
    return summary


SB3_TRAINER = "ctrl_bench.agents.ctdqn.CTDQN (stable-baselines3 DQN)"


def _check_trainer(run_dir: Path, spec: RunSpec) -> None:
    """Refuse to go on with a deep run's saved sessions on another engine than trained them.

    A run.json without ``trainer`` predates the fast deep engine: its deep sessions were
    trained by stable-baselines3, whatever its ``engine`` says (``fast`` then meant that)."""
    import json

    if not isinstance(spec.agent, DeepAgent):
        return
    sessions = run_dir / SESSIONS_DIR
    if not sessions.is_dir() or not any(
        p.suffix in (".npz", ".ckpt") or p.name.endswith(".ckpt.xz") for p in sessions.iterdir()
    ):
        return
    try:
        rec = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        return
    found = rec.get("trainer") or next(
        (h.get("trainer") for h in rec.get("history", []) if h.get("trainer")), SB3_TRAINER
    )
    now = trainer(spec)
    if found != now:
        other = "gym" if found == SB3_TRAINER else "fast"
        raise RunDirError(
            f"{run_dir}: its saved sessions were trained by {found}, this run trains with "
            f"{now}: rerun it with engine={other} (setting engine: {other} in its config.yaml "
            "if it says otherwise), or choose another out= or fresh=true"
        )


def trainer(spec: RunSpec) -> str:
    """What trained the sessions, for run.json: the engine's module or class."""
    if lockstep(spec):
        return "ctrl_bench.agents.lockstep (fast deep engine, sessions in lockstep)"
    if isinstance(spec.agent, DeepAgent):
        name = spec.agent.name
        return SB3_TRAINER if name in FAST_ALGOS else OTHER_TRAINERS[name]
    return f"{spec.engine} engine"


OTHER_TRAINERS = {  # what trains the deep agents that only the reference engine has
    **dict.fromkeys(("qrdqn", "ctqrdqn"), "ctrl_bench.agents.tutored.CTQRDQN (sb3-contrib QRDQN)"),
    **dict.fromkeys(("sac", "ctsac"), "ctrl_bench.agents.tutored.CTSAC (stable-baselines3 SAC)"),
    **dict.fromkeys(("td3", "cttd3"), "ctrl_bench.agents.tutored.CTTD3 (stable-baselines3 TD3)"),
}


HISTORY_KEYS = (
    "status",
    "stopped",
    "command",
    "trainer",
    "git_commit",
    "started",
    "finished",
    "wall_seconds",
    "sessions_resumed",
)


def _earlier_runs(path: Path) -> list[dict]:
    """The provenance of the earlier invocations over this run directory (its run.json).

    Call it holding the folder's lock: an invocation recorded as still running is then one
    that was killed (its status becomes ``killed``).
    """
    import json

    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(old, dict):
        return []
    last = {k: old.get(k) for k in HISTORY_KEYS if k in old or k != "status"}
    if last.get("status") == "running":
        last["status"] = "killed"
    return [*old.get("history", []), last]


def _set_status(run_dir: Path, status: str) -> None:
    """Mark this invocation's record in run.json (best effort: the run is stopping)."""
    import json

    path = run_dir / "run.json"
    try:
        rec = json.loads(path.read_text())
        if rec.get("status") == "running" and rec.get("pid") == os.getpid():
            rec["status"] = status
            rec["stopped"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
            io.write_json(path, rec)
    except (OSError, ValueError, AttributeError, io.WriteError):
        pass


def git_commit() -> str | None:
    """The commit of the checkout this package runs from, '-dirty' for local changes to it.

    Changes under results/ (regenerated data) do not count as local changes of the code.
    """
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return sha + ("-dirty" if dirty else "")


def package_versions() -> dict:
    from importlib import metadata

    names = [
        "ctrl-bench",
        "numpy",
        "numba",
        "gymnasium",
        "scipy",
        "pandas",
        "hydra-core",
        "torch",
        "stable-baselines3",
        "sb3-contrib",
    ]
    out = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = None
    return out


def machine() -> dict:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"platform": platform.platform(), "cpu": cpu, "cpu_count": os.cpu_count()}
