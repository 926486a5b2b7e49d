"""What the OP3's own sensors show when it touches a wall: can a sensor-only detector tell "at a wall" apart?

Reset-free training would be helped by a scripted reaction to pushing against a wall (end the episode, back off,
turn), but only if "pushing a wall" can be read from the sensors a real OP3 has (joint encoders, IMU). This
analysis answers that from records every court evaluation already keeps, so nothing is re-simulated: the
simulator's ground-truth wall contact per step (``RUN/eval/*.trajectories.json``) beside the observation the
policy got at that step (``RUN/eval_episodes/*.npz``: the newest entry of each sensor history).

It also reports, per span of env steps, how the run's *training* episodes (with exploration noise) went: how
many ended in a fall, how many touched a wall, the paid speed estimate against the true speed, falls per minute
(``RUN/episodes/*.npz``; the simulator's ground truth is kept in each episode's info beside what training used).

For each candidate signal it reports how often it fires on steps in contact with a wall when its threshold is
set to fire on only 1 % (or 5 %) of the steps clear of any wall — a detector is only useful if that detection rate
is high — and how wall contact comes: as long pushes or as brief taps (contact bouts, in control steps).

Usage::

    python benchmarks/wall_signals.py --run-dir runs/g995/seed-0 --checkpoints 100000: --out docs/wall_signals
    python benchmarks/wall_signals.py --run-dir runs/g995/seed-0 --training 25000   # training episodes per 25k

(``--checkpoints LO:HI`` keeps the evaluations of checkpoints with LO <= env steps < HI; either end may be empty.)
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from wildwalk.eval.curves import smooth
from wildwalk.eval.metrics import read_trajectories, training_episode_truths
from wildwalk.robot.base import JOINT_NAMES
from wildwalk.task.history import newest_entries

HISTORY_LENGTH = 5
CLEAR_S = 2.0  # a step is "clear of walls" when no wall contact happened within this long before or after it
ARM = [JOINT_NAMES.index(n) for n in ("l_sho_pitch", "l_sho_roll", "l_el", "r_sho_pitch", "r_sho_roll", "r_el")]
LEG = [i for i, n in enumerate(JOINT_NAMES) if n[:2] in ("l_", "r_") and i not in ARM]
FALSE_ALARM_RATES = (0.01, 0.05)


def paired_episodes(run_dir: Path, lo: float, hi: float):
    """(sensor histories (T+1, P), wall contact (T,), fell) of every nominal evaluation episode with both records."""
    stored = defaultdict(list)  # checkpoint -> episodes in the order they were written
    for path in sorted((run_dir / "eval_episodes").glob("*.npz")):
        with np.load(path) as data:
            info = json.loads(bytes(data["info"]).decode())
            stored[info.get("checkpoint")].append(data["obs.proprio"].copy())
    used = defaultdict(int)  # checkpoint -> stored episodes already paired (records and files are both in time order)
    for path in sorted((run_dir / "eval").glob("*.trajectories.json")):  # names carry the time: chronological
        record, trajectories = read_trajectories(path)
        lengths = [len(t.wall_contact) for t in trajectories]
        candidates = stored.get(record["checkpoint"], [])
        # The same checkpoint may have been evaluated more than once (in any context): the first run of not yet
        # paired episodes whose lengths match is this record's, and is then used up.
        for start in range(used[record["checkpoint"]], len(candidates) - len(lengths) + 1):
            block = candidates[start:start + len(lengths)]
            if [len(p) - 1 for p in block] == lengths:
                used[record["checkpoint"]] = start + len(lengths)
                if record.get("context") == "nominal" and lo <= (record.get("env_steps") or 0) < hi:
                    for proprio, trajectory in zip(block, trajectories):
                        yield proprio, np.asarray(trajectory.wall_contact, bool), bool(trajectory.fell)
                break


def step_signals(proprio: np.ndarray) -> dict[str, np.ndarray]:
    """Per step (T,) candidate signals, each from what the robot itself measured at that step."""
    newest = {name: newest_entries(proprio, HISTORY_LENGTH, name)
              for name in ("joint_pos", "command", "accel", "gyro", "velocity")}
    jerk = np.linalg.norm(np.diff(newest["accel"], axis=0), axis=1)
    newest = {name: x[1:] for name, x in newest.items()}  # the observation after each step
    error = np.abs(newest["command"] - newest["joint_pos"])
    accel = newest["accel"]
    return {
        "arm tracking error, max over joints (rad)": error[:, ARM].max(axis=1),
        "leg tracking error, max over joints (rad)": error[:, LEG].max(axis=1),
        "backward specific force, -accel x (m/s^2)": -accel[:, 0],
        "backward specific force, 0.5 s mean (m/s^2)": -smooth(accel[:, 0], 10),
        "accelerometer change per step (m/s^2)": jerk,
        "roll-pitch rate (rad/s)": np.linalg.norm(newest["gyro"][:, :2], axis=1),
        "no-slip forward speed estimate (m/s)": newest["velocity"][:, 0],
    }


def _near(mask: np.ndarray, k: int) -> np.ndarray:
    """True where ``mask`` holds within ``k`` steps either side."""
    c = np.concatenate([[0], np.cumsum(mask)])
    i = np.arange(len(mask))
    return c[np.minimum(len(mask), i + k + 1)] - c[np.maximum(0, i - k)] > 0


def analyse(episodes) -> dict:
    signals, contact, clear, bouts = defaultdict(list), [], [], []
    n_episodes = falls = 0
    k = int(round(CLEAR_S / 0.05))
    for proprio, wall, fell in episodes:
        n_episodes += 1
        falls += fell
        for name, x in step_signals(proprio).items():
            signals[name].append(x)
        contact.append(wall)
        clear.append(~_near(wall, k))
        edges = np.diff(np.concatenate([[0], wall.astype(int), [0]]))
        bouts.extend((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).tolist())
    if not n_episodes:
        raise SystemExit("no nominal evaluation episode with both its trajectory and its stored observations")
    contact, clear = np.concatenate(contact), np.concatenate(clear)
    rows = {}
    for name, parts in signals.items():
        x = np.concatenate(parts)
        row = {"clear_median": float(np.median(x[clear])), "contact_median": float(np.median(x[contact]))}
        for rate in FALSE_ALARM_RATES:
            threshold = float(np.quantile(x[clear], 1.0 - rate))
            row[f"detects_at_{rate:g}_false_alarms"] = float(np.mean(x[contact] > threshold))
        rows[name] = row
    bouts = np.asarray(bouts)
    return {
        "episodes": n_episodes, "falls": int(falls), "steps": int(len(contact)),
        "contact_steps": int(contact.sum()), "clear_steps": int(clear.sum()),
        "contact_bouts": int(len(bouts)),
        "contact_bout_steps_median": float(np.median(bouts)) if len(bouts) else None,
        "contact_bouts_longer_than_0.5_s": float(np.mean(bouts > 10)) if len(bouts) else None,
        "signals": rows,
    }


def training_phases(run_dir: Path, span: int) -> list[dict]:
    """The run's training episodes grouped by the policy version (SGD steps ≈ env steps at ratio 1) in ``span``s."""
    rows = [(e.policy_version, e.steps, e.wall_share > 0, e.paid_speed, e.true_speed, e.terminated)
            for e in training_episode_truths(run_dir)]
    if not rows:
        raise SystemExit(f"{run_dir}/episodes holds no simulated training episode")
    r = np.asarray(rows, dtype=float)
    out = []
    for lo in range(0, int(r[:, 0].max()) + 1, span):
        s = r[(r[:, 0] >= lo) & (r[:, 0] < lo + span)]
        if not len(s):
            continue
        steps = s[:, 1]
        out.append({"from": lo, "to": lo + span, "episodes": len(s), "steps_mean": float(steps.mean()),
                    "ended_in_fall": float(s[:, 5].mean()), "touched_wall": float(s[:, 2].mean()),
                    "paid_speed": float(np.average(s[:, 3], weights=steps)),
                    "true_speed": float(np.average(s[:, 4], weights=steps)),
                    "falls_per_min": float(s[:, 5].sum() / (steps.sum() * 0.05 / 60))})
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run-dir", action="append", required=True, type=Path, help="a run directory (repeatable)")
    parser.add_argument("--checkpoints", default=":", help="LO:HI env steps of the checkpoints to include")
    parser.add_argument("--out", type=Path, help="write PREFIX.json")
    parser.add_argument("--training", type=int, metavar="SPAN",
                        help="instead: the training episodes of each run, per SPAN env steps")
    args = parser.parse_args(argv)
    if args.training:
        for run in args.run_dir:
            print(run)
            for p in training_phases(run, args.training):
                print(f"  {p['from'] / 1e3:4.0f}k-{p['to'] / 1e3:.0f}k  {p['episodes']:4d} episodes of "
                      f"{p['steps_mean']:4.0f} steps: {p['ended_in_fall']:.0%} fell, {p['touched_wall']:.0%} touched "
                      f"a wall, {p['falls_per_min']:4.1f} falls/min; speed paid {p['paid_speed']:.3f}, "
                      f"true {p['true_speed']:.3f} m/s")
        return 0
    lo_s, _, hi_s = args.checkpoints.partition(":")
    lo, hi = float(lo_s or 0), float(hi_s or "inf")
    result = analyse(e for run in args.run_dir for e in paired_episodes(run, lo, hi))
    result.update(runs=[str(r) for r in args.run_dir], checkpoints=args.checkpoints,
                  command="python " + " ".join([Path(sys.argv[0]).as_posix(), *(argv or sys.argv[1:])]))
    print(f"{result['episodes']} episodes, {result['steps']} steps: {result['contact_steps']} touching a wall, "
          f"{result['clear_steps']} clear of walls (±{CLEAR_S:g} s); {result['contact_bouts']} contact bouts, "
          f"median {result['contact_bout_steps_median']} steps")
    print(f"{'signal':48s} {'clear':>8s} {'contact':>8s}  detects at 1% / 5% false alarms")
    for name, row in result["signals"].items():
        print(f"{name:48s} {row['clear_median']:8.3f} {row['contact_median']:8.3f}  "
              f"{row['detects_at_0.01_false_alarms']:.2f} / {row['detects_at_0.05_false_alarms']:.2f}")
    if args.out:
        args.out.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
