"""S sessions x E episodes: seeding, parallel sessions, per-episode records, results files."""

from __future__ import annotations

import datetime as _dt
import multiprocessing as mp
import os
import platform
import queue
import subprocess
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench import io, metrics
from ctrl_bench.agents import tabular as tab
from ctrl_bench.design import Design
from ctrl_bench.scenarios.pendulum import Pendulum

ENGINES = ("fast", "gym")
EPISODE_COLUMNS = [
    "session",
    "episode",
    "return",
    "length",
    "goal",
    "tutor_share",
    "random_share",
    "explore_share",
]
CONTROL_COLUMNS = ["session", "k_s", "e_s", "J_greedy"]
GREEDY_COLUMNS = ["session", "k", "theta", "theta_dot", "error"]


@dataclass(frozen=True)
class TabularAgent:
    """Parameters of the tabular Q-learning core and its switching rule.

    :param name: ql, ctql, pctql, tutor or random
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
class RunSpec:
    """One run: a scenario, an agent, a tutor gain and the runner's settings."""

    scenario: Pendulum
    agent: TabularAgent
    K: tuple[float, ...]
    sessions: int
    episodes: int
    steps: int
    seed: int
    engine: str = "fast"
    jobs: int | None = None
    design: Design | None = None  # mpQL's reward design (Chapter 4)


def session_seeds(seed: int, sessions: int) -> list[np.random.SeedSequence]:
    """One independent seed sequence per session, spawned from the run's root seed."""
    return np.random.SeedSequence(seed).spawn(sessions)


def run_session(spec: RunSpec, session: int, seed: np.random.SeedSequence, progress=None) -> dict:
    """Train one session and evaluate its greedy policy; returns plain records.

    :param progress: called with the number of episodes just finished
    """
    from ctrl_bench.scenarios import pendulum as pend

    agent_seed, env_seed = seed.spawn(2)
    rng = np.random.default_rng(agent_seed)
    sc = spec.scenario
    p = sc.params(sc.make_tutor(spec.K), spec.design, spec.agent.d_bar)
    Q = np.zeros((sc.n_states, p.actions.size))  # Q0 = 0, as CTQL requires (5.1)
    agent = spec.agent.params()
    out = np.zeros((spec.episodes, pend.OUT_COLUMNS))

    if spec.engine == "fast":
        episodes_fn, chunk = pend.run_episodes_fast, 200
    else:
        env = sc.make_env(spec.steps)
        env.reset(seed=int(env_seed.generate_state(1)[0]))

        def episodes_fn(*args):
            pend.run_episodes_gym(env, *args)

        chunk = 5

    no_traj = np.zeros((0, 2))
    for start in range(0, spec.episodes, chunk):
        n = min(chunk, spec.episodes - start)
        episodes_fn(Q, n, spec.steps, agent, p, rng, out[start : start + n], no_traj)
        if progress is not None:
            progress(session, n)

    # Control metrics (Def. 3.2.2) on one rollout of the final policy, no learning: greedy
    # (3.6) for the learners, the tutor or random actions for the two baselines.
    traj = np.zeros((spec.steps + 1, 2))
    ev = np.zeros((1, pend.OUT_COLUMNS))
    episodes_fn(Q, 1, spec.steps, agent.evaluation(), p, rng, ev, traj)
    errors = np.hypot(traj[:, 0], traj[:, 1])  # ||x_k - x*||, x* = 0
    control = metrics.control_metrics(errors, sc.goal_radius, ev[0, 0])

    counts = out[:, 3:] / out[:, 1:2]
    episodes = pd.DataFrame(
        {
            "session": session,
            "episode": np.arange(1, spec.episodes + 1),
            "return": out[:, 0],
            "length": out[:, 1].astype(np.int64),
            "goal": out[:, 2].astype(np.int64),
            "tutor_share": counts[:, tab.SRC_TUTOR],
            "random_share": counts[:, tab.SRC_RANDOM] + counts[:, tab.SRC_TUTOR_RANDOM],
            "explore_share": counts[:, tab.SRC_RANDOM] + counts[:, tab.SRC_GREEDY],
        }
    )
    greedy = pd.DataFrame(
        {
            "session": session,
            "k": np.arange(spec.steps + 1),
            "theta": traj[:, 0],
            "theta_dot": traj[:, 1],
            "error": errors,
        }
    )
    return {"session": session, "episodes": episodes, "control": control, "greedy": greedy}


class _QueueProgress:
    """Picklable progress callback that forwards (session, episodes) to the parent process."""

    def __init__(self, q):
        self.q = q

    def __call__(self, session, n):
        self.q.put((session, n))


class Progress:
    """Sessions and episodes done: a bar on a terminal, silent when stderr is not a TTY."""

    def __init__(self, spec: RunSpec, label: str):
        from tqdm import tqdm

        self.sessions = spec.sessions
        self.done = 0
        self.bar = tqdm(
            total=spec.sessions * spec.episodes,
            unit="ep",
            desc=label,
            disable=not sys.stderr.isatty(),
            dynamic_ncols=True,
        )
        self._postfix()

    def _postfix(self):
        self.bar.set_postfix_str(f"sessions {self.done}/{self.sessions}")

    def episodes(self, session, n):
        self.bar.update(n)

    def session_done(self):
        self.done += 1
        self._postfix()

    def close(self):
        self.bar.close()


def _iter_sessions(spec: RunSpec, seeds, progress: Progress):
    """Yield session results as they finish, in parallel processes when jobs > 1."""
    jobs = min(spec.jobs or os.cpu_count() or 1, spec.sessions)
    if jobs == 1:
        for i, s in enumerate(seeds):
            yield run_session(spec, i, s, progress.episodes)
        return
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        q = manager.Queue()
        pending = {
            pool.submit(run_session, spec, i, s, _QueueProgress(q)) for i, s in enumerate(seeds)
        }
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, progress)
            for f in done:
                yield f.result()
        _drain(q, progress)


def _drain(q, progress: Progress):
    while True:
        try:
            session, n = q.get_nowait()
        except queue.Empty:
            return
        progress.episodes(session, n)


def run(spec: RunSpec, run_dir: str | Path, config: dict, command: list[str] | None = None) -> dict:
    """Run every session of ``spec`` and write the run directory; returns the run summary.

    Files: ``config.yaml`` (the resolved config), ``episodes.csv``, ``control.csv`` and
    ``run.json`` (provenance and per-session learning metrics), each written atomically.
    """
    import yaml

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    io.write_text(run_dir / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    started = _dt.datetime.now(_dt.timezone.utc)
    t0 = time.perf_counter()

    progress = Progress(spec, label=run_dir.name)
    results = {}
    try:
        for res in _iter_sessions(spec, session_seeds(spec.seed, spec.sessions), progress):
            results[res["session"]] = res
            progress.session_done()
    finally:
        progress.close()
    ordered = [results[i] for i in range(spec.sessions)]

    episodes = pd.concat([r["episodes"] for r in ordered], ignore_index=True)
    control = pd.DataFrame([{"session": r["session"], **r["control"]} for r in ordered])
    control = control[CONTROL_COLUMNS]
    per_session = []
    for r in ordered:
        ep = r["episodes"]
        per_session.append(
            {"session": r["session"], **metrics.learning_metrics(ep["return"], ep["goal"])}
        )
    wall = time.perf_counter() - t0
    summary = {
        "command": command if command is not None else sys.argv,
        "git_commit": git_commit(),
        "versions": package_versions(),
        "machine": machine(),
        "started": started.isoformat(timespec="seconds"),
        "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "wall_seconds": round(wall, 3),
        "cpu_count": os.cpu_count(),
        "engine": spec.engine,
        "spec": asdict(spec),
        "sessions": per_session,
    }
    if spec.design is not None:
        summary["design"] = spec.design.as_dict()
    greedy = pd.concat([r["greedy"] for r in ordered], ignore_index=True)
    io.write_csv(run_dir / "episodes.csv", episodes[EPISODE_COLUMNS])
    io.write_csv(run_dir / "control.csv", control)
    io.write_csv(run_dir / "greedy.csv", greedy[GREEDY_COLUMNS])
    io.write_json(run_dir / "run.json", summary)
    return summary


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

    names = ["ctrl-bench", "numpy", "numba", "gymnasium", "scipy", "pandas", "hydra-core"]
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
