"""End-to-end tests of ``geql train`` and ``geql evaluate`` through the real console entry point."""

from __future__ import annotations

import inspect
import subprocess
import sys

import numpy as np
import pytest

import geql
from geql.cli import main


def _geql(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "geql", *args], capture_output=True, text=True, timeout=300
    )


def test_train_on_an_env_without_a_time_limit_finishes() -> None:
    # CliffWalking-v1 has no time limit: its first episode, learned in segments, ends when the
    # goal is found; the greedy evaluation is cut if the policy loops.
    done = _geql("train", "CliffWalking-v1", "--steps", "2000", "--set", "segment_steps=500",
                 "--eval", "1")  # fmt: skip
    assert done.returncode == 0, done.stderr
    # After 2,000 steps this seed's greedy policy walks into a wall: the one episode is cut.
    assert "greedy policy return   -100000.0000" in done.stdout
    assert "(1 episode; 1 cut unfinished at 100,000 steps, their returns so far)" in done.stdout


def test_train_save_and_evaluate_through_the_console(tmp_path) -> None:
    model = tmp_path / "agent.npz"
    trained = _geql(
        "train",
        "blackjack",
        "-a",
        "booster",
        "-e",
        "iauu",
        "-n",
        "60",
        "--set",
        "window=5",
        "--eval",
        "200",
        "--save",
        str(model),
    )
    assert trained.returncode == 0, trained.stderr
    assert "agent booster-iauu" in trained.stdout and "greedy policy return" in trained.stdout
    assert model.exists()
    evaluated = _geql("evaluate", str(model), "blackjack", "-n", "100")
    assert evaluated.returncode == 0, evaluated.stderr
    assert "trained 60 episodes" in evaluated.stdout
    # Without ENV: the env the file records, the same greedy play.
    recorded = _geql("evaluate", str(model), "-n", "100")
    assert recorded.returncode == 0, recorded.stderr
    assert recorded.stdout == evaluated.stdout and "env geql/Blackjack-v0" in recorded.stdout


def test_train_prints_the_same_summary_for_the_same_seed(capsys) -> None:
    outputs = []
    for _ in range(2):
        assert main(["train", "nchain", "-a", "tabular", "-e", "uniform", "-n", "3"]) == 0
        out = capsys.readouterr().out
        outputs.append([line for line in out.splitlines() if "return" in line])
    assert outputs[0] == outputs[1] and outputs[0]


@pytest.mark.parametrize(
    "args,message",
    [
        (["train", "no-such-env"], "unknown environment 'no-such-env'"),
        (["train", "Pendulum-v1"], "Discrete action space"),
        (["train", "blackjack", "--set", "rho"], "KEY=VALUE"),
        (["train", "blackjack", "--set", "alpha=0.1"], "unknown hyperparameter"),
        (["evaluate", "missing.npz", "blackjack"], "does not exist"),
        (["train", "nchain", "--save", "no/such/folder/a.npz"], "folder does not exist"),
    ],
)
def test_user_errors_are_one_line_with_exit_code_2(args, message, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = _geql(*args)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_corrupt_model_file_is_refused_and_kept(tmp_path) -> None:
    model = tmp_path / "agent.npz"
    model.write_bytes(b"PK\x03\x04 truncated")
    result = _geql("evaluate", str(model), "blackjack")
    assert result.returncode == 2 and "corrupt" in result.stderr
    assert model.read_bytes() == b"PK\x03\x04 truncated"


def test_train_explores_as_make_agent_does_by_default(capsys) -> None:
    """`geql train ENV` and `make_agent(env)` pick the same explorer: the one the defaults were
    measured with (epsilon-uniform; IAUU is worse on CartPole, Acrobot and Blackjack)."""
    default = inspect.signature(geql.make_agent).parameters["exploration"].default
    assert main(["train", "nchain", "-n", "2"]) == 0
    assert f"agent booster-{default}" in capsys.readouterr().out and default == "uniform"


def test_train_on_a_budget_of_env_steps(capsys) -> None:
    assert main(["train", "nchain", "--steps", "2500"]) == 0  # n-Chain: episodes of 1,000 steps
    assert "episodes 3  steps 3000" in capsys.readouterr().out


def test_help_lists_every_command() -> None:
    result = _geql("--help")
    for command in ("train", "evaluate", "run", "report", "reproduce", "list", "render", "play"):
        assert command in result.stdout


def test_train_with_the_visual_featurizer(capsys) -> None:
    args = [
        "train",
        "visual-grid",
        "--featurizer",
        "visual",
        "-a",
        "booster",
        "-e",
        "iauu",
        "-n",
        "2",
        "--set",
        "vision_frames=24",
        "--set",
        "vision_every=4",
        "--set",
        "collapser_samples=50",
    ]
    assert main(args) == 0
    assert "agent booster-iauu" in capsys.readouterr().out


def test_play_records_a_saved_visual_agent(tmp_path) -> None:
    import gymnasium as gym

    import geql

    env = gym.make("geql/VisualGridWorld-v0", width=96, height=72)
    # SIFT: on frames this small ORB finds a handful of key points, too few for the codebook.
    agent = geql.make_agent(
        env, "booster", "uniform", featurizer="visual", seed=0, vision_frames=24, vision_every=4,
        vision_detector="sift",
    )  # fmt: skip
    agent.learn(2)
    model = tmp_path / "grid.npz"
    agent.save(model)
    gif = tmp_path / "grid.gif"
    args = [
        "play",
        "visual-grid",
        "--agent",
        str(model),
        "--episodes",
        "1",
        "--record",
        str(gif),
        "--width",
        "96",
        "--height",
        "72",
    ]
    assert main(args) == 0
    assert gif.stat().st_size > 0
    # The agent sees its 96 x 72 frames; only the recording is shrunk.
    small = tmp_path / "small.gif"
    assert main([*args[:-5], str(small), *args[-4:], "--video-scale", "0.5"]) == 0
    import imageio.v3 as iio

    full, half = iio.imread(gif, index=0), iio.imread(small, index=0)
    assert half.shape[:2] == (full.shape[0] // 2, full.shape[1] // 2)


def test_cli_keeps_the_best_evaluation_and_refuses_bad_input_first(tmp_path) -> None:
    best = tmp_path / "best.npz"
    trained = _geql(
        "train", "CartPole-v1", "--steps", "3000", "--seed", "1",
        "--eval-every", "1000", "--save-best", str(best),
    )  # fmt: skip
    assert trained.returncode == 0, trained.stderr
    line = next(x for x in trained.stdout.splitlines() if x.startswith("best greedy return"))
    assert "of 3 evaluations, 10 episodes each; saved to" in line, line
    mean = float(line.split()[3])
    # The evaluations play from seed + 20,000: `geql evaluate` on the same seed replays the best.
    replay = _geql("evaluate", str(best), "-n", "10", "--seed", "20001")
    assert replay.returncode == 0, replay.stderr
    assert f"greedy policy return   {mean:.4f}" in replay.stdout, (line, replay.stdout)
    for args, message in (
        (("--save-best", str(tmp_path / "x.npz")), "--save-best needs --eval-every"),
        (("--eval-every", "100", "--save-best", str(tmp_path / "no" / "x.npz")), "does not exist"),
        (("--eval-every", "0"), "must be >= 1"),
    ):
        done = _geql("train", "CartPole-v1", "--steps", "100000", *args)
        assert done.returncode == 2 and message in done.stderr, (args, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.npz").exists()


def test_set_reads_true_false_and_null_as_json_writes_them() -> None:
    from geql.cli.train import parse_settings

    assert parse_settings(["double_q=true", "balance_rounds=false", "x=null"]) == {
        "double_q": True,
        "balance_rounds": False,
        "x": None,
    }
    assert parse_settings(["double_q=True", "rho=0.5", "count=all", "truth=trueish"]) == {
        "double_q": True,
        "rho": 0.5,
        "count": "all",
        "truth": "trueish",
    }
    # What the error for a bad boolean asks for is what the command line takes.
    done = _geql("train", "CartPole-v1", "-n", "2", "--set", "advantage_learning=0.5",
                 "--set", "persistent_advantage=true")  # fmt: skip
    assert done.returncode == 0, done.stderr
    done = _geql("train", "CartPole-v1", "-n", "2", "--set", "double_q=yes")
    assert done.returncode == 2 and "double_q must be true or false, got 'yes'" in done.stderr


def test_set_reads_a_whole_exponent_as_an_integer(capsys) -> None:
    """Integer parameters refuse floats (even 3.0), so ``max_trees=2e4`` must arrive as 20000."""
    from geql.cli import main
    from geql.cli.train import parse_settings

    assert parse_settings(["max_trees=2e4", "lr=1e-3", "x=2.0", "y=1.5e3"]) == {
        "max_trees": 20000,
        "lr": 0.001,
        "x": 2.0,
        "y": 1500.0,
    }
    assert type(parse_settings(["max_trees=2e4"])["max_trees"]) is int
    assert main(["train", "geql/NChain-v0", "-n", "1", "--set", "max_trees=2e4"]) == 0
    assert main(["train", "geql/NChain-v0", "-n", "1", "--set", "max_depth=2.0"]) == 2
    assert "max_depth must be an integer, got 2.0" in capsys.readouterr().err


def test_train_says_which_policy_policy_selection_kept(capsys, monkeypatch) -> None:
    import geql.agents.q_learning as q_learning
    from geql.agents.selection import SelectedPolicy

    chosen = SelectedPolicy(episode=2, first=1, mean=9.5, last_first=3, last_mean=1.25, z=4.0)
    monkeypatch.setattr(q_learning, "select_episode", lambda *args: chosen)
    assert main(["train", "nchain", "-n", "5"]) == 0  # the default booster selects
    out = capsys.readouterr().out
    assert (
        "selected policy        episode 2's: episodes 1-2 averaged 9.5000, the last ones 1.2500 "
        "(4.0 standard errors); --eval and --save use it"
    ) in out
    assert main(["train", "nchain", "-n", "5", "--set", "selection_steps=0"]) == 0
    assert "selected policy" not in capsys.readouterr().out  # none kept: nothing said


def test_the_cli_starts_without_loading_scipy_stats() -> None:
    """Only the claims' t-tests need scipy.stats, a heavy import: others start without it."""
    done = subprocess.run(
        [sys.executable, "-c", "import sys, geql.cli; print('scipy.stats' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_the_greedy_return_says_its_plus_minus_is_one_standard_error(capsys) -> None:
    from geql.cli.train import _print_greedy
    from geql.evaluation import GreedyRollouts

    returns = np.array([0.0, 1.0, 0.0, 1.0])  # standard deviation 0.5774: s.e. 0.2887
    _print_greedy(GreedyRollouts(returns, np.ones(4, dtype=int), np.zeros(4, dtype=bool)))
    assert capsys.readouterr().out == (
        "greedy policy return   0.5000 ± 0.2887 (mean ± s.e., 4 episodes)\n"
    )
