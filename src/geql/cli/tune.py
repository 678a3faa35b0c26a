"""``geql tune``: search a component's hyperparameters with Optuna (:func:`geql.tuning.tune`)."""

from __future__ import annotations

import argparse
import math

from geql import registry, tuning
from geql.cli.help import with_examples
from geql.cli.train import resolve_env_id
from geql.cli.types import positive_int, seed_int, step_count
from geql.presets import DEFAULT_PRESET
from geql.tuning.worker import METRICS


def seed_set(text: str) -> int | list[int]:
    """``10`` (a count: seeds 0..9) or ``3,5,8`` (those seeds; ``7,`` for one seed)."""
    if "," not in text:
        return positive_int(text)
    parts = [p for p in text.split(",") if p.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"expected seeds separated by commas, got {text!r}")
    return [seed_int(p.strip()) for p in parts]


seed_set.__name__ = "seed count or list"


def seed_list(text: str) -> list[int]:
    """``1000,1001,1002``: a list of seeds."""
    value = seed_set(text if "," in text else text + ",")
    assert isinstance(value, list)
    return value


seed_list.__name__ = "seed list"


def _tune(args: argparse.Namespace) -> int:
    env_id = resolve_env_id(args.env)
    result = tuning.tune(
        env_id,
        args.approximator,
        args.exploration,
        trials=args.trials,
        budget=args.budget,
        seeds=args.seeds,
        tune_seeds=args.tune_seeds,
        metric=args.metric,
        last_k=args.last_k,
        preset=args.preset,
        space=args.space,
        eval_seeds=args.eval_seeds,
        eval_episodes=args.eval_episodes,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        out=args.out,
        storage=args.storage,
        study_name=args.study_name,
        sampler_seed=args.sampler_seed,
        progress=None if args.progress else False,
    )
    if result.best_params is None:
        print(f"no trial completed; see {result.report}")
        return 1
    print(f"best trial {result.best_trial}: {result.best_value:.4f} on the tuning seeds")
    evaluation = result.evaluation
    for name in ("tuned", "defaults"):
        side = evaluation[name]
        se = side["stderr"]
        spread = f" +- {se:.4f}" if se is not None and not math.isnan(se) else ""
        print(f"held-out {name:<9} {side['mean']:.4f}{spread} (seeds {evaluation['seeds']})")
    print(f"Welch p = {evaluation['welch']['p']:.3g}")
    print(f"best parameters: {result.best_toml}; report: {result.report}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``geql tune`` to the ``geql`` parser."""
    tune = subparsers.add_parser(
        "tune",
        help="search an agent's hyperparameters (Optuna), then test the best on held-out seeds",
        description=(
            "Search the declared hyperparameters of the chosen components with Optuna's TPE "
            "sampler and median pruner, each trial trained on tuning seeds; then re-evaluate "
            "the best parameters and the preset's on held-out seeds. Rerunning the same command "
            "on the same --out resumes the study. Needs the tune extra: pip install 'geql[tune]'."
        ),
        **with_examples(
            "geql tune CartPole-v1 --trials 4 --budget 600 --seeds 2 --eval-seeds 2"
            "  # a small study -> results/tune/",
            "geql tune CartPole-v1 -a sb3-dqn --trials 2 --budget 600 --seeds 1 --eval-seeds 2"
            "  # DQN's space (RL Zoo's)",
        ),
    )
    tune.add_argument("env", help="blackjack, nchain, visual-grid, hill-climbing or a Gymnasium id")
    tune.add_argument("--approximator", "-a", default="booster", choices=registry.methods())
    tune.add_argument("--exploration", "-e", default="uniform", choices=registry.names("explorer"))
    tune.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        choices=registry.names("preset"),
        help="the base values: fixed parameters keep them, and the defaults evaluated "
        f"against the best are theirs (default: {DEFAULT_PRESET})",
    )
    tune.add_argument("--space", metavar="FILE", help="a TOML file narrowing or fixing the space")
    tune.add_argument("--trials", type=positive_int, default=20, help="trials (default: 20)")
    tune.add_argument(
        "--budget", type=step_count, default=30_000, help="env steps per seed (default: 30,000)"
    )
    tune.add_argument("--seeds", type=positive_int, default=3, help="seeds per trial (default 3)")
    tune.add_argument(
        "--tune-seeds",
        type=seed_list,
        metavar="LIST",
        help="the tuning seeds, comma-separated (default: 1000, 1001, ...; overrides --seeds)",
    )
    tune.add_argument(
        "--eval-seeds",
        type=seed_set,
        default=10,
        metavar="N|LIST",
        help="held-out seeds: a count N (seeds 0..N-1, default 10) or a comma-separated list",
    )
    tune.add_argument("--metric", choices=METRICS, default="greedy")
    tune.add_argument(
        "--eval-episodes", type=positive_int, default=10, help="greedy episodes (metric greedy)"
    )
    tune.add_argument(
        "--last-k", type=positive_int, default=10, help="training episodes (metric last-k)"
    )
    tune.add_argument("--workers", type=positive_int, default=None)
    tune.add_argument("--backend", choices=("local", "ray"), default="local")
    tune.add_argument("--ray-address", default=None, metavar="HOST:PORT")
    tune.add_argument("--out", metavar="DIR", help="the run folder (default results/tune/NAME)")
    tune.add_argument(
        "--storage",
        metavar="URL",
        help="an Optuna storage URL shared by many machines (default: a journal file in --out)",
    )
    tune.add_argument("--study-name", metavar="NAME", help="default: ENV-APPROXIMATOR-EXPLORATION")
    tune.add_argument("--sampler-seed", type=seed_int, default=0)
    tune.add_argument(
        "--no-progress", dest="progress", action="store_false", help="no progress bar"
    )
    tune.set_defaults(handler=_tune)
