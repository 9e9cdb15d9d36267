"""The shape the code keeps: algorithms declare themselves, so the command line, the config
layer, the run package and the launcher name none; the launcher and the command line do not
import each other."""

import ast
from pathlib import Path

import pytest
import yaml
from conftest import imports_of

from ctrl_bench.agents.base import Algorithm, declaration
from ctrl_bench.agents.catalog import builtins

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "ctrl_bench"
# the presentation layer: tables, figures, the report page and the studies' registry, which
# read every scenario and algorithm from the study declarations (ctrl_bench/scenarios/
# *_studies.py) and name none
PRESENTATION = [
    PACKAGE / "cli.py",
    PACKAGE / "tables.py",
    PACKAGE / "plots.py",
    PACKAGE / "report.py",
    *sorted((PACKAGE / "studies").glob("*.py")),
]
# what names no algorithm: everything but agents/ (where they are declared), the scenarios
# and the study declarations beside them
BLIND = [
    PACKAGE / "cli.py",
    PACKAGE / "config.py",
    PACKAGE / "results.py",
    *sorted((PACKAGE / "run").rglob("*.py")),
    *sorted((ROOT / "hydra_plugins").rglob("*.py")),
    *PRESENTATION,
]
NAMES = {a.name for a in builtins()}
# "tutor" names an algorithm and a config group (tutor=NAME, the tutor.* keys) alike
LITERALS = NAMES - {"tutor"}


def _strings(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {
        n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
    }


@pytest.mark.parametrize("path", BLIND, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_algorithm_is_named_outside_its_declaration(path):
    named = _strings(path) & LITERALS
    assert not named, f"{path.relative_to(ROOT)} names {sorted(named)}"


SCENARIOS = {yaml.safe_load(p.read_text())["name"] for p in (ROOT / "conf" / "env").glob("*.yaml")}


def test_the_scenario_names_are_read_from_their_configs():
    assert {"pendulum", "lunar", "carracing", "herding", "epidemic", "gym"} <= SCENARIOS


@pytest.mark.parametrize("path", PRESENTATION, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_scenario_is_named_in_the_presentation_layer(path):
    named = _strings(path) & SCENARIOS
    assert not named, f"{path.relative_to(ROOT)} names {sorted(named)}"


def test_the_study_modules_live_beside_their_scenarios():
    from ctrl_bench.studies import registry

    found = [n for n in registry.module_names() if n.startswith("ctrl_bench.scenarios.")]
    assert len(found) >= 5  # pendulum, lunar, car racing, herding, the epidemic
    for name in found:
        scenario = name.rpartition(".")[2].removesuffix(registry.SUFFIX)
        assert (PACKAGE / "scenarios" / f"{scenario}.py").exists(), name


def test_the_launcher_and_the_command_line_do_not_import_each_other():
    launcher = set().union(*(imports_of(p) for p in (ROOT / "hydra_plugins").rglob("*.py")))
    assert not [m for m in launcher if m.startswith("ctrl_bench.cli")], launcher
    assert not [m for m in imports_of(PACKAGE / "cli.py") if m.startswith("hydra_plugins")]


def test_the_command_line_knows_hydra_and_argparse_and_no_engine():
    imported = imports_of(PACKAGE / "cli.py")
    engines = [m for m in imported if m.startswith(("ctrl_bench.run.engines", "torch", "stable"))]
    assert not engines, engines


@pytest.mark.parametrize(
    "path", sorted((ROOT / "conf" / "algo").glob("*.yaml")), ids=lambda p: p.stem
)
def test_every_algo_config_names_its_declaration(path):
    node = yaml.safe_load(path.read_text())
    node = node.get("algo", node)  # mpql.yaml is a _global_ package
    if node["_target_"] == "???":  # agent.yaml: the user's factory, named on the command line
        pytest.skip("the user's own")
    declared = declaration(node["_target_"])
    assert isinstance(declared, Algorithm)
    assert declared.name == node["name"] == path.stem


def test_table_rows_take_their_label_and_order_from_the_declarations():
    from ctrl_bench.results import row_label, row_order

    assert row_label(("ctdqn", 0.05)) == "CT-DQN (ω = 0.05)"
    assert row_label(("ql", None)) == "QL"
    ordered = sorted(NAMES, key=lambda n: row_order((n, None)))
    assert ordered == [a.name for a in builtins()]
    assert row_order(("someone_elses", None))[0] > max(a.order for a in builtins())


def test_declarations_are_unique_and_well_formed():
    names = [a.name for a in builtins()]
    assert len(names) == len(set(names))
    for a in builtins():
        assert a.family in ("tabular", "policy", "deep")
        assert (a.rule is not None) == (a.family != "deep"), a.name
        assert not a.lockstep or ("fast" in a.engines and a.q_learner), a.name
