"""The comparison and ablation scripts run end to end at a tiny scale (their tables are in the
README; the full runs take minutes to hours)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).parent.parent / "benchmarks"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, timeout=600, cwd=BENCHMARKS
    )


@pytest.mark.slow
def test_compare_geql_methods_print_a_table(tmp_path) -> None:
    done = _run(
        "compare_sb3.py", "--seeds", "2", "--tasks", "blackjack,nchain",
        "--methods", "geql default preset,geql paper preset", "--json", str(tmp_path / "r.json"),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    # --json: the rows the table printed, with their seeds' returns, for docs/data/.
    written = json.loads((tmp_path / "r.json").read_text())
    assert [(r["task"], r["method"]) for r in written["results"]] == [
        (task, method)
        for task in ("Blackjack", "n-Chain")
        for method in ("geql default preset", "geql paper preset")
    ]
    paper = written["results"][1]
    assert paper["greedy_return"]["mean"] == pytest.approx(-0.1829, abs=1e-4)
    assert paper["seeds"] == [0, 1] and len(paper["returns"]) == 2 and paper["digits"] == 4
    assert [t["task"] for t in written["tests"]] == ["Blackjack", "n-Chain"]
    rows = [line for line in done.stdout.splitlines() if line.startswith("| Blackjack |")]
    assert len(rows) == 2 and "geql paper preset | -0.1829" in rows[1]
    assert "| training wall time | training CPU time |" in done.stdout
    cpu = rows[0].strip("|").split("|")[4].strip()
    assert cpu.endswith(" s") and float(cpu[:-2]) >= 0, rows[0]
    # The Welch test of the first method against the other, per task, after the table.
    tests = [line for line in done.stdout.splitlines() if "Welch p = " in line]
    assert [line.split(":")[0] for line in tests] == ["Blackjack", "n-Chain"], done.stdout
    # It reads the table's own numbers: the first method's mean as its row prints it.
    mean = float(rows[0].strip("|").split("|")[2].split("±")[0])
    assert tests[0].startswith("Blackjack: geql default preset "), tests[0]
    first = float(tests[0].split("preset ", 1)[1].split(" ", 1)[0])
    assert abs(first - mean) < 1e-4, (tests[0], rows[0])
    assert "vs geql paper preset -0.1829" in tests[0]
    assert 0 <= float(tests[0].rsplit("= ", 1)[1]) <= 1, tests[0]


@pytest.mark.slow
def test_compare_uniform_random_is_the_floor_row() -> None:
    done = _run(
        "compare_sb3.py", "--seeds", "2", "--tasks", "blackjack,nchain",
        "--methods", "uniform random",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = {
        line.split("|")[1].strip(): line.strip("|").split("|")
        for line in done.stdout.splitlines()
        if "| uniform random |" in line
    }
    assert set(rows) == {"Blackjack", "n-Chain"}, done.stdout
    # The random policy's return: a coin flip per decision is far below always-stick (-0.1829)
    # on Blackjack (about -0.37), and earns n-Chain's small rewards on every seed.
    blackjack = float(rows["Blackjack"][2].split("±")[0])
    assert -0.45 < blackjack < -0.30, rows["Blackjack"]
    assert float(rows["n-Chain"][2].split("±")[0]) > 0, rows["n-Chain"]
    # Every step of the budget is taken: steps per second of a positive wall time.
    assert float(rows["n-Chain"][5].replace(",", "")) > 0, rows["n-Chain"]


@pytest.mark.slow
def test_compare_refuses_unknown_names_before_running() -> None:
    done = _run("compare_sb3.py", "--json", "no-such-folder/r.json", "--seeds", "1")
    assert done.returncode == 2 and "--json" in done.stderr, done.stderr
    done = _run("compare_sb3.py", "--tasks", "pong")
    assert done.returncode == 2 and "unknown tasks ['pong']" in done.stderr
    done = _run("compare_sb3.py", "--seeds", "0")
    assert done.returncode == 2 and "must be >= 1, got 0" in done.stderr
    done = _run("compare_sb3.py", "--first-seed", "-1")
    assert done.returncode == 2 and "must be >= 0, got -1" in done.stderr


@pytest.mark.slow
def test_compare_settings_reach_the_geql_methods_and_are_checked_first() -> None:
    common = ("compare_sb3.py", "--seeds", "1", "--tasks", "blackjack",
              "--methods", "geql default preset")  # fmt: skip
    plain = _run(*common)
    # The paper's decaying step size on top of the default preset: a different run.
    varied = _run(*common, "--settings", '{"alpha_decay": 0.04}')
    shorter = _run(*common, "--budget", "300")
    for done in (plain, varied, shorter):
        assert done.returncode == 0, done.stderr
    assert "geql settings over each preset: {'alpha_decay': 0.04}" in varied.stdout
    row = lambda out: [ln for ln in out.splitlines() if ln.startswith("| Blackjack |")]  # noqa: E731
    assert len(row(plain.stdout)) == 1
    assert row(plain.stdout) != row(varied.stdout) and row(plain.stdout) != row(shorter.stdout)
    for bad, message in (
        ('{"advantage_learning": 1.5}', "advantage_learning must be in [0, 1)"),
        ('{"nope": 1}', "unknown hyperparameter(s) ['nope']"),
        ("[1]", "expected a JSON object"),
    ):
        done = _run(*common, "--settings", bad)
        assert done.returncode == 2 and message in done.stderr, done.stderr
        assert "| Blackjack |" not in done.stdout
    done = _run(*common, "--budget", "0")
    assert done.returncode == 2 and "must be >= 1, got 0" in done.stderr


@pytest.mark.slow
def test_compare_with_stable_baselines3_and_gbrl() -> None:
    pytest.importorskip("stable_baselines3", reason="the [compare] extra is not installed")
    pytest.importorskip("gbrl", reason="the [compare] extra is not installed")
    done = _run(
        "compare_sb3.py", "--seeds", "1", "--tasks", "nchain", "--methods", "sb3 dqn,gbrl ppo"
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "| n-Chain | sb3 dqn |" in done.stdout and "| n-Chain | gbrl ppo |" in done.stdout


@pytest.mark.slow
def test_ablation_runs_one_variant() -> None:
    done = _run(
        "ablation_defaults.py", "--seeds", "2", "--blackjack-seeds", "2", "--variants", "paper"
    )
    assert done.returncode == 0, done.stderr
    assert "| paper |" in done.stdout


@pytest.mark.slow
def test_visual_grid_ablation_runs_one_variant() -> None:
    done = _run("ablation_visual_grid.py", "--seeds", "1", "--episodes", "2", "--variants", "geql")
    assert done.returncode == 0, done.stderr
    assert "| geql |" in done.stdout
    done = _run("ablation_visual_grid.py", "--variants", "nope")
    assert done.returncode == 2 and "unknown variants ['nope']" in done.stderr


# The scripts behind docs/benchmarks/performance.md's and docs/voxel.md's tables (docs/data/).
TABLE_SCRIPTS = [
    ["bench_trees.py"],
    ["bench_histogram.py"],
    ["bench_minatar.py"],
    ["bench_render.py"],
    ["bench_voxel_world.py"],
    ["bench_visual_learning.py", "--tasks", "hill"],
    ["bench_versions.py", "--ref", "HEAD"],
    ["sparse_suite.py"],
    ["sparse_ablation.py"],
]


@pytest.mark.parametrize("script", TABLE_SCRIPTS, ids=lambda s: s[0])
def test_table_scripts_refuse_an_unwritable_json_path_before_any_work(script, tmp_path) -> None:
    path = tmp_path / "no-such-folder" / "t.json"
    done = _run(*script, "--json", str(path))
    assert done.returncode == 2, done.stderr
    assert "error: cannot write --json" in done.stderr and done.stdout == ""


def test_visual_learning_json_takes_one_tasks_table() -> None:
    done = _run("bench_visual_learning.py", "--json", "t.json")
    assert done.returncode == 2 and "give one task" in done.stderr and done.stdout == ""


def test_version_comparison_refuses_bad_input_before_any_work() -> None:
    done = _run("bench_versions.py", "--ref", "no-such-revision")
    assert done.returncode == 2 and "is not a commit" in done.stderr
    done = _run("bench_versions.py", "--ref", "HEAD", "--task", "CartPol-v1")
    assert done.returncode == 2 and "not a registered Gymnasium id" in done.stderr


@pytest.mark.slow
def test_version_comparison_of_a_revision_with_itself_trains_the_same_model() -> None:
    if subprocess.run(["git", "-C", str(BENCHMARKS), "rev-parse"], capture_output=True).returncode:
        pytest.skip("not a git checkout")
    done = _run("bench_versions.py", "--ref", "HEAD", "--budget", "300", "--pairs", "2")
    assert done.returncode == 0, done.stderr
    assert "| 2 | 1 |" in done.stdout, done.stdout  # both pairs ran
    edited = subprocess.run(
        ["git", "-C", str(BENCHMARKS), "status", "--porcelain", "--", "../src"],
        capture_output=True, text=True,
    ).stdout  # fmt: skip
    if not edited:  # a clean checkout (CI): HEAD is this code, so the models are the same
        # The summary row's last cell: the pairs whose two models were the same.
        assert done.stdout.rstrip().endswith("| 2 of 2 |"), done.stdout


@pytest.mark.slow
def test_blackjack_regret_splits_the_gap() -> None:
    done = _run("blackjack_regret.py", "--seeds", "2", "--episodes", "30")
    assert done.returncode == 0, done.stderr
    head, *rows = [line for line in done.stdout.splitlines() if line.strip()]
    assert "add up to each seed's gap within" in head
    shares = [row for row in rows if row.startswith("| ") and row.endswith("% |")]
    assert len(shares) == 5, done.stdout
    total = sum(float(row.rsplit("|", 2)[1].strip(" %")) for row in shares)
    assert 95 <= total <= 105, done.stdout  # the five kinds are the whole gap (shares rounded)
    done = _run("blackjack_regret.py", "--preset", "nope")
    assert done.returncode == 2 and "unknown preset 'nope'" in done.stderr


def test_value_horizon_prints_refreshes_bound_and_values() -> None:
    done = _run("value_horizon.py", "--tasks", "cartpole", "--seeds", "1", "--budgets", "700,1400")
    assert done.returncode == 0, done.stderr
    rows = [line.strip("|").split("|") for line in done.stdout.splitlines()]
    rows = [[c.strip() for c in row] for row in rows if row[0].strip() == "CartPole-v1"]
    assert [row[1] for row in rows] == ["700", "1,400"]
    refreshes = [int(row[2]) for row in rows]
    assert 0 < refreshes[0] < refreshes[1], rows
    for row, k in zip(rows, refreshes, strict=True):
        assert float(row[3]) == round((1 - 0.99 ** (k + 1)) / 0.01, 1), row
    # The model's belief at the start state is near its horizon's bound (CartPole pays 1 a
    # step), far below what the greedy policy is worth once it balances.
    assert all(float(row[4]) < float(row[3]) + 2.0 for row in rows), rows
    # The greedy return, and the belief before a failure ("" if every episode hit the limit).
    for row in rows:
        assert 8 <= float(row[6].split(" ± ")[0]) <= 500, row
        assert row[7] == "" or abs(float(row[7])) < 100, row
        share, seeds = row[8].split(" (")
        assert 0.5 <= float(share) <= 1.0 and seeds in ("0 of 1)", "1 of 1)"), row


@pytest.mark.slow
def test_value_horizon_refuses_bad_input_before_training() -> None:
    for args, message in (
        (("--budgets", "2000,1000"), "budgets must increase"),
        (("--settings", '{"n_stepp": 2}'), "unknown hyperparameter"),
        (("--settings", "[1]"), "expected a JSON object"),
        (("--tasks", "pong"), "unknown tasks"),
    ):
        done = _run("value_horizon.py", *args)
        assert done.returncode == 2 and message in done.stderr, (args, done.stderr)


@pytest.mark.slow
def test_keep_best_prints_the_final_and_the_kept_policy() -> None:
    done = _run("keep_best.py", "--seeds", "1", "--budget", "2000", "--eval-every", "1000")
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ")]
    final = next(r for r in rows if r.startswith("| final, after 2,000 steps |"))
    kept = next(r for r in rows if r.startswith("| best kept by EvalCallback |"))
    selected = next(r for r in rows if r.startswith("| selected by the training returns"))
    for row in (final, kept, selected):
        assert 8 <= float(row.split("|")[2].split("±")[0]) <= 500, row
    assert int(kept.split("|")[3].strip().replace(",", "")) >= 1000, kept  # found at
    assert "evaluation env steps per seed:" in done.stdout
    for args, message in (
        (("--budget", "100", "--eval-every", "1000"), "past --budget"),
        (("--preset", "nope"), "invalid choice: 'nope'"),
        (("--seeds", "0"), "must be >= 1"),
    ):
        done = _run("keep_best.py", *args)
        assert done.returncode == 2 and message in done.stderr, (args, done.stderr)


@pytest.mark.slow
def test_segment_ablation_prints_a_row_per_setting_and_refuses_bad_segments() -> None:
    done = _run("ablation_segments.py", "--seeds", "2", "--budget", "1500", "--segments", "300,0")
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ") and " s |" in line]
    assert [row.split("|")[1].strip() for row in rows] == [
        "booster, `segment_steps=300`",
        "booster, `segment_steps=0`",
        "tabular Q-learning (it learns at every step)",
    ], done.stdout
    assert all(" of 2 |" in row for row in rows)
    for bad in ("5,x", "-5", ""):
        done = _run("ablation_segments.py", "--segments", bad)
        assert done.returncode == 2 and "--segments" in done.stderr


@pytest.mark.slow
def test_selection_ablation_pairs_the_final_and_the_selected_policy() -> None:
    done = _run("ablation_selection.py", "--seeds", "2", "--tasks", "blackjack,nchain",
                "--settings", '[{}, {"preset": "geql-long-horizon"}]',
                "--selection-steps", "100")  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = [
        line for line in done.stdout.splitlines() if line.startswith("| ") and " of 2 |" in line
    ]
    assert [tuple(cell.strip() for cell in row.split("|")[1:3]) for row in rows] == [
        ("Blackjack", "defaults"),
        ("Blackjack", '{"preset": "geql-long-horizon"}'),
        ("n-Chain", "defaults"),
        ("n-Chain", '{"preset": "geql-long-horizon"}'),
    ], done.stdout
    # A budget of its own: a shorter run, a different Blackjack row, said in the header.
    common = ("ablation_selection.py", "--seeds", "2", "--tasks", "blackjack")
    plain, short = _run(*common), _run(*common, "--budget", "300")
    assert plain.returncode == 0 and short.returncode == 0, short.stderr
    assert short.stdout.startswith("300 env steps per task; seeds 0-1"), short.stdout
    assert plain.stdout.startswith("seeds 0-1"), plain.stdout
    row = lambda out: [ln for ln in out.splitlines() if ln.startswith("| Blackjack | defaults |")]  # noqa: E731
    assert len(row(short.stdout)) == 1 and row(short.stdout) != row(plain.stdout)
    for args, message in (
        (("--settings", "x"), "not JSON"),
        (("--settings", "[1]"), "a JSON object or a non-empty list"),
        (("--settings", '{"selection_steps": -1}'), "selection_steps"),
        (("--tasks", "nope"), "unknown tasks ['nope']"),
        (("--selection-z", "-1"), "--selection-z must be in [0, 100]"),
        (("--seeds", "0"), "must be >= 1"),
        (("--budget", "0"), "must be >= 1"),
    ):
        done = _run("ablation_selection.py", *args)
        assert done.returncode == 2 and message in done.stderr, (args, done.stderr)


def test_sparse_ablation_writes_a_row_per_setting_and_refuses_bad_input(tmp_path) -> None:
    path = tmp_path / "ablation.json"
    args = ["sparse_ablation.py", "--task", "frozenlake-4x4", "--seeds", "2", "--workers", "1"]
    args += ["--variants", "defaults,double_q=True", "--budget-scale", "0.02"]
    done = _run(*args, "--eval-episodes", "3", "--json", str(path))
    assert done.returncode == 0, done.stderr
    rows = json.loads(path.read_text())["rows"]
    assert [r[0] for r in rows] == ["uniform random policy", "defaults", "double_q=True"]
    assert rows[1][2].endswith("of 2")
    for bad, says in ((["--variants", "defults"], "unknown variants ['defults']"),
                      (["--seeds", "0"], "--seeds: must be >= 1")):  # fmt: skip
        done = _run("sparse_ablation.py", *bad)
        assert done.returncode == 2 and says in done.stderr and done.stdout == ""
