"""Reading run directories (ctrl_bench.results) and the study table of any env."""

import subprocess
import sys

import pandas as pd
import pytest
import yaml
from scipy import stats as st

from ctrl_bench import results, tables
from ctrl_bench.results import TableError
from ctrl_bench.run.records import CONTROL_COLUMNS, EPISODE_COLUMNS, GREEDY_COLUMNS
from ctrl_bench.studies import generic_studies

E, N, S = 12, 4, 3


def test_results_imports_neither_tables_nor_plots():
    code = (
        "import sys, ctrl_bench.results; "
        "print(' '.join(m for m in sys.modules if m.startswith('ctrl_bench')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert "ctrl_bench.results" in out
    for name in ("tables", "plots", "runner", "config", "cli", "scenarios"):
        assert not any(
            m == f"ctrl_bench.{name}" or m.startswith(f"ctrl_bench.{name}.") for m in out
        )
    assert tables.TableError is TableError  # re-exported for the CLI


def _gym_run(root, name, algo, returns, goal_sessions=(), env_id="CartPole-v1", omega=None):
    """A hand-made run of S sessions: ``returns[s]`` each episode, the goal held in every
    episode of the sessions ``goal_sessions``; no error signal (k_s and e_s empty)."""
    d = root / name
    d.mkdir(parents=True)
    cfg = {
        "env": {"name": "gym", "id": env_id},
        "algo": {"name": algo},
        "omega": omega,
        "seed": 0,
        "sessions": S,
        "episodes": E,
        "steps": N,
    }
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    ep = [
        (s, e, returns[s], N, int(s in goal_sessions), 0.0, 0.0, 0.0)
        for s in range(S)
        for e in range(1, E + 1)
    ]
    pd.DataFrame(ep, columns=EPISODE_COLUMNS).to_csv(d / "episodes.csv", index=False)
    ctrl = [(s, None, None, returns[s]) for s in range(S)]
    pd.DataFrame(ctrl, columns=CONTROL_COLUMNS).to_csv(d / "control.csv", index=False)
    greedy = [(s, k, 0.0, 0.0, 1.0) for s in range(S) for k in range(N + 1)]
    pd.DataFrame(greedy, columns=GREEDY_COLUMNS).to_csv(d / "greedy.csv", index=False)
    return d


@pytest.fixture
def study(tmp_path):
    _gym_run(tmp_path, "ct", "ctdqn", [30.0, 40.0, 50.0], goal_sessions=(0, 1), omega=0.05)
    _gym_run(tmp_path, "dqn", "dqn", [10.0, 12.0, 14.0])
    return tmp_path


def test_study_table_of_a_gym_env(study):
    tidy = generic_studies.build_study(study)
    assert list(dict.fromkeys(tidy["row"])) == ["DQN", "CT-DQN (ω = 0.05)"]  # baseline first
    assert list(dict.fromkeys(tidy["metric"])) == ["J_avg", "E_t", "J_avg_t", "J_greedy"]
    t = tidy.set_index(["row", "metric"])
    ct = t.loc[("CT-DQN (ω = 0.05)", "J_avg")]
    assert ct["mean"] == pytest.approx(40.0) and ct["std"] == pytest.approx(10.0)
    p = st.ttest_ind([30.0, 40.0, 50.0], [10.0, 12.0, 14.0], equal_var=False).pvalue
    assert ct["p_value"] == pytest.approx(p) and ct["significant"] == (p < tables.ALPHA)
    assert pd.isna(t.loc[("DQN", "J_avg"), "p_value"])
    assert t.loc[("CT-DQN (ω = 0.05)", "E_t"), "n"] == 2  # one session never held the goal
    assert t.loc[("DQN", "E_t"), "n"] == 0

    md = generic_studies.render_study(study)
    lines = md.splitlines()
    assert "CartPole-v1" in lines[0]
    assert lines[2].startswith("| Algorithm | J_avg | E_t | J_avg,t | J^pi_g |")
    assert lines[4].startswith("| DQN | 12.0 ± 2.0 | N.A. |")
    bold = "**40.0 ± 10.0**" if p < tables.ALPHA else "40.0 ± 10.0"
    assert lines[5].startswith(f"| CT-DQN (ω = 0.05) | {bold} | 11 ± 0 (2/3) |")
    assert "k_s" not in md and "e_s" not in md  # no session has them
    assert r"\begin{tabular}{lcccc}" in generic_studies.render_study(study, fmt="tex")
    assert "p_value" in generic_studies.render_study(study, fmt="csv").splitlines()[0]

    other = generic_studies.build_study(study, baseline="ctdqn")
    assert other["row"].iloc[0] == "CT-DQN (ω = 0.05)" and other["baseline"].iloc[0]
    with pytest.raises(TableError, match="no ql runs for the baseline row"):
        generic_studies.build_study(study, baseline="ql")
    assert results.greedy_errors(results.find_runs(study)).shape == (N + 1, 2 * S)


def test_study_of_two_envs_is_refused(study):
    _gym_run(study, "mc", "dqn", [1.0, 2.0, 3.0], env_id="MountainCar-v0")
    with pytest.raises(TableError, match="env.id=CartPole-v1.*env.id=MountainCar-v0"):
        generic_studies.render_study(study)


def test_study_of_no_runs(tmp_path):
    with pytest.raises(TableError, match="no runs"):
        generic_studies.build_study(tmp_path)
