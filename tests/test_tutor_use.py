"""Ways of using a tutor (tutor_use=decay|jsrl|budget|prefill): each strategy's meaning read from
the records of a tiny CartPole run on both deep engines, the schedules and the curriculum by
hand, and each strategy's neutral setting bit for bit the untutored agent."""

import numpy as np
import pandas as pd
import pytest

from ctrl_bench import cli
from ctrl_bench.agents import tutor_use as tu

CART = ["env=gym", "env.id=CartPole-v1", "tutor=cartpole_lqr", "algo=ctdqn", "omega=0.3",
        "sessions=2", "episodes=6", "jobs=1"]  # fmt: skip


def _run(tmp_path, name, *args) -> pd.DataFrame:
    out = tmp_path / name
    assert cli.main(["run", *CART, *args, f"out={out}"]) == 0
    e = pd.read_csv(out / "episodes.csv")
    e["n_tutor"] = (e["tutor_share"] * e["length"]).round().astype(int)
    return e


# --- by hand --------------------------------------------------------------------------------


def test_decay_reaches_zero_where_it_says():
    lin = tu.Decay(0.4, 0.5, "linear", total_steps=1000)
    assert lin.omega_at(0) == pytest.approx(0.4) and lin.omega_at(250) == pytest.approx(0.2)
    assert lin.omega_at(500) == 0.0 and lin.omega_at(900) == 0.0
    exp = tu.Decay(0.4, 0.5, "exponential", total_steps=1000)
    assert exp.omega_at(499) == pytest.approx(0.4 * 0.01 ** (499 / 500))
    assert exp.omega_at(500) == 0.0
    assert not exp.decide(0, lambda: 0.0, 600)  # no coin drawn past the end: never the tutor


def test_jump_start_acts_within_its_horizon_and_shrinks_it_on_its_curriculum():
    js = tu.JumpStart(horizon=10, stages=5, threshold=50.0, window=2)
    for k in range(12):
        assert js.decide(0, None, k) == (k < 10)
        js.stepped(0, 1.0, done=False)
    js.stepped(0, 1.0, done=True)  # episode 1: return 13 < 50: h stays
    assert js.h == 10 and js.k[0] == 0
    for _ in range(2):  # two episodes of return 60: the mean of the window reaches 50
        for _ in range(59):
            js.stepped(0, 1.0, done=False)
        js.stepped(0, 1.0, done=True)
    assert js.h == 8  # shrunk by horizon / stages
    again = tu.JumpStart(horizon=10, stages=5, threshold=50.0, window=2)
    again.restore(js.state())
    assert again.h == 8 and list(again.recent) == list(js.recent)


def test_a_budget_is_spent_early_or_where_the_agent_cannot_tell_its_actions_apart():
    early = tu.Budget(3, "early", None)
    used = 0
    for t in range(10):
        if early.decide(0, None, t):
            early.acted()
            used += 1
    assert used == 3
    unsure = tu.Budget(5, "uncertain", 0.5)
    assert unsure.needs_q
    assert unsure.decide(0, None, 0, lambda: np.array([1.0, 1.2]))  # spread 0.2 < 0.5
    assert not unsure.decide(0, None, 0, lambda: np.array([1.0, 3.0]))


def test_the_thesis_coin_needs_no_strategy():
    assert tu.make({}, 0.1, 1, 100) is None and tu.make({"name": "ctrl"}, 0.1, 1, 100) is None
    with pytest.raises(ValueError, match="one of"):
        tu.make({"name": "nope"}, 0.1, 1, 100)


# --- from the command line: the records say what each strategy means -------------------------


@pytest.mark.parametrize("engine", ["fast", "gym"])
def test_a_budget_is_never_exceeded(tmp_path, engine):
    e = _run(tmp_path, "budget", "tutor_use=budget", "tutor_use.budget=50", f"engine={engine}")
    per_session = e.groupby("session")["n_tutor"].sum()
    assert (per_session == 50).all()  # spent in full (the sessions are longer), never more


def test_jump_start_acts_only_within_the_first_h_steps_of_an_episode(tmp_path):
    e = _run(
        tmp_path, "jsrl", "tutor_use=jsrl", "tutor_use.horizon=20", "tutor_use.threshold=1e9"
    )  # fmt: skip  (never reached: h stays 20)
    assert (e["n_tutor"] == np.minimum(20, e["length"])).all()


def test_prefill_hands_the_first_k_steps_to_the_tutor(tmp_path):
    e = _run(tmp_path, "prefill", "tutor_use=prefill", "tutor_use.steps=60")
    for _, s in e.groupby("session"):
        before = s["length"].cumsum() - s["length"]  # steps done before each episode
        want = np.clip(60 - before, 0, s["length"])
        assert (s["n_tutor"].to_numpy() == want.to_numpy()).all()
        inside = s["length"].cumsum() <= 60  # the episodes over before K steps: all tutor
        assert (s.loc[inside, "tutor_share"] == 1.0).all()
        assert s["n_tutor"].sum() == 60


@pytest.mark.parametrize(
    "neutral",
    [["tutor_use=budget", "tutor_use.budget=0"], ["tutor_use=prefill", "tutor_use.steps=0"],
     ["tutor_use=jsrl", "tutor_use.horizon=0", "tutor_use.threshold=0"],
     ["tutor_use=decay", "omega=0"]],
)  # fmt: skip
def test_each_neutral_setting_is_the_untutored_agent_bit_for_bit(tmp_path, neutral):
    mine = _run(tmp_path, "neutral", *neutral)
    dqn = _run(tmp_path, "dqn", "algo=dqn")
    cols = ["session", "episode", "return", "length", "goal", "random_share", "explore_share"]
    pd.testing.assert_frame_equal(mine[cols], dqn[cols])
    assert (mine["n_tutor"] == 0).all()


def test_tutor_use_is_refused_where_it_cannot_apply(tmp_path, capsys):
    for args in (["tutor_use=jsrl"],  # CartPole's scenario has no goal return: name a threshold
                 ["algo=dqn", "tutor_use=budget"],  # an untutored agent
                 ["tutor_use=decay", "tutor_use.schedule=cosine"]):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            cli.main(["run", *CART, *args, f"out={tmp_path}/x"])
        assert e.value.code == 2
        assert "tutor_use" in capsys.readouterr().err


def test_residual_acts_as_the_tutor_plus_the_bounded_correction_clipped():
    import gymnasium as gym

    env = tu.ResidualEnv(gym.make("Pendulum-v1"), lambda obs: np.array([1.5]), scale=0.5)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    env.reset(seed=0)
    # Pendulum's torque lies in [-2, 2]: half-range 2, so the correction is at most +-1
    assert env.action(np.array([0.25])) == pytest.approx([1.75])  # 1.5 + 0.5 * 2 * 0.25
    assert env.action(np.array([1.0])) == pytest.approx([2.0])  # 1.5 + 1.0, clipped to 2
    assert env.action(np.array([-1.0])) == pytest.approx([0.5])
    assert env.action(np.array([-7.0])) == pytest.approx([0.5])  # the agent's own bound first
    assert env.spec.id == "Pendulum-v1"  # the env's own attributes pass through


def test_residual_trains_sac_from_the_command_line_and_is_refused_on_discrete_actions(
    tmp_path, capsys
):
    args = ["run", "env=pendulum_continuous", "algo=ctsac", "tutor_use=residual",
            "sessions=1", "episodes=2", "env.steps=30", "algo.learning_starts=10",
            f"out={tmp_path}/res"]  # fmt: skip
    assert cli.main(args) == 0
    e = pd.read_csv(tmp_path / "res" / "episodes.csv")
    assert len(e) == 2 and (e["tutor_share"] == 0).all()  # no step is the tutor's alone
    with pytest.raises(SystemExit) as err:
        cli.main(["run", *CART, "tutor_use=residual", f"out={tmp_path}/x"])
    assert err.value.code == 2 and "Box actions" in capsys.readouterr().err
