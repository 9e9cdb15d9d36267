"""checkpoint_every on the deep pendulum and the lunar lander: a session interrupted between two
checkpoints and run again writes the records of an uninterrupted run, byte for byte."""

import numpy as np
import pytest

from ctrl_bench import cli
from ctrl_bench.agents import ctdqn
from ctrl_bench.run import checkpoints, pool

TINY = ["algo=ctdqn", "omega=0.5", "sessions=1", "episodes=6", "jobs=1", "algo.net_arch=[16]",
        "algo.buffer_size=2000", "algo.batch_size=16", "algo.snapshot_episode=3"]  # fmt: skip
STEPS = {"lunar": 60, "pendulum": 50}


class _Interrupt(Exception):
    pass


def _stop_after(monkeypatch, episodes: int) -> None:
    """Make the next session stop (raise) once ``episodes`` episodes are recorded: on the
    reference engine inside its recorder, on the fast engine at its progress report (both come
    right after the episode's records, before its transition is stored)."""

    class Recorder(ctdqn.EpisodeRecorder):
        def _on_step(self) -> bool:
            going = super()._on_step()
            if self.e == episodes:
                raise _Interrupt
            return going

    monkeypatch.setattr(ctdqn, "EpisodeRecorder", Recorder)
    seen = {"n": 0}
    real = pool.Progress.episodes

    def episodes_done(self, session, n):
        real(self, session, n)
        seen["n"] += n
        if seen["n"] == episodes:
            raise _Interrupt

    monkeypatch.setattr(pool.Progress, "episodes", episodes_done)


@pytest.mark.parametrize("engine", ["gym", "fast"])
@pytest.mark.parametrize("env", ["lunar", "pendulum"])
def test_an_interrupted_deep_session_resumes_to_the_same_records(
    tmp_path, monkeypatch, env, engine
):
    args = ["run", f"env={env}", f"steps={STEPS[env]}", f"engine={engine}", *TINY]
    _check_resume(tmp_path, monkeypatch, args)


@pytest.mark.parametrize(
    "env,algo",
    [
        ("pendulum_continuous", "ctsac"),
        ("lunar_continuous", "ctsac"),
        ("pendulum_continuous", "cttd3"),
        ("lunar_continuous", "cttd3"),
        ("lunar", "ctqrdqn"),
    ],
)
def test_an_interrupted_session_of_the_other_algos_resumes_to_the_same_records(
    tmp_path, monkeypatch, env, algo
):
    # SAC / TD3: an optimizer per network, SAC's entropy coefficient, TD3's delayed updates
    # and its noise. On the pendulum a train_freq of 3 steps, which its 50-step episodes do not
    # divide: rollouts straddle episode ends, and a checkpoint waits for one that does not (the
    # end of episode 3); on the lander rollouts of one episode (zoo's TD3 setting)
    steps = STEPS[env.removesuffix("_continuous")]
    args = ["run", f"env={env}", f"steps={steps}", *TINY, f"algo={algo}", "engine=gym"]
    if algo == "ctqrdqn":
        args += ["algo.kwargs.policy_kwargs.n_quantiles=5"]
    else:
        freq = "3" if env == "pendulum_continuous" else "[1,episode]"
        args += ["algo.learning_starts=20", f"algo.kwargs.train_freq={freq}"]
    _check_resume(tmp_path, monkeypatch, args)


def _check_resume(tmp_path, monkeypatch, args) -> None:
    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")  # the interrupt reaches us, not a sys.exit
    cli.main([*args, f"out={tmp_path / 'whole'}"])  # no checkpoints at all

    cut = tmp_path / "cut"
    resumable = [*args, "checkpoint_every=2", f"out={cut}"]
    with monkeypatch.context() as m:
        _stop_after(m, 5)  # after the episode-4 checkpoint, before the next
        with pytest.raises(_Interrupt):
            cli.main(resumable)
    state = checkpoints.load_state(cut / "sessions" / "session_0000.ckpt")
    assert 2 <= state["e"] <= 4 and state["training"]["env_rng"] is not None
    assert state["snapshot"]  # the greedy snapshot of episode 3 travels with it
    cli.main(resumable)
    resumes = (cut / "sessions" / "resumes.jsonl").read_text()
    assert f'"from_episode": {state["e"]}' in resumes  # from the checkpoint, not from scratch
    for name in ("episodes.csv", "control.csv"):
        assert (cut / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def _episode(env, actions) -> list:
    """One episode from an unseeded reset: every observation's bytes, reward and end."""
    obs, _ = env.reset()
    seen = [np.asarray(obs).tobytes()]
    for a in actions:
        obs, r, terminated, truncated, info = env.step(a)
        seen.append((np.asarray(obs).tobytes(), float(r), terminated, truncated, info.get("goal")))
        if terminated or truncated:
            break
    return seen


@pytest.mark.parametrize("env", ["lunar", "pendulum"])
def test_a_fresh_env_replays_the_episode_begun_at_its_recorded_state(env):
    from ctrl_bench import build_spec, compose

    spec = build_spec(compose([f"env={env}", "algo=ctdqn", f"steps={STEPS[env]}", "out=unused"]))

    def make():
        return spec.scenario.make_deep_env(spec.steps)

    actions = [k % 4 for k in range(STEPS[env])]
    a = make()
    a.reset(seed=3)
    assert a.rng_state is None  # a seeded reset cannot be replayed
    second = _episode(a, actions)
    state = a.rng_state  # before the reset that began the second episode
    assert state is not None
    third = _episode(a, actions)
    assert a.rng_state != state
    assert (third != second) == (env == "lunar")  # new ground; the pendulum's x_0 is fixed

    b = make()  # a fresh env, as a resumed session builds it
    b.restore_rng(state)
    assert _episode(b, actions) == second
    assert b.rng_state == state
    assert _episode(b, actions) == third
