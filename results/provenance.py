"""The provenance of a study's committed runs, from their run.json files, as Markdown.

    python results/provenance.py DIR [--title TITLE] [--note TEXT] [--wall FILE]

One line per run directory under DIR: its folder, the command that trained it, the commit it
started from, start and end (UTC), wall time and what trained it; then each distinct machine
and set of package versions the runs record.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def render(root: Path, title: str, note: str | None = None, wall: str | None = None) -> str:
    runs = sorted(p.parent for p in root.rglob("run.json"))
    if not runs:
        raise SystemExit(f"{root}: no run.json")
    lines = [f"# Provenance of {title}", ""]
    if note:
        lines += [note, ""]
    if wall:
        lines += [f"Wall time of the reproduction script: {wall}", ""]
    seen: list[str] = []
    for run in runs:
        rec = json.loads((run / "run.json").read_text())
        cmd = " ".join(rec.get("command") or ["?"])
        lines.append(
            f"- `{run.relative_to(root)}`: `{cmd}`; commit {str(rec.get('git_commit'))[:12]}; "
            f"{rec.get('started', '?')} to {rec.get('finished', '?')}, "
            f"{rec.get('wall_seconds', 0):.0f} s wall; trained by {rec.get('trainer', '?')}"
        )
        m, v = rec.get("machine", {}), rec.get("versions", {})
        env = (f"{m.get('cpu', '?')}, {m.get('cpu_count', '?')} cores, {m.get('platform', '?')}; "
               + ", ".join(f"{k} {x}" for k, x in v.items() if x))  # fmt: skip
        if env not in seen:
            seen.append(env)
    lines += ["", *(f"machine and versions: {e}" for e in seen)]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--title", default=None)
    ap.add_argument("--note", default=None)
    ap.add_argument("--wall", type=Path, default=None, help="a file with the script's wall time")
    a = ap.parse_args(argv)
    wall = a.wall.read_text().strip() if a.wall and a.wall.exists() else None
    print(render(a.root, a.title or str(a.root), a.note, wall), end="")


if __name__ == "__main__":
    main()
