"""The Scenario interface: a user's own env and tutor from config alone, the tutor and random
policies on every scenario, envs that pass gymnasium's checker as the agents see them, and a core
that names no scenario."""

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import imports_of
from gymnasium.utils.env_checker import check_env

import ctrl_bench
from ctrl_bench import cli, config

PACKAGE = Path(ctrl_bench.__file__).resolve().parent

# A user's module, as the README's "Your own env and tutor" shows it: it registers two envs on
# import (gymnasium's "module:Env-v0" form imports it) and defines a tutor factory.
USER_MODULE = textwrap.dedent(
    '''
    import gymnasium as gym
    import numpy as np
    from gymnasium.envs.registration import register


    class Track(gym.Env):
        """A cart on a line: push left (0) or right (1); the reward is -|x|."""

        def __init__(self, start=2.0):
            self.start = float(start)
            self.observation_space = gym.spaces.Box(-10.0, 10.0, (2,), np.float32)
            self.action_space = gym.spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.x = self.start + self.np_random.uniform(-0.5, 0.5)
            self.v = 0.0
            return self._obs(), {}

        def _obs(self):
            return np.array([self.x, self.v], dtype=np.float32)

        def step(self, action):
            self.v = 0.9 * self.v + (0.1 if action == 1 else -0.1)
            self.x = float(np.clip(self.x + self.v, -9.0, 9.0))
            return self._obs(), -abs(self.x), False, False, {}


    class Chain(gym.Env):
        """States 0..n-1, start in the middle; 0 moves left, 1 right; +1 and the end at n-1."""

        def __init__(self, n=7):
            self.n = int(n)
            self.observation_space = gym.spaces.Discrete(self.n)
            self.action_space = gym.spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.s = self.n // 2
            return self.s, {}

        def step(self, action):
            self.s = max(0, min(self.n - 1, self.s + (1 if action == 1 else -1)))
            done = self.s == self.n - 1
            return self.s, float(done), done, False, {}


    register(id="Track-v0", entry_point=Track, max_episode_steps=40)
    register(id="Chain-v0", entry_point=Chain, max_episode_steps=30)


    class Damper:
        def __init__(self, gain):
            self.gain = gain

        def __call__(self, obs):
            if np.ndim(obs) == 0:  # the chain: always right
                return 1
            return int(-(obs[0] + self.gain * obs[1]) > 0)


    def make_tutor(gain=2.0):
        return Damper(float(gain))
    '''
)


@pytest.fixture
def user_module(tmp_path):
    folder = tmp_path / "user"
    folder.mkdir()
    (folder / "toyenvs.py").write_text(USER_MODULE)
    return folder


def _run_console(args, module_dir, cwd):
    env = {**os.environ, "PYTHONPATH": str(module_dir)}
    return subprocess.run(
        [sys.executable, "-m", "ctrl_bench.cli", "run", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def _tutor_share_within_binomial(episodes: pd.DataFrame, omega: float) -> tuple[int, int]:
    steps = int(episodes["length"].sum())
    tutor = int(round((episodes["tutor_share"] * episodes["length"]).sum()))
    sd = math.sqrt(steps * omega * (1 - omega))
    assert abs(tutor - omega * steps) <= 4 * sd, (tutor, steps)  # 4 sigma: p < 1e-4 to fail
    return tutor, steps


def test_ctdqn_on_a_users_env_and_tutor_from_the_command_line(user_module, tmp_path):
    out = tmp_path / "run"
    proc = _run_console(
        [
            "env=gym",
            "env.id=toyenvs:Track-v0",
            "tutor._target_=toyenvs.make_tutor",
            "+tutor.gain=3",
            "+env.kwargs.start=3",
            "algo=ctdqn",
            "omega=0.2",
            "sessions=1",
            "episodes=12",
            "algo.buffer_size=500",
            "algo.batch_size=8",
            "env.error=[0]",
            "env.settle_radius=0.5",
            "jobs=1",
            f"out={out}",
        ],  # fmt: skip
        user_module,
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    for f in ("config.yaml", "episodes.csv", "control.csv", "greedy.csv", "run.json"):
        assert (out / f).exists(), f
    ep = pd.read_csv(out / "episodes.csv")
    assert len(ep) == 12 and (ep["length"] == 40).all()
    tutor, steps = _tutor_share_within_binomial(ep, 0.2)
    assert tutor > 0 and steps == 480
    greedy = pd.read_csv(out / "greedy.csv")
    assert len(greedy) == 41 and np.allclose(greedy["error"], greedy["x1"].abs())
    summary = json.loads((out / "run.json").read_text())
    assert summary["spec"]["tutor"]["target"] == "toyenvs.make_tutor"
    assert summary["spec"]["tutor"]["kwargs"] == {"gain": 3}


def test_tabular_agents_on_a_users_discrete_env(user_module, tmp_path):
    base = ["env=gym", "env.id=toyenvs:Chain-v0", "tutor._target_=toyenvs.make_tutor",
            "sessions=1", "episodes=40", "env.goal_return=1", "jobs=1"]  # fmt: skip
    proc = _run_console(
        [*base, "algo=pctql", "omega=0.2", f"out={tmp_path}/p"], user_module, tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    _tutor_share_within_binomial(pd.read_csv(tmp_path / "p" / "episodes.csv"), 0.2)
    proc = _run_console([*base, "algo=ctql", f"out={tmp_path}/c"], user_module, tmp_path)
    assert proc.returncode == 0, proc.stderr
    ep = pd.read_csv(tmp_path / "c" / "episodes.csv")
    assert ep["tutor_share"].iloc[0] > 0.9  # Q0 = 0: the tutor acts until a reward is seen
    assert ep["goal"].all()  # the tutor walks right: every episode reaches the end


def test_a_tutored_algorithm_without_a_tutor_is_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "env=gym", "algo=ctdqn", f"out={tmp_path}/x"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs a tutor" in err
    with pytest.raises(SystemExit):
        cli.main(["run", "algo=ctql", "tutor=none", f"out={tmp_path}/y"])
    assert "algo=ctql needs a tutor" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args,key",
    [
        (["env=gym", "env.id=NoSuchEnv-v9"], "env.id"),
        (["env=gym", "env.id=Pendulum-v1"], "env.id"),  # a Box action space
        (["env=gym", "algo=ql"], "algo"),  # a Box observation without env.grid
        (["env=gym", "algo=ql", "env.grid=[[0,1,2]]"], "env.grid"),
        (["env=gym", "env.error=[7]"], "env.error"),
        (["env=gym", "algo=tutor", "tutor._target_=no.such.factory"], "tutor._target_"),
        (["env=gym", "algo=tutor", "tutor=cartpole_lqr", "tutor.Q=[1,2]"], "tutor._target_"),
        (["env._target_=builtins.dict"], "env._target_"),
    ],
)
def test_bad_scenario_and_tutor_input_names_the_key(args, key, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", f"out={tmp_path}/run", *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{key}=" in err, err


TINY = ["sessions=1", "episodes=2", "jobs=1"]


@pytest.mark.parametrize("algo", ["tutor", "random"])
def test_tutor_and_random_run_on_the_lander(algo, tmp_path):
    out = tmp_path / algo
    assert cli.main(["run", "env=lunar", f"algo={algo}", "steps=60", *TINY, f"out={out}"]) == 0
    ep = pd.read_csv(out / "episodes.csv")
    share = "tutor_share" if algo == "tutor" else "random_share"
    assert len(ep) == 2 and (ep[share] == 1.0).all()
    assert len(pd.read_csv(out / "control.csv")) == 1
    assert len(pd.read_csv(out / "greedy.csv")) == 61


@pytest.mark.parametrize("algo", ["tutor", "random"])
def test_tutor_and_random_run_on_car_racing(algo, tmp_path):
    out = tmp_path / algo
    args = ["env=carracing", f"algo={algo}", "steps=15", "env.eval_tracks=2", "env.eval_steps=10"]
    assert cli.main(["run", *args, *TINY, f"out={out}"]) == 0
    ep = pd.read_csv(out / "episodes.csv")
    share = "tutor_share" if algo == "tutor" else "random_share"
    assert (ep[share] == 1.0).all()
    tracks = pd.read_csv(out / "tracks.csv")
    assert list(tracks["seed"]) == [1_000_000, 1_000_001] and (tracks["length"] == 10).all()


def test_the_tutor_alone_on_cartpole_balances_it(tmp_path):
    out = tmp_path / "lqr"
    args = ["env=gym", "tutor=cartpole_lqr", "algo=tutor", "env.goal_return=475"]
    assert cli.main(["run", *args, *TINY, f"out={out}"]) == 0
    ep = pd.read_csv(out / "episodes.csv")
    assert (ep["return"] == 500).all() and ep["goal"].all()


def _specs():
    from ctrl_bench import compose

    def spec(*overrides):
        cfg = compose(overrides, validate=False)
        return config.build_spec(cfg)

    return spec


def _agents_envs():
    spec = _specs()
    yield "pendulum deep", spec("algo=dqn").scenario.make_deep_env(50)
    yield "lunar", spec("env=lunar", "algo=dqn").scenario.make_deep_env(50)
    yield "carracing", spec("env=carracing", "algo=dqn").scenario.make_deep_env(20)
    yield "herding", spec("env=herding", "algo=ctql").scenario.make_env(50)
    yield "pendulum gym engine", spec("engine=gym").scenario.make_env(50)
    cart = spec("env=gym", "algo=dqn", "env.goal_return=475").scenario
    yield "gym deep", cart.make_deep_env(50)
    yield "gym tabular", cart.make_env(50)


# the checker advises testing env.unwrapped, a symmetric Box (Pendulum-v1's torque), finite
# bounds: these envs are tested wrapped on purpose, and those spaces are gymnasium's own
CHECKER_ADVICE = "ignore:.*(different from the unwrapped|symmetric and normalized|probably too)"


@pytest.mark.filterwarnings(CHECKER_ADVICE)
@pytest.mark.parametrize(
    "name,env", list(_agents_envs()), ids=lambda v: v if isinstance(v, str) else ""
)
def test_every_env_passes_gymnasiums_checker_as_the_agents_see_it(name, env):
    # the close check re-makes the env from its registry spec, which cannot rebuild a wrapper
    # that makes its own inner env; every other check runs on the env exactly as trained on
    check_env(env, skip_render_check=True, skip_close_check=True)
    env.close()


CORE = ["config", "cli", "run.orchestrate", "run.store", "run.engines.sb3", "run.pool"]


@pytest.mark.parametrize("module", CORE)
def test_the_core_imports_no_scenario(module):
    path = PACKAGE / f"{module.replace('.', '/')}.py"
    imported = imports_of(path)
    assert not [m for m in imported if m.startswith("ctrl_bench.scenarios")], imported
    src = path.read_text()
    for name in ("pendulum", "lunar", "herding", "carracing"):
        assert f'"{name}"' not in src, f"{module}.py compares an env name: {name}"
    code = f"import sys, ctrl_bench.{module}; print([m for m in sys.modules if 'scenarios' in m])"
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert loaded.stdout.strip() == "[]"


def _module_graph() -> dict[str, set[str]]:
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        modules[name] = path
    graph = {}
    for name, path in modules.items():
        deps = set()
        for imp in imports_of(path):
            while imp and imp not in modules:
                imp = imp.rpartition(".")[0]
            if imp and imp != name:
                deps.add(imp)
        graph[name] = deps
    return graph


def test_no_import_circle_among_the_packages_modules():
    graph = _module_graph()
    parents = {n: {p for p in graph if n.startswith(p + ".")} for n in graph}  # a package's
    for n in graph:  # __init__ runs first: importing a.b imports a; that edge is not a circle
        graph[n] -= parents[n]
    state: dict[str, int] = {}

    def visit(n, path):
        state[n] = 1
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                raise AssertionError("import circle: " + " -> ".join([*path, n, m]))
            if m not in state:
                visit(m, [*path, n])
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [])


def test_a_deep_table_shows_the_tutor_and_random_rows(tmp_path):
    from ctrl_bench import tables

    deep = ["algo.buffer_size=200", "algo.batch_size=8", "algo.snapshot_episode=1"]
    for algo in ("dqn", "tutor", "random"):
        extra = deep if algo == "dqn" else []
        out = tmp_path / "runs" / algo
        assert cli.main(["run", "env=lunar", f"algo={algo}", "steps=40", *TINY, *extra,
                         f"out={out}"]) == 0  # fmt: skip
    text = tables.render("5.7", tmp_path / "runs", stats_shown="welch")
    rows = [line.split("|")[1].strip() for line in text.splitlines() if line.startswith("| ")]
    assert rows[1:] == ["DQN", "Tutor alone", "Random"]


BAD_TUTORS = textwrap.dedent(
    """
    import numpy as np

    def out_of_range():
        return lambda obs: 5

    def raises_oserror():
        raise FileNotFoundError("no such gains file")

    def array_action():
        return lambda obs: np.int64(1)
    """
)


@pytest.mark.parametrize(
    "args,key",
    [
        (["tutor._target_=badtutors.out_of_range"], "tutor._target_"),
        (["tutor._target_=badtutors.raises_oserror"], "tutor._target_"),
        (["tutor._target_=badtutors.no_such"], "tutor._target_"),
        (["+env.kwargs.max_episode_steps=50"], "env.kwargs.max_episode_steps"),
        (["env.kwargs=false"], "env.kwargs"),
        (["checkpoint_every=1"], "checkpoint_every"),
        (["env._target_=ctrl_bench.scenarios.base.Scenario"], "env._target_"),
    ],
)
def test_a_bad_user_tutor_or_env_setting_is_one_line(args, key, tmp_path, monkeypatch, capsys):
    (tmp_path / "badtutors.py").write_text(BAD_TUTORS)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "env=gym", "algo=tutor", *args, f"out={tmp_path}/run"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{key}=" in err, err


def test_a_tutor_giving_a_numpy_action_runs_alone(tmp_path, monkeypatch):
    (tmp_path / "badtutors.py").write_text(BAD_TUTORS)
    monkeypatch.syspath_prepend(str(tmp_path))
    args = ["env=gym", "algo=tutor", "tutor._target_=badtutors.array_action", *TINY]
    assert cli.main(["run", *args, f"out={tmp_path}/run"]) == 0
    assert (pd.read_csv(tmp_path / "run" / "episodes.csv")["tutor_share"] == 1.0).all()


def test_a_grid_cell_of_an_infinite_value_is_the_outermost():
    from ctrl_bench.scenarios.base import Grid

    g = Grid(((-1.0, 1.0, 4),))
    assert [g.index([x]) for x in (-math.inf, -2.0, -0.9, 0.1, 0.99, 5.0, math.inf)] == [
        0, 0, 0, 2, 3, 3, 3]  # fmt: skip
