"""``geql tune``: search a component's hyperparameters with Optuna (:func:`geql.tuning.tune`)."""

from __future__ import annotations

import argparse
import math

from geql import registry, tuning
from geql.cli.help import with_examples
from geql.cli.train import resolve_env_id
from geql.cli.types import positive_int, seed_int, step_count
from geql.experiments.backends import default_workers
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
    shared = {
        "trials": args.trials,
        "budget": args.budget,
        "seeds": args.seeds,
        "tune_seeds": args.tune_seeds,
        "metric": args.metric,
        "last_k": args.last_k,
        "preset": args.preset,
        "space": args.space,
        "eval_seeds": args.eval_seeds,
        "eval_episodes": args.eval_episodes,
        "out": args.out,
        "study_name": args.study_name,
    }
    if args.dry_run:
        plan = tuning.plan_study(env_id, args.approximator, args.exploration, **shared)
        _print_plan(plan, args)
        return 0
    result = tuning.tune(
        env_id,
        args.approximator,
        args.exploration,
        **shared,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        storage=args.storage,
        sampler_seed=args.sampler_seed,
        progress=args.progress,
    )
    if result.best_params is None:
        print(f"no trial completed; see {result.report}")
        return 1
    print(f"best trial {result.best_trial}: {result.best_value:.4f} on the tuning seeds")
    evaluation = result.evaluation
    seeds = evaluation["seeds"]
    if evaluation["tuned_is_preset"]:
        print("tuned = the preset: the search found nothing better on the tuning seeds")
        print(f"held-out preset    {_mean_se(evaluation['defaults'])} (seeds {seeds})")
    else:
        for name in ("tuned", "defaults"):
            print(f"held-out {name:<9} {_mean_se(evaluation[name])} (seeds {seeds})")
        print(f"Welch p = {evaluation['welch']['p']:.3g}")
    print(f"best parameters: {result.best_toml}; report: {result.report}")
    return 0


def _mean_se(side: dict) -> str:
    se = side["stderr"]
    spread = f" +- {se:.4f}" if se is not None and not math.isnan(se) else ""
    return f"{side['mean']:.4f}{spread}"


def _seed_text(seeds: list[int]) -> str:
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]} ({len(seeds)})"
    return ", ".join(map(str, seeds))


def _print_plan(plan: tuning.StudyPlan, args: argparse.Namespace) -> None:
    """What ``geql tune`` would run, for ``--dry-run``: the space, the seeds, the tasks."""
    space, s = plan.space, plan.settings
    searched = space.searched()
    fixed = [d for d in space.dimensions if not d.searched]
    components = space.approximator + (f" with {space.exploration}" if space.exploration else "")
    print(
        f"{plan.env_id}: {components} from preset {space.preset}, metric {s['metric']}, "
        f"{s['budget']:,} env steps per seed"
    )
    print(f"searched ({len(searched)}): " + ("; ".join(
        f"{d.name} {d.describe()}" for d in searched) or "nothing"))  # fmt: skip
    print(f"fixed ({len(fixed)}): " + (", ".join(
        f"{d.name} = {d.value!r}" + (" (space file)" if d.source == "space file" else "")
        for d in fixed) or "nothing"))  # fmt: skip
    print(
        f"tuning seeds {_seed_text(plan.tune_seeds)}; held-out seeds {_seed_text(plan.eval_seeds)}"
    )
    trial_tasks = plan.trials * len(plan.tune_seeds)
    print(
        f"tasks: at most {plan.max_tasks:,} ({plan.trials} trials x {len(plan.tune_seeds)} tuning "
        f"seeds = {trial_tasks:,}, pruned trials run fewer; then 2 x {len(plan.eval_seeds)} "
        f"held-out), on {args.backend} with " + f"{args.workers or default_workers()} workers"
    )
    storage = f"--storage {args.storage} (not opened)" if args.storage else "a journal file in it"
    state = (
        "it holds this study (same settings): a run resumes it, finished seeds are not run again"
        if plan.resumes
        else "a new folder"
    )
    print(f"-> {plan.out}: {state}; study {plan.study_name!r} in {storage}; dry run: nothing run")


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
            "geql tune Acrobot-v1 --trials 40 --budget 30000 --seeds 3 --eval-seeds 20 --dry-run"
            "  # a study of hours: its space, seeds and tasks first",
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
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a progress bar over the trials (default: shown on a terminal, not when piped)",
    )
    tune.add_argument(
        "--dry-run",
        action="store_true",
        help="check every argument and the space, print the searched and fixed parameters, the "
        "seeds and the number of tasks, then stop: nothing is run or written",
    )
    tune.set_defaults(handler=_tune)
