#!/usr/bin/env python3
"""The result tables of docs/study-minigrid.md, from a study's runs directory.

    HIRE=target/release/hire python3 scripts/study-table.py docs/study-minigrid/runs [ENV ...]
    python3 scripts/study-table.py --reach 0.9 docs/study-minigrid/v3/runs [ENV ...]
    python3 scripts/study-table.py --stability docs/study-minigrid/suite10m/runs [ENV ...]

One markdown row per (env, candidate): seeds, final success per seed (summary.json), IQM success
and IQM return with the 95% bootstrap CI of the success over seeds, and the exploration
diagnostic of the last update (metrics.jsonl: distinct cells / states per episode, and rooms
entered where the runs log them), averaged
over seeds. The statistics are hire's own rliable implementation (`hire report --scores`, one
case per env, one task, 2,000 resamples, seed 0); this script only gathers and prints.

`--reach X` prints instead, per (env, candidate), the env steps at which each seed's success rate
over its last 100 episodes first reaches X (from metrics.jsonl, so to within the study's
thinning: every 8th update), or "—" where it never does: a measure of speed where the final
success of several candidates is at its ceiling.

`--stability` prints instead, per (env, candidate), what the final success hides: each seed's
mean success over the whole run (the mean of its logged success rates, evenly spaced in updates
however the file is thinned), its IQM with the 95% CI, and each seed's collapses, counted as
falls below 0.05 after a rise through 0.5 (success over the last 100 episodes, from the 100th
episode on).
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def last_record(path):
    last = None
    with open(path) as f:
        for line in f:
            if line.strip():
                last = line
    return json.loads(last) if last else {}


def aggregate(cases):
    """`hire report --scores` on {case: {name: [score per seed]}}: {case: {name: (iqm, lo, hi)}}."""
    doc = {"cases": {c: {"algorithms": {n: {"tasks": ["t"], "scores": [[x] for x in xs]}
                                        for n, xs in algos.items()}} for c, algos in cases.items()}}
    hire = os.environ.get("HIRE", "target/release/hire")
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp, "scores.json"), Path(tmp, "result.json")
        src.write_text(json.dumps(doc))
        subprocess.run([hire, "report", "--scores", str(src), "--out", str(out), "--reps", "2000"],
                       check=True, stdout=subprocess.DEVNULL)
        result = json.loads(out.read_text())["cases"]
    return {c: {n: (r["point"]["iqm"], *r["ci"]["2000"]["iqm"]) for n, r in algos.items()}
            for c, algos in result.items()}


def first_reach(path, level):
    """Env steps of the first record with >= 100 episodes and success_rate >= level, or None."""
    with open(path) as f:
        for line in f:
            r = json.loads(line) if line.strip() else {}
            if (r.get("episodes") or 0) >= 100 and (r.get("success_rate") or 0.0) >= level:
                return r["global_step"]
    return None


def candidates(runs, envs):
    """(env, [summary.json of each finished seed, by seed]) per candidate directory with any."""
    for env in envs:
        for cand in sorted(p for p in (runs / env).iterdir() if p.is_dir()):
            seeds = sorted(cand.glob("seed*/summary.json"), key=lambda p: int(p.parent.name[4:]))
            if seeds:
                yield env, seeds


def stability(path, high=0.5, low=0.05):
    """(mean success over the logged training records, collapses) of one run's metrics.jsonl."""
    rates, falls, up = [], 0, False
    with open(path) as f:
        for line in f:
            r = json.loads(line) if line.strip() else {}
            if r.get("phase", "train") != "train":
                continue
            s = r.get("success_rate") or 0.0
            rates.append(s)
            # A rate over fewer than 100 episodes is noise (one early success reads as 1.0).
            if (r.get("episodes") or 0) < 100:
                continue
            if not up and s >= high:
                up = True
            elif up and s < low:
                up, falls = False, falls + 1
    return (sum(rates) / len(rates) if rates else 0.0), falls


def stability_table(runs, envs):
    rows, means = [], {}
    for env, seeds in candidates(runs, envs):
        spec = json.load(open(seeds[0]))["spec"]
        per = [stability(s.parent / "metrics.jsonl") for s in seeds]
        means.setdefault(env, {})[spec] = [m for m, _ in per]
        rows.append((env, spec, per))
    agg = aggregate(means)
    print("| env | candidate | seeds | mean success over the run, per seed | IQM [95% CI] "
          "| collapses per seed (below 0.05 after 0.5) |")
    print("|---|---|---|---|---|---|")
    for env, spec, per in rows:
        iqm, lo, hi = agg[env][spec]
        print(f"| {env} | `{spec}` | {len(per)} | {' / '.join(f'{m:.2f}' for m, _ in per)} "
              f"| {iqm:.2f} [{lo:.2f}, {hi:.2f}] | {' / '.join(str(c) for _, c in per)} |")


def reach_table(runs, envs, level):
    print(f"| env | candidate | env steps to {level:g} success, per seed |")
    print("|---|---|---|")
    for env, seeds in candidates(runs, envs):
        spec = json.load(open(seeds[0]))["spec"]
        steps = [first_reach(s.parent / "metrics.jsonl", level) for s in seeds]
        cells = " / ".join("—" if x is None else f"{x / 1000:.0f}k" for x in steps)
        print(f"| {env} | `{spec}` | {cells} |")


def main():
    args = sys.argv[1:]
    level, stable = None, False
    if args[:1] == ["--reach"]:
        level, args = float(args[1]), args[2:]
    elif args[:1] == ["--stability"]:
        stable, args = True, args[1:]
    runs = Path(args[0])
    envs = args[1:] or sorted(p.name for p in runs.iterdir() if p.is_dir() and p.name != "logs")
    if stable:
        stability_table(runs, envs)
        return
    if level is not None:
        reach_table(runs, envs, level)
        return
    rows, success, returns = [], {}, {}
    for env, seeds in candidates(runs, envs):
        sums = [json.load(open(s)) for s in seeds]
        last = [last_record(s.parent / "metrics.jsonl") for s in seeds]
        key = (env, sums[0]["spec"])
        success.setdefault(env, {})[key[1]] = [s["success_rate"] for s in sums]
        returns.setdefault(env, {})[key[1]] = [s["return_mean"] for s in sums]
        cells = sum(r.get("explore_cells", 0.0) for r in last) / len(last)
        states = sum(r.get("explore_states", 0.0) for r in last) / len(last)
        # Rooms entered per episode: logged by runs since the metric was added.
        room_runs = [r["explore_rooms"] for r in last if r.get("explore_rooms") is not None]
        rooms = sum(room_runs) / len(room_runs) if room_runs else None
        rows.append((key, len(sums), cells, states, rooms, len(room_runs)))
    s_agg, r_agg = aggregate(success), aggregate(returns)
    with_rooms = any(row[4] is not None for row in rows)
    print("| env | candidate | seeds | success per seed | IQM success [95% CI] | IQM return "
          "| cells / states per episode (mean over seeds) |" + (" rooms per episode |" if with_rooms else ""))
    print("|---|---|---|---|---|---|---|" + ("---|" if with_rooms else ""))
    for (env, spec), n, cells, states, rooms, k in rows:
        iqm, lo, hi = s_agg[env][spec]
        per_seed = " / ".join(f"{x:.2f}" for x in success[env][spec])
        extra = ""
        if with_rooms:
            extra = " n/a |" if rooms is None else f" {rooms:.2f}{'' if k == n else f' ({k} of {n} seeds)'} |"
        print(f"| {env} | `{spec}` | {n} | {per_seed} | {iqm:.2f} [{lo:.2f}, {hi:.2f}] | "
              f"{r_agg[env][spec][0]:.3f} | {cells:.1f} / {states:.1f} |" + extra)


if __name__ == "__main__":
    main()
