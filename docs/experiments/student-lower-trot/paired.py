"""The study's paired numbers, from its JSONs (run from this folder):

    python paired.py validation_train-medium.json student_test-medium.json ../trot-height/leaderboard_test-medium.json \
        student_test-easy.json ../trot-height/leaderboard_test-easy.json

(the validation JSON, then pairs of a test JSON of the retrained student and the leaderboard JSON of
the same suite).

Counts with Wilson 95% intervals; lap differences on the courses both agents finished, with a
normal 95% interval of their mean.
"""

import json
import math
import statistics
import sys


def records(agent: dict) -> dict:
    return {r["course"]["index"]: r for r in agent["records"]}


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    p = k / n
    d = 1 + z * z / n
    c = p + z * z / (2 * n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (c - h) / d, (c + h) / d


def counts(recs: dict) -> str:
    done = sum(r["finished"] for r in recs.values())
    clean = sum(r["finished"] and r["cones_hit"] == 0 for r in recs.values())
    falls = sum(r["fell"] for r in recs.values())
    lo, hi = wilson(done, len(recs))
    laps = [r["lap_time"] for r in recs.values() if r["finished"]]
    return f"finished {done} ({lo:.0%}-{hi:.0%}), clean {clean}, falls {falls}, mean lap {statistics.mean(laps):.1f} s"


def paired(a: dict, b: dict) -> str:
    both = [i for i in a if a[i]["finished"] and b.get(i, {}).get("finished")]
    diff = [a[i]["lap_time"] - b[i]["lap_time"] for i in both]
    mean, se = statistics.mean(diff), statistics.stdev(diff) / math.sqrt(len(diff))
    ratio = statistics.mean(a[i]["lap_time"] for i in both) / statistics.mean(b[i]["lap_time"] for i in both)
    return f"{mean:+.2f} s ({mean - 1.96 * se:+.2f} to {mean + 1.96 * se:+.2f}), x{ratio:.3f}, on {len(both)} courses"


def main() -> None:
    validation = json.load(open(sys.argv[1]))
    shipped, new = (records(a) for a in validation["agents"])
    print("train-medium, shipped:", counts(shipped))
    print("train-medium, retrained:", counts(new))
    print("train-medium, retrained - shipped:", paired(new, shipped))
    for test_path, board_path in zip(sys.argv[2::2], sys.argv[3::2]):
        test_json = json.load(open(test_path))
        suite, test = test_json["suite"], records(test_json["agents"][0])
        board = {a["agent"]: records(a) for a in json.load(open(board_path))["agents"]}
        shipped = board["dagger-depth-medium"]
        print(f"{suite}, shipped:", counts(shipped), "| vs expert", paired(shipped, board["expert"]))
        print(f"{suite}, retrained:", counts(test), "| vs expert", paired(test, board["expert"]))
        print(f"{suite}, retrained - shipped:", paired(test, shipped))


if __name__ == "__main__":
    main()
