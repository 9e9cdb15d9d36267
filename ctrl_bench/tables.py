"""Tables 5.1-5.4 from run directories: one row per algorithm and omega, Welch vs the baseline.

Everything is computed from the results files of each run (``config.yaml``, ``episodes.csv``
or ``episodes.csv.gz``, ``control.csv``), so a table can always be rebuilt without training.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ctrl_bench import metrics, stats

ALPHA = 0.05  # significance level of the bold marks


class TableError(ValueError):
    """Missing, unreadable or inconsistent results; the message names the file."""


@dataclass(frozen=True)
class TableSpec:
    title: str
    kind: str  # a key of METRICS
    env: str
    reward: str | None  # the pendulum's reward variant; None where the env has one reward
    algos: tuple[str, ...]
    baseline: str = "ql"


TABLES = {
    "5.1": TableSpec(
        "Learning metrics, inverted pendulum, reward (3.8)",
        "learning",
        "pendulum",
        "prize",
        ("ql", "ctql", "pctql", "tutor", "random"),
    ),
    "5.2": TableSpec(
        "Learning metrics, inverted pendulum, reward (3.9)",
        "learning",
        "pendulum",
        "gym",
        ("ql", "pctql", "tutor", "random"),
    ),
    "5.3": TableSpec(
        "Control metrics, inverted pendulum, reward (3.8)",
        "control",
        "pendulum",
        "prize",
        ("ql", "ctql", "pctql", "tutor", "random"),
    ),
    "5.4": TableSpec(
        "Control metrics, inverted pendulum, reward (3.9)",
        "control",
        "pendulum",
        "gym",
        ("ql", "pctql", "tutor", "random"),
    ),
    "5.5": TableSpec(
        "Learning metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)",
        "learning_deep",
        "pendulum",
        "gym",
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.6": TableSpec(
        "Control metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)",
        "control_deep",
        "pendulum",
        "gym",
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.7": TableSpec(
        "Learning metrics, lunar lander, DQN and CT-DQN",
        "learning_deep",
        "lunar",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.8": TableSpec(
        "Control metrics, lunar lander, DQN and CT-DQN",
        "control_deep",
        "lunar",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.9": TableSpec(
        "Learning metrics, car racing, DQN and CT-DQN",
        "learning_car",
        "carracing",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
    "5.10": TableSpec(
        "Control metrics, car racing, DQN and CT-DQN",
        "control_car",
        "carracing",
        None,
        ("dqn", "ctdqn"),
        baseline="dqn",
    ),
}

# (column, header, decimals)
METRICS = {
    "learning": [("E_t", "E_t", 0), ("J_avg", "J_avg", 0), ("J_avg_t", "J_avg,t", 0)],
    "control": [
        ("k_s", "k_s", 0),
        ("e_s_over_xmax", "e_s/x_max (%)", 1),
        ("J_greedy", "J^pi_g", 0),
    ],
    "learning_deep": [("E_t", "E_t", 0), ("J_avg", "J_avg", 1), ("J_avg_t", "J_avg,t", 1)],
    "control_deep": [("k_s", "k_s", 0), ("e_s", "e_s", 2), ("J_greedy", "J^pi_g", 1)],
    # car racing has no goal condition (3.3.3): E_t, J_avg,t, k_s and e_s do not exist
    "learning_car": [("J_avg", "J_avg", 1)],
    # J^pi_g: each session's mean over the evaluation tracks, then across sessions; per track:
    # every (session, track) return pooled, the spread a reader of Table 5.10 sees
    "control_car": [("J_greedy", "J^pi_g", 1), ("J_greedy_tracks", "J^pi_g per track", 1)],
}
POOLED = ("J_greedy_tracks",)  # metrics whose cells hold several values per session
LABELS = {
    "ql": "QL",
    "ctql": "CTQL",
    "pctql": "pCTQL",
    "tutor": "Tutor alone",
    "random": "Random",
    "mpql": "mpQL",
    "dqn": "DQN",
    "ctdqn": "CT-DQN",
}
ORDER = {"ql": 0, "ctql": 1, "pctql": 2, "tutor": 3, "random": 4, "mpql": 5, "dqn": 6, "ctdqn": 7}
OMEGA_ALGOS = ("pctql", "ctdqn")  # rows that differ by omega


# --- loading -----------------------------------------------------------------------------------


@dataclass
class Run:
    path: Path
    config: dict
    episodes: pd.DataFrame
    control: pd.DataFrame
    tracks: pd.DataFrame | None = None  # car racing: the greedy returns per evaluation track


def _read_csv(path: Path, required: list[str]) -> pd.DataFrame:
    try:
        df = pd.read_csv(path)
    except Exception as e:  # pandas raises many kinds for a damaged file
        raise TableError(f"{path}: cannot read it ({type(e).__name__}: {e})") from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise TableError(f"{path}: missing columns {missing}")
    return df


def load_run(path: Path) -> Run:
    cfg_path = path / "config.yaml"
    try:
        config = yaml.safe_load(cfg_path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise TableError(f"{cfg_path}: cannot read it ({e})") from None
    if not isinstance(config, dict) or "env" not in config or "algo" not in config:
        raise TableError(f"{cfg_path}: not a ctrl-bench run config")
    ep_path = path / "episodes.csv"
    if not ep_path.exists():
        ep_path = path / "episodes.csv.gz"
    if not ep_path.exists():
        raise TableError(f"{path}: no episodes.csv (the run did not finish?)")
    episodes = _read_csv(ep_path, ["session", "episode", "return", "goal"])
    if episodes[["return", "goal"]].isna().any().any():
        raise TableError(f"{ep_path}: empty or non-numeric return/goal cells")
    for col in ("return", "goal", "episode", "session"):
        if not pd.api.types.is_numeric_dtype(episodes[col]):
            raise TableError(f"{ep_path}: column {col!r} is not numeric")
    control = _read_csv(path / "control.csv", ["session", "k_s", "e_s", "J_greedy"])
    tracks = None
    if (path / "tracks.csv").exists():
        tracks = _read_csv(path / "tracks.csv", ["session", "track", "return"])
    return Run(path, config, episodes, control, tracks)


def find_runs(root: Path) -> list[Run]:
    root = Path(root)
    if not root.is_dir():
        raise TableError(f"{root}: no such directory")
    dirs = sorted({p.parent for p in root.rglob("config.yaml") if ".hydra" not in p.parts})
    return [load_run(d) for d in dirs]


def row_key(config: dict) -> tuple[str, float | None]:
    algo = config["algo"]["name"]
    return algo, (float(config["omega"]) if algo in OMEGA_ALGOS else None)


def row_label(key: tuple[str, float | None]) -> str:
    algo, omega = key
    return LABELS.get(algo, algo) + (f" (ω = {omega:g})" if omega is not None else "")


def session_metrics(run: Run) -> pd.DataFrame:
    """Learning and control metrics of every session of one run."""
    x_max = float(run.config["env"].get("x_max", 1.0))
    rows = []
    ctrl = run.control.set_index("session")
    for session, ep in run.episodes.sort_values(["session", "episode"]).groupby("session"):
        row = {"session": int(session), **metrics.learning_metrics(ep["return"], ep["goal"])}
        if session in ctrl.index:
            c = ctrl.loc[session]
            e_s = c["e_s"]
            row.update(
                k_s=c["k_s"],
                e_s=e_s,
                e_s_over_xmax=100.0 * e_s / x_max if pd.notna(e_s) else None,
                J_greedy=c["J_greedy"],
            )
        if run.tracks is not None:
            row["J_greedy_tracks"] = run.tracks.loc[run.tracks["session"] == session, "return"]
            row["J_greedy_tracks"] = row["J_greedy_tracks"].to_numpy(dtype=float)
        rows.append(row)
    return pd.DataFrame(rows)


def collect(spec: TableSpec, runs: list[Run]) -> dict:
    """Per-row session metrics of the runs that belong to a table, keyed by row."""
    groups: dict = {}
    for run in runs:
        env = run.config["env"]
        if env.get("name") != spec.env or (spec.reward and env.get("reward") != spec.reward):
            continue
        key = row_key(run.config)
        if key[0] not in spec.algos:
            continue
        df = session_metrics(run)
        df["run"] = str(run.path)
        df["seed"] = run.config.get("seed")
        df["episodes"] = run.config.get("episodes")
        df["steps"] = run.config.get("steps")
        groups.setdefault(key, []).append(df)
    out = {}
    for k, v in sorted(groups.items(), key=lambda kv: (ORDER.get(kv[0][0], 9), kv[0][1] or 0)):
        df = pd.concat(v, ignore_index=True)
        _check_pool(row_label(k), df)
        out[k] = df
    return out


def _check_pool(label: str, df: pd.DataFrame) -> None:
    """Sessions pooled into one row must be distinct and of one scale."""
    dup = df[df.duplicated(["seed", "session"], keep=False)]
    if len(dup):
        first = dup.iloc[0]
        runs = sorted(dup[dup["session"] == first["session"]]["run"])
        raise TableError(
            f"row {label}: session {first['session']} (seed {first['seed']}) appears twice, in "
            f"{runs[0]} and {runs[1]}"
        )
    if df[["episodes", "steps"]].drop_duplicates().shape[0] > 1:
        runs = df.drop_duplicates(["episodes", "steps"])["run"].tolist()
        raise TableError(f"row {label}: runs of different E or N pooled: {runs[0]} and {runs[1]}")


# --- the table ---------------------------------------------------------------------------------


def paper_values() -> pd.DataFrame:
    """The thesis's printed values of Tables 5.1-5.4 (our transcription)."""
    with resources.files("ctrl_bench").joinpath("data/thesis_tables.csv").open() as f:
        return pd.read_csv(f, dtype={"table": str})


def build(table: str, root: Path) -> pd.DataFrame:
    """A tidy table: one line per (row, metric) with mean, std, n, p-value and thesis values."""
    spec = TABLES[table]
    groups = collect(spec, find_runs(root))
    if not groups:
        raise TableError(
            f"{root}: no runs for Table {table} (env={spec.env}, env.reward={spec.reward}, "
            f"algo in {', '.join(spec.algos)})"
        )
    base = groups.get((spec.baseline, None))
    paper = paper_values()
    paper = paper[paper["table"] == table]
    lines = []
    for key, df in groups.items():
        algo, omega = key
        for col, _header, _dec in METRICS[spec.kind]:
            values = _values(df, col)
            mean, std, n = stats.mean_std(values)
            p = None
            if base is not None and key != (spec.baseline, None) and col in base:
                p = stats.welch_p(values, _values(base, col))
            pap = paper[(paper["algorithm"] == LABELS.get(algo, algo)) & (paper["metric"] == col)]
            if omega is None:
                pap = pap[pap["omega"].isna()]
            else:
                pap = pap[np.isclose(pap["omega"].fillna(-1), omega)]
            lines.append(
                {
                    "row": row_label(key),
                    "algorithm": algo,
                    "omega": omega,
                    "metric": col,
                    "n": n,
                    "sessions": len(df),
                    "mean": mean,
                    "std": std,
                    "p_value": p,
                    "significant": p is not None and p < ALPHA,
                    "thesis_printed": bool(len(pap)),
                    "thesis_mean": pap["mean"].iloc[0] if len(pap) else None,
                    "thesis_std": pap["std"].iloc[0] if len(pap) else None,
                    "thesis_bold": bool(pap["bold"].iloc[0]) if len(pap) else False,
                }
            )
    return pd.DataFrame(lines)


def _values(df: pd.DataFrame, col: str):
    """A metric's values in a row: one per session, or all of them for a pooled metric."""
    if col in POOLED:
        return np.concatenate(list(df[col])) if col in df and len(df) else np.array([])
    return df.get(col, [])


def _cell(mean, std, n, sessions, dec, bold, fmt) -> str:
    if mean is None or (isinstance(mean, float) and np.isnan(mean)):
        return "N.A."
    text = f"{mean:.{dec}f}" if std is None or pd.isna(std) else f"{mean:.{dec}f} ± {std:.{dec}f}"
    if n < sessions:
        text += f" ({n}/{sessions})"
    if fmt == "tex":
        text = text.replace("±", r"$\pm$")
        return rf"\textbf{{{text}}}" if bold else text
    return f"**{text}**" if bold else text


def render(table: str, root: Path, fmt: str = "md", paper: bool = False) -> str:
    if table == "mpql":
        return render_mpql(Path(root), fmt)
    if table == "herding":
        return render_herding(Path(root), fmt)
    spec = TABLES[table]
    tidy = build(table, Path(root))
    if fmt == "csv":
        return tidy.to_csv(index=False, float_format="%.6g")
    uneven = tidy["sessions"].nunique() > 1  # rows with different S: show each row's S
    header = ["Algorithm", "S"] if uneven else ["Algorithm"]
    for _col, head, _dec in METRICS[spec.kind]:
        header.append(head)
        if paper:
            header.append(f"{head} (thesis)")
    rows = []
    for label, g in tidy.groupby("row", sort=False):
        cells = [label, str(int(g["sessions"].iloc[0]))] if uneven else [label]
        for col, _head, dec in METRICS[spec.kind]:
            r = g[g["metric"] == col].iloc[0]
            cells.append(
                _cell(r["mean"], r["std"], r["n"], r["sessions"], dec, r["significant"], fmt)
            )
            if paper:
                if pd.notna(r["thesis_mean"]):
                    cells.append(
                        _cell(r["thesis_mean"], r["thesis_std"], 1, 1, dec, r["thesis_bold"], fmt)
                    )
                else:  # printed as N.A., or not in the thesis
                    cells.append("N.A." if r["thesis_printed"] else "")
        rows.append(cells)
    lo, hi = int(tidy["sessions"].min()), int(tidy["sessions"].max())
    n_sessions = f"{lo}-{hi}, per row in column S" if uneven else str(hi)
    caption = (
        f"Table {table}: {spec.title}. Mean ± std across sessions (S = {n_sessions}); bold: "
        f"Welch's t-test against {LABELS[spec.baseline]} gives p < {ALPHA}; (n/S): sessions "
        "where the metric exists."
    )
    if any(col in POOLED for col, _h, _d in METRICS[spec.kind]):
        caption += (
            " Per track: the greedy returns on every evaluation track of every session pooled, "
            "Welch's test on those."
        )
    if fmt == "tex":
        cols = "l" + "c" * (len(header) - 1)
        body = "\n".join(" & ".join(r) + r" \\" for r in rows)
        head = " & ".join(header) + r" \\"
        return (
            f"% {caption}\n\\begin{{tabular}}{{{cols}}}\n\\hline\n{head}\n\\hline\n{body}\n"
            "\\hline\n\\end{tabular}\n"
        )
    out = [f"| {' | '.join(header)} |", "|" + "|".join(["---"] * len(header)) + "|"]
    out += [f"| {' | '.join(r)} |" for r in rows]
    return "\n".join(out) + f"\n\n{caption}\n"


# --- Section 4.3.1: the two claims of minimal-performance Q-learning --------------------------


def mpql_sessions(root: Path) -> pd.DataFrame:
    """Per mpQL session: when exploration stopped, and when the greedy rollout entered G."""
    from ctrl_bench.plots import _greedy_errors

    runs = [r for r in find_runs(Path(root)) if r.config["algo"]["name"] == "mpql"]
    if not runs:
        raise TableError(f"{root}: no mpql runs")
    rows = []
    for run in runs:
        if "explore_share" not in run.episodes:
            raise TableError(f"{run.path}: episodes have no explore_share column")
        algo = run.config["algo"]
        d_bar, k_s = float(algo["d_bar"]), int(algo["k_s"])
        errors = _greedy_errors([run])
        for session, ep in run.episodes.sort_values("episode").groupby("session"):
            share = ep["explore_share"].to_numpy()
            exploring = np.flatnonzero(share > 0)
            err = errors[(str(run.path), session)].to_numpy()
            inside = err < d_bar
            k_enter = int(np.argmax(inside)) if inside.any() else None
            k_stay = metrics.settling_step(err, d_bar)
            rows.append(
                {
                    "run": str(run.path),
                    "session": int(session),
                    "last_exploring_episode": int(ep["episode"].iloc[exploring[-1]])
                    if exploring.size
                    else 0,
                    "explore_share_last": float(share[-1]),
                    "k_enter": k_enter,
                    "k_stay": k_stay,
                    "e_s_after": metrics.steady_state_error(err, k_stay),
                    "d_bar": d_bar,
                    "k_s": k_s,
                    "claim1": bool(share[-1] == 0.0),
                    "claim2": k_stay is not None and k_stay <= k_s,
                }
            )
    return pd.DataFrame(rows)


def render_mpql(root: Path, fmt: str = "md") -> str:
    df = mpql_sessions(root)
    if fmt == "csv":
        return df.to_csv(index=False, float_format="%.6g")
    na = lambda v: "N.A." if v is None or pd.isna(v) else f"{v:.0f}"  # noqa: E731
    lines = [
        "| session | last exploring episode | exploratory share, last episode | "
        "greedy: first k in G | greedy: in G from k | e_s from there |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in df.iterrows():
        e_s = "N.A." if pd.isna(r["e_s_after"]) else f"{r['e_s_after']:.3f}"
        lines.append(
            f"| {r['session']} | {r['last_exploring_episode']} "
            f"| {100 * r['explore_share_last']:.1f}% | {na(r['k_enter'])} | {na(r['k_stay'])} "
            f"| {e_s} |"
        )
    n = len(df)
    c1, c2 = int(df["claim1"].sum()), int(df["claim2"].sum())
    d_bar, k_s = df["d_bar"].iloc[0], df["k_s"].iloc[0]
    lines += [
        "",
        f"Claim 1 (exploration falls to zero in every session): {c1}/{n} sessions explore on "
        "no step of their last episode"
        + (
            f"; exploration stopped by episode {df['last_exploring_episode'].max()}." if c1 else "."
        ),
        f"Claim 2 (every trained greedy controller is within d_bar = {d_bar:g} of the goal "
        f"before k_s = {k_s}, and stays): {c2}/{n} sessions"
        + (f"; the latest enters for good at k = {df['k_stay'].max():.0f}." if c2 == n else "."),
    ]
    return "\n".join(lines) + "\n"


# --- Section 5.4.1: the four claims of the herding study ---------------------------------------


def _herding_runs(root: Path, algo: str) -> list[Run]:
    return [
        r
        for r in find_runs(Path(root))
        if r.config["env"].get("name") == "herding" and r.config["algo"]["name"] == algo
    ]


def _reached(run: Run) -> tuple[int, int, list[float]]:
    """Sessions whose greedy rollout brought the target into G and kept it, and their times."""
    dt = float(run.config["env"]["dt"])
    k_s = run.control["k_s"]
    times = [float(k) * dt for k in k_s if pd.notna(k)]
    return len(times), len(k_s), times


def render_herding(root: Path, fmt: str = "md") -> str:
    """The thesis's four herding claims against our runs (one run per algo under ``root``)."""
    rows = []

    def fmt_times(ts):
        return ", ".join(f"{t:.1f}" for t in ts) if ts else "-"

    for algo, claim in (
        ("tutor", "the tutor alone fails to bring the target into the goal region"),
        ("ql", "QL's greedy policy still fails after training"),
    ):
        runs = _herding_runs(root, algo)
        if not runs:
            rows.append((claim, "no run", ""))
            continue
        run = min(runs, key=lambda r: r.config["episodes"])
        n, s, ts = _reached(run)
        rows.append(
            (
                claim,
                f"{n}/{s} sessions reach the goal (E = {run.config['episodes']})",
                f"settling time (s): {fmt_times(ts)}",
            )
        )
    runs = _herding_runs(root, "ctql")
    if runs:
        run = min(runs, key=lambda r: r.config["episodes"])
        ep = run.episodes[run.episodes["episode"] == 1]
        first = ep["settling_time"].dropna().tolist() if "settling_time" in ep else []
        rows.append(
            (
                "CTQL succeeds from its first episode",
                f"{int(ep['goal'].sum())}/{len(ep)} sessions reach the goal in episode 1",
                f"settling time (s): {fmt_times(first)}",
            )
        )
        n, s, ts = _reached(run)
        rows.append(
            (
                f"after {run.config['episodes']} episodes CTQL needs < 10 s (thesis: vs "
                "about 68 s in its first episode)",
                f"{n}/{s} greedy rollouts reach the goal; "
                f"{sum(t < 10 for t in ts)}/{s} in under 10 s",
                f"settling time (s): {fmt_times(ts)}",
            )
        )
    else:
        rows.append(("CTQL", "no run", ""))
    if fmt == "csv":
        return pd.DataFrame(rows, columns=["claim", "ours", "detail"]).to_csv(index=False)
    out = ["| thesis's claim | what we measured | detail |", "|---|---|---|"]
    out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(out) + "\n"
