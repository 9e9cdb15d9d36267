"""Every config option composes; bad input gets one line naming the key and exit code 2."""

import itertools
from pathlib import Path

import pytest

from ctrl_bench import cli
from ctrl_bench.config import build_spec, validate


def _compose(overrides):
    return cli.compose(overrides, validate=False)


GROUPS = {g: cli.group_options(g) for g in cli.GROUPS}


def test_groups_are_populated():
    assert GROUPS["env"] == ["carracing", "epidemic", "gym", "herding", "lunar",
                             "lunar_continuous", "pendulum", "pendulum_continuous"]  # fmt: skip
    assert set(GROUPS["algo"]) == {
        "ql",
        "ctql",
        "pctql",
        "tutor",
        "random",
        "mpql",
        "dqn",
        "ctdqn",
        "qrdqn",
        "ctqrdqn",
        "sac",
        "ctsac",
        "td3",
        "cttd3",
        "sb3",
        "agent",
    }
    assert {"table5_1", "table5_2", "demo", "mpql"} <= set(GROUPS["experiment"])


DEEP = {"dqn", "ctdqn", "qrdqn", "ctqrdqn"}
CONTINUOUS = {"sac", "ctsac", "td3", "cttd3"}
HERDING = {"ql", "ctql", "pctql", "tutor", "random"}
POLICIES = {"tutor", "random"}
THESIS_ENVS = ["carracing", "herding", "lunar", "pendulum", "lunar_continuous",
               "pendulum_continuous"]  # fmt: skip
COMBOS = [
    (env, algo, env)  # each env with its own tutor
    for env, algo in itertools.product(THESIS_ENVS, GROUPS["algo"])
    if (env == "pendulum" and algo not in CONTINUOUS | {"sb3", "agent"})  # test_user_algorithms
    or (env in ("lunar", "carracing") and algo in DEEP | POLICIES)  # no tabular view
    or (env.endswith("_continuous") and algo in CONTINUOUS | POLICIES)
    or (env == "herding" and algo in HERDING)
]


@pytest.mark.parametrize("env,algo,tutor", COMBOS)
def test_every_env_algo_tutor_composes(env, algo, tutor):
    cfg = _compose([f"env={env}", f"algo={algo}", f"tutor={tutor}"])
    spec = build_spec(cfg)
    assert spec.agent.name == algo


def test_every_tutor_option_composes():
    assert set(THESIS_ENVS) <= set(GROUPS["tutor"])  # each thesis env has its own
    env_of = {"cartpole_lqr": "gym", "mountaincar_energy": "gym", "none": "pendulum", "gym": "gym"}
    for tutor in GROUPS["tutor"]:
        env = "epidemic" if tutor.startswith("epidemic") else env_of.get(tutor, tutor)
        env = env if not tutor.startswith("lunar_") or tutor.endswith("continuous") else "lunar"
        algo = {"herding": "ctql", "none": "ql", "gym": "dqn"}.get(tutor, "tutor")
        extra = ["env.id=MountainCar-v0"] if tutor == "mountaincar_energy" else []
        cfg = _compose([f"env={env}", f"algo={algo}", f"tutor={tutor}", *extra])
        validate(cfg)


def test_deep_hyperparameters_follow_the_env():
    lunar = _compose(["env=lunar", "algo=ctdqn"])["algo"]
    pend = _compose(["env=pendulum", "algo=dqn"])["algo"]
    assert lunar["net_arch"] == [128, 128] and lunar["learning_rate"] == 1e-4
    assert lunar["epsilon"] == 0.1 and lunar["snapshot_episode"] == 500
    assert pend["net_arch"] == [128, 64] and pend["learning_rate"] == 1e-3
    assert pend["epsilon"] == 0.02 and pend["snapshot_episode"] == 50
    assert _compose(["env=lunar"])["steps"] == 1000 and _compose([])["steps"] == 400
    car = _compose(["env=carracing", "algo=ctdqn"])
    assert car["algo"]["policy"] == "cnn" and car["algo"]["net_arch"] == [216]
    assert car["algo"]["buffer_size"] == 5000 and car["algo"]["gamma"] == 0.9999
    assert car["algo"]["epsilon"] == 0.1 and car["algo"]["snapshot_episode"] == 250
    assert car["checkpoint_every"] == 25 and _compose([])["checkpoint_every"] == 0
    assert lunar["policy"] == "mlp"


@pytest.mark.parametrize("name", GROUPS["experiment"] + [f"row/{r}" for r in GROUPS["row"]])
def test_every_experiment_and_row_composes(name):
    group, _, option = name.rpartition("/")
    cfg = _compose([f"{group or 'experiment'}={option}"])
    validate(cfg)


def test_rows_set_algo_and_omega():
    cfg = _compose(["row=pctql_0.05"])
    assert cfg["algo"]["name"] == "pctql" and cfg["omega"] == 0.05
    cfg = _compose(["experiment=table5_2", "row=ql"])
    assert cfg["algo"]["name"] == "ql" and cfg["env"]["reward"] == "gym"
    assert cfg["sessions"] == 10 and cfg["episodes"] == 10000 and cfg["steps"] == 400


def test_reward_variants_compose():
    assert _compose(["env.reward=gym"])["env"]["reward"] == "gym"
    assert _compose([])["env"]["reward"] == "prize"


BAD = [
    (["env=cartpole"], "env"),
    (["algo=sarsa"], "algo"),
    (["omega=1.5"], "omega"),
    (["omega=-0.1"], "omega"),
    (["sessions=0"], "sessions"),
    (["episodes=0"], "episodes"),
    (["steps=0"], "steps"),
    (["episodes=ten"], "episodes"),
    (["engine=warp"], "engine"),
    (["env.reward=shaped"], "env.reward"),
    (["algo=pctql", "omega=0.99"], "omega"),
    (["algo.alpha=0"], "algo.alpha"),
    (["jobs=0"], "jobs"),
    (["-m", "algo=ql,sarsa"], "algo"),
    (["-m", "omega=0.1,2"], "omega"),
    (["algo=mpql", "env.reward=prize"], "env.reward"),
    (["algo=mpql", "algo.sigma=-10"], "algo.sigma"),
    (["algo=mpql", "algo.k_s=0"], "algo.k_s"),
    (["algo=mpql", "algo.k_p=-1"], "algo.k_p"),
    (["algo=mpql", "algo.d_bar=0"], "algo.d_bar"),
    (["seed=-1"], "seed"),
    (["out="], "out"),
    (["algo.gamma=1.5"], "algo.gamma"),
    (["algo.epsilon=-0.1"], "algo.epsilon"),
    (["algo.epsilon_c=1"], "algo.epsilon_c"),
    (["env.prize=-5"], "env.prize"),
    (["env.prize_radius=0"], "env.prize_radius"),
    (["env.goal_radius=-1"], "env.goal_radius"),
    (["env.goal_window=-1"], "env.goal_window"),
    (["env.x_max=0"], "env.x_max"),
    (["env.x0=[1]"], "env.x0"),
    (["tutor.K=[1,2,3]"], "tutor.K"),
    (["sessions=2", "session=2"], "session"),
    (["fresh=maybe"], "fresh"),
    (["env=lunar", "algo=ql"], "algo"),
    (["env=lunar", "algo=dqn", "env.goal_return=high"], "env.goal_return"),
    (["env=lunar", "algo=dqn", "tutor.T=0"], "tutor.T"),
    (["env=lunar", "algo=dqn", "tutor.m=-1"], "tutor.m"),
    (["env=lunar", "algo=dqn", "tutor.K=[1,2]"], "tutor.K"),
    (["algo=dqn", "algo.net_arch=[]"], "algo.net_arch"),
    (["algo=dqn", "algo.learning_rate=0"], "algo.learning_rate"),
    (["algo=dqn", "algo.buffer_size=0"], "algo.buffer_size"),
    (["algo=dqn", "algo.batch_size=0"], "algo.batch_size"),
    (["algo=dqn", "algo.learning_starts=-1"], "algo.learning_starts"),
    (["algo=dqn", "algo.snapshot_episode=0"], "algo.snapshot_episode"),
    (["env=carracing", "algo=dqn", "engine=fast"], "engine"),
    (["env=herding", "algo=dqn"], "algo"),
    (["env=herding", "env.dt=0"], "env.dt"),
    (["env=herding", "env.grid.rho_hat=0"], "env.grid.rho_hat"),
    (["env=herding", "env.grid.n_dist=0"], "env.grid.n_dist"),
    (["env=herding", "tutor.rho_er=-1"], "tutor.rho_er"),
    (["env=herding", "tutor.K=[0.5]"], "tutor.K"),
    (["env=herding", "env.beta_max=-1"], "env.beta_max"),
    (["env=carracing", "algo=ql"], "algo"),
    (["env=carracing", "algo=dqn", "env.lap_fraction=0"], "env.lap_fraction"),
    (["env=carracing", "algo=dqn", "env.eval_tracks=0"], "env.eval_tracks"),
    (["env=carracing", "algo=dqn", "env.eval_seed=-1"], "env.eval_seed"),
    (["env=carracing", "algo=dqn", "env.eval_steps=0"], "env.eval_steps"),
    (["env=carracing", "algo=dqn", "algo.policy=mlp"], "algo.policy"),
    (["env=carracing", "algo=dqn", "tutor.l_p=-1"], "tutor.l_p"),
    (["env=carracing", "algo=dqn", "tutor.road_grey=[200,100]"], "tutor.road_grey"),
    (["algo=dqn", "algo.policy=rnn"], "algo.policy"),
    (["checkpoint_every=-1"], "checkpoint_every"),
    (["env.prize_norm=theta"], "env.prize_norm"),
    (["env.discretisation=floor"], "env.discretisation"),
    (["env.x0_random=3"], "env.x0_random"),
    (["algo=dqn", "env.x0_random=true"], "env.x0_random"),
    (["env=pendulum_continuous", "algo=td3", "algo.action_noise=-0.1"], "algo.action_noise"),
    (["env=pendulum_continuous", "algo=sac", "algo.kwargs=3"], "algo.kwargs"),
    (["algo=ql", "algo._target_=ctrl_bench.agents.catalog.NOPE"], "algo._target_"),
    (["algo=ql", "algo._target_=ctrl_bench.agents.catalog.CTQL"], "algo.name"),
    (["env=pendulum_continuous", "algo=sb3", "algo.class=nowhere:Nothing"], "algo.class"),
    (["env=pendulum_continuous", "algo=sac", "+algo.kwargs.nope=1"], "algo.kwargs.nope"),
    (["env=pendulum_continuous", "algo=sac", "+algo.kwargs.gamma=0.9"], "algo.kwargs.gamma"),
    (["env=lunar", "algo=qrdqn", "+algo.kwargs.train_freq=4"], "algo.kwargs.train_freq"),
    (["env=pendulum_continuous", "algo=dqn"], "algo"),
    (["env=pendulum_continuous", "algo=ql"], "algo"),
    (["env=lunar", "algo=sac"], "algo"),
    (["env=lunar", "algo=qrdqn", "engine=fast"], "engine"),
    (["env=pendulum_continuous", "algo=sac", "algo.policy=cnn"], "algo.policy"),
    (["env=pendulum_continuous", "env.continuous=3"], "env.continuous"),
    (["env=lunar_continuous", "algo=sac", "env.continuous=yes"], "env.continuous"),
    (["env=pendulum_continuous", "algo=ctsac", "tutor=pendulum"], "tutor._target_"),
    (["env=pendulum", "algo=ctdqn", "tutor=pendulum_continuous"], "tutor._target_"),
    (["env=lunar_continuous", "algo=cttd3", "tutor=lunar"], "tutor._target_"),
    (["env=lunar", "algo=tutor", "tutor=lunar_continuous"], "tutor._target_"),
    (["env=lunar", "algo=ctdqn", "+algo.kwargs.tau=0.5"], "algo.kwargs"),
    (["env=lunar", "algo=qrdqn", "+algo.kwargs.tau=0.5"], "algo.kwargs.tau"),
    (["env=pendulum_continuous", "algo=sac", "+algo.kwargs.use_sde=true"], "algo.kwargs.use_sde"),
    (["env=pendulum_continuous", "algo=sac", "algo.kwargs.tau=abc"], "algo.kwargs.tau"),
    (
        ["env=pendulum_continuous", "algo=td3", "algo.kwargs.train_freq=[1,hour]"],
        "algo.kwargs.train_freq",
    ),
    (
        ["env=pendulum_continuous", "algo=sac", "+algo.kwargs.policy_kwargs={net_arch:[3]}"],
        "algo.kwargs.policy_kwargs",
    ),
]


def test_every_validation_rule_is_tested():
    """Each key that validate() checks appears in BAD above."""
    import re

    from ctrl_bench import config

    src = Path(config.__file__).read_text()
    for module in ("pendulum", "lunar", "herding", "carracing"):  # the scenarios' own keys
        src += (Path(config.__file__).parent / "scenarios" / f"{module}.py").read_text()
    checked = set(re.findall(r'(?:integer|real|choice)\(cfg, "([a-z_.0-9]+)"', src))
    checked |= set(re.findall(r'\bget\(cfg, "([a-z_.0-9]+)"\)', src))
    covered = {key for _, key in BAD}
    covered |= {"env.name", "algo.name"}  # reached as the group choices env= and algo= above
    covered |= {"env._target_"}  # tests/test_scenarios.py
    assert checked <= covered, checked - covered


@pytest.mark.parametrize("args,key", BAD)
def test_bad_input_exits_2_naming_the_key(args, key, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", f"out={tmp_path}/run", *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("ctrl-bench: error:")
    assert f"{key}=" in err
    assert not (tmp_path / "run").exists()  # refused before any work


def test_unknown_key_is_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "sesions=3", f"out={tmp_path}"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "sesions" in err and len(err.strip().splitlines()) == 1


def test_bad_input_through_the_console_has_no_traceback(cli, tmp_path):
    proc = cli("run", "omega=7", f"out={tmp_path}/x")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "omega=7" in proc.stderr


def test_compose_is_public_and_validates():
    import ctrl_bench
    from ctrl_bench.checks import ConfigError

    cfg = ctrl_bench.compose(["env=lunar", "algo=ctdqn", "omega=0.05"])
    assert cfg["algo"]["name"] == "ctdqn" and cfg["omega"] == 0.05 and cfg["steps"] == 1000
    assert ctrl_bench.build_spec(cfg).agent.omega == 0.05
    with pytest.raises(ConfigError, match="omega"):
        ctrl_bench.compose(["omega=2"])
    assert ctrl_bench.compose(["omega=2"], validate=False)["omega"] == 2


def test_herding_tutor_takes_the_envs_step_and_speed_cap_by_interpolation():
    cfg = cli.compose(["env=herding", "algo=ctql", "env.dt=0.1", "env.v_h_max=10"])
    assert (cfg["tutor"]["dt"], cfg["tutor"]["v_h_max"]) == (0.1, 10)
