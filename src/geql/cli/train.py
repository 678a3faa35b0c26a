"""``geql train``: train one agent on one environment and print what it learned."""

from __future__ import annotations

import argparse
import ast
import time
from typing import Any

import gymnasium as gym
import numpy as np

import geql
from geql import registry
from geql.api import make_env
from geql.atomic import check_distinct_outputs, check_output_path
from geql.callbacks import EvalCallback
from geql.cli import presets as preset_cli
from geql.cli.help import with_examples
from geql.cli.types import non_negative_int, positive_int, seed_int, step_count
from geql.envs import SHORT_NAMES, register_on_demand
from geql.errors import ConfigError, EnvironmentMismatchError
from geql.evaluation import MAX_EVAL_STEPS, GreedyRollouts, greedy_rollouts
from geql.presets import DEFAULT_PRESET
from geql.tensorboard_log import check_log_root


def resolve_env_id(name: str) -> str:
    """A CLI env name (short like ``blackjack`` or a full Gymnasium id) as a registered id."""
    env_id = SHORT_NAMES.get(name, name)
    register_on_demand(env_id)
    if env_id not in gym.registry:
        known = ", ".join(sorted(SHORT_NAMES))
        try:  # Gymnasium's own hint: a newer version, a close name
            gym.spec(env_id)
            hint = ""
        except gym.error.Error as error:
            hint = f" ({error})"
        raise EnvironmentMismatchError(
            f"unknown environment {name!r}{hint}: use a short name ({known}) or a registered "
            "Gymnasium id"
        )
    return env_id


# make_agent's own arguments, which have options of their own rather than --set.
NOT_SETTINGS = {
    "preset": "--preset",
    "seed": "--seed",
    "featurizer": "--featurizer",
    "approximator": "--approximator",
    "exploration": "--exploration",
    "visual_system": "--featurizer visual",
}


# Written as JSON and YAML (and the errors) write them: true, false, null.
PLAIN_WORDS = {"true": True, "false": False, "null": None}


def parse_settings(pairs: list[str]) -> dict[str, Any]:
    """Parse ``["rho=0.5", "count=all", "double_q=true"]`` into a dict of settings.

    Python literals, plain numbers (``1e-3``, ``nan``), true / false / null as JSON writes them;
    anything else is a string: ``{"rho": 0.5, "count": "all", "double_q": True}``.
    """
    settings: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects KEY=VALUE, got {pair!r}")
        if key in NOT_SETTINGS:
            raise ConfigError(f"--set {key}=... is not a hyperparameter; use {NOT_SETTINGS[key]}")
        if text in PLAIN_WORDS:
            settings[key] = PLAIN_WORDS[text]
            continue
        try:
            settings[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError, RecursionError, MemoryError):
            try:
                settings[key] = float(text)  # nan, inf, 1e-3 written plainly
            except ValueError:
                settings[key] = text
        value = settings[key]
        if _is_whole_exponent(text, value):
            # 2e4 is how people write twenty thousand trees; Python reads a float, and an
            # integer parameter refuses floats (3.0 included), so read it as the integer.
            settings[key] = int(value)
    return settings


def _is_whole_exponent(text: str, value: Any) -> bool:
    """Whether ``text`` is an exponent literal with no point (``2e4``) of a whole value."""
    plain = text.strip().lower()
    return (
        isinstance(value, float)
        and "e" in plain
        and "." not in plain
        and value.is_integer()
        and abs(value) < 2**63
    )


EVAL_EVERY_EPISODES = 10  # greedy episodes per evaluation of --eval-every
DEFAULT_EPISODES = 500  # the budget without --episodes or --steps


def _train(args: argparse.Namespace) -> int:
    env_id = resolve_env_id(args.env)
    settings = _apply_config(args)
    preset_cli.note_if_archived("train", args.preset)
    _check_outputs(args)
    env = make_env(env_id)  # a missing package (Box2D, ...) is one line, before any work
    if args.eval_every:
        _check_eval_every(args, env)
    agent = geql.make_agent(
        env,
        args.approximator,
        args.exploration,
        seed=args.seed,
        featurizer=args.featurizer,
        preset=args.preset,
        **settings,
    )
    callback = None
    if args.eval_every:
        callback = EvalCallback(
            agent,
            make_env(env_id),
            eval_freq=args.eval_every,
            n_eval_episodes=EVAL_EVERY_EPISODES,
            seed=args.seed + 20_000,
            best_model_save_path=args.save_best,
        )
    began = time.perf_counter()
    budget = (
        {"total_timesteps": args.steps}
        if args.steps
        else {"episodes": args.episodes or DEFAULT_EPISODES}
    )
    returns = agent.learn(
        **budget,
        progress_bar=args.progress,
        tensorboard_log=args.tensorboard,
        callback=callback,
    )
    seconds = time.perf_counter() - began
    # An episode budget whose steps fell short of --eval-every: evaluate the final agent, so
    # the run reports an evaluation and --save-best leaves a model, as the options promise.
    unscheduled = callback is not None and not callback.evaluations
    if unscheduled:
        callback.evaluate()
    tail = max(1, len(returns) // 10)
    print(f"env {env_id}  agent {agent.name}  preset {args.preset}  seed {args.seed}")
    print(f"episodes {len(returns)}  steps {int(np.sum(agent.history_.lengths))}  {seconds:.2f} s")
    if len(returns):
        print(f"mean return            {returns.mean():.4f}")
        print(f"first {tail:>4} episodes    {returns[:tail].mean():.4f}")
        print(f"last  {tail:>4} episodes    {returns[-tail:].mean():.4f}")
    selected = getattr(agent, "selected_policy_", None)
    if selected is not None:
        print(
            f"selected policy        episode {selected.episode}'s: episodes {selected.first}-"
            f"{selected.episode} averaged {selected.mean:.4f}, the last ones "
            f"{selected.last_mean:.4f} ({selected.z:.1f} standard errors); --eval and --save use it"
        )
    if callback is not None and callback.best is not None:
        best = callback.best
        saved = f"; saved to {args.save_best}" if args.save_best else ""
        if unscheduled:
            saved = (
                f"; the final agent's: the run's {best.steps:,} steps never reached "
                f"--eval-every {args.eval_every:,}{saved}"
            )
        print(
            f"best greedy return     {best.mean:.4f} at {best.steps} steps "
            f"(of {len(callback.evaluations)} evaluations, {best.episodes} episodes each{saved})"
        )
    if args.eval:
        _print_greedy(greedy_rollouts(agent, make_env(env_id), args.eval, seed=args.seed + 10_000))
    if args.save:
        agent.save(args.save)
        print(f"saved agent to {args.save}")
    return 0


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse, before any training, each file or folder ``geql train`` could not write."""
    if args.save is not None:
        check_output_path(args.save, "--save")
    if args.save_best is not None and not args.eval_every:
        raise ConfigError("--save-best needs --eval-every N: the best of which evaluations?")
    if args.save_best is not None:
        check_output_path(args.save_best, "--save-best")
    if args.tensorboard is not None:
        check_log_root(args.tensorboard)
    check_distinct_outputs(
        {"--save": args.save, "--save-best": args.save_best}, {"--tensorboard": args.tensorboard}
    )


def _check_eval_every(args: argparse.Namespace, env: gym.Env) -> None:
    """Refuse an --eval-every that no step of the budget can reach: it would evaluate nothing."""
    limit = env.spec.max_episode_steps if env.spec is not None else None
    if args.steps is not None:
        most, budget = args.steps, f"the --steps budget of {args.steps:,}"
    elif limit is not None:
        episodes = args.episodes or DEFAULT_EPISODES
        most = episodes * limit
        budget = f"{episodes:,} episodes of at most {limit:,} steps ({most:,})"
    else:  # no time limit: the episodes' steps are not known before they run
        return
    if args.eval_every > most:
        raise ConfigError(
            f"--eval-every {args.eval_every:,} is more env steps than {budget}: no evaluation "
            f"would run; give --eval-every {most} or less"
        )


def _evaluate(args: argparse.Namespace) -> int:
    if args.env is None:  # the env the file records, as it was made (id, arguments, time limit)
        agent = geql.load(args.model)  # made by gym.make, so it has a spec
        env_id, play_env = agent.env.spec.id, gym.make(agent.env.spec)
    else:
        env_id = resolve_env_id(args.env)
        agent = geql.load(args.model, env=make_env(env_id))
        play_env = make_env(env_id)
    rollouts = greedy_rollouts(agent, play_env, args.episodes, seed=args.seed)
    print(f"env {env_id}  agent {agent.name}  trained {agent.episodes_done_} episodes")
    _print_greedy(rollouts)
    return 0


def _print_greedy(rollouts: GreedyRollouts) -> None:
    """The greedy return's mean ± one standard error, and how many episodes were cut.

    One standard error, as the docs' and the reports' tables write ``±``; the line says so. One
    episode has no standard error, and the line gives none.
    """
    greedy = rollouts.returns
    line = f"greedy policy return   {greedy.mean():.4f} "
    if len(greedy) > 1:
        stderr = greedy.std(ddof=1) / np.sqrt(len(greedy))
        line += f"± {stderr:.4f} (mean ± s.e., {len(greedy)} episodes"
    else:
        line += "(1 episode"
    cut = int(rollouts.cut.sum())
    if cut:
        line += f"; {cut} cut unfinished at {MAX_EVAL_STEPS:,} steps, their returns so far"
    print(line + ")")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``geql train`` and ``geql evaluate`` to the ``geql`` parser."""
    _register_train(subparsers)
    _register_evaluate(subparsers)


def _register_train(subparsers: argparse._SubParsersAction) -> None:
    train = subparsers.add_parser(
        "train",
        help="train one agent on one environment and print a learning summary",
        description=(
            "Train one agent (GEQL or another approximator in the Q-learning loop of Algorithm "
            "1, RMax, or a Stable-Baselines3 baseline) and print a learning summary."
        ),
        **with_examples(
            "geql train blackjack --eval 1000 --save blackjack.npz   # 500 episodes, the default",
            "geql train CartPole-v1 --steps 10000 --eval 20          # a budget of env steps",
            "geql train CartPole-v1 --steps 10000 --eval-every 2500 --save-best best.npz",
            "geql train blackjack -e iauu --preset paper --eval 1000  # the paper's method",
            "geql train blackjack -n 1000 --set max_depth=3 --set max_trees=2e4",
        ),
    )
    train.add_argument(
        "env", help="blackjack, nchain, visual-grid, hill-climbing or a Gymnasium id"
    )
    train.add_argument("--approximator", "-a", default="booster", choices=registry.methods())
    train.add_argument(
        "--exploration",
        "-e",
        default="uniform",
        choices=registry.names("explorer"),
        help="epsilon-greedy exploration: uniform (the default, as make_agent's) or iauu (the "
        "paper's count-based exploration over k-means state clusters)",
    )
    train.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        type=preset_cli.preset_name,
        metavar=preset_cli.public_metavar(),
        help="hyperparameter bundle: "
        + preset_cli.public_help()
        + f" (default: {DEFAULT_PRESET}); `geql presets NAME` prints its values; --set overrides "
        "single values",
    )
    budget = train.add_mutually_exclusive_group()
    budget.add_argument(
        "--episodes", "-n", type=positive_int, help="episodes to learn from (default: 500)"
    )
    budget.add_argument(
        "--steps",
        type=step_count,
        metavar="N",
        help="instead, a budget of N env steps, as Stable-Baselines3's total_timesteps (geql's "
        "agents finish the episode that reaches it, cutting it 10,000 steps past it if it has not "
        "ended)",
    )
    train.add_argument("--seed", "-s", type=seed_int, default=0)
    _add_settings_options(train)
    _add_output_options(train)
    _add_config_option(train)
    train.set_defaults(handler=_train)


class _Unset(str):
    """An option's default, told apart from the same value given on the command line."""


CONFIG_CHOICES = ("approximator", "exploration", "preset")


def _add_config_option(train: argparse.ArgumentParser) -> None:
    """``--config FILE`` (a ``geql tune`` best.toml); explicit options override what it says."""
    train.add_argument(
        "--config",
        metavar="FILE",
        help="a parameter file (geql tune's best.toml: preset, approximator, exploration, "
        "[params]); --approximator, --exploration, --preset and --set given too override it",
    )
    for action in train._actions:
        if action.dest in CONFIG_CHOICES and isinstance(action.default, str):
            action.default = _Unset(action.default)


def _apply_config(args: argparse.Namespace) -> dict[str, Any]:
    """The hyperparameters to train with: --config's, then --set's over them."""
    settings = parse_settings(args.set)
    if args.config is None:
        return settings
    bundle = geql.load_params(args.config)
    for name in CONFIG_CHOICES:
        if isinstance(getattr(args, name), _Unset) and bundle[name] is not None:
            setattr(args, name, bundle[name])
    params = {k: v for k, v in bundle.items() if k not in CONFIG_CHOICES}
    return params | settings


def _add_settings_options(train: argparse.ArgumentParser) -> None:
    train.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a hyperparameter, e.g. --set max_depth=3 (repeatable)",
    )
    train.add_argument(
        "--featurizer",
        default=None,
        choices=registry.names("featurizer"),
        help="observation features: default (by observation space) or visual (the paper's "
        "keypoint pipeline, for the visual tasks)",
    )


def _add_output_options(train: argparse.ArgumentParser) -> None:
    train.add_argument(
        "--eval",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="afterwards, play N episodes with the greedy policy",
    )
    train.add_argument(
        "--eval-every",
        type=positive_int,
        default=None,
        metavar="N",
        help=f"every N env steps, play {EVAL_EVERY_EPISODES} greedy episodes on a separate env "
        "and report the best evaluation",
    )
    train.add_argument(
        "--save-best",
        metavar="PATH",
        help="save the agent at its best evaluation (with --eval-every), as it trains",
    )
    train.add_argument("--save", metavar="PATH", help="save the trained agent (.npz)")
    train.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a progress bar over the episodes or steps (default: shown on a terminal, not when "
        "piped)",
    )
    train.add_argument(
        "--tensorboard",
        metavar="DIR",
        help="log every episode to TensorBoard, in a new run folder under DIR",
    )


def _register_evaluate(subparsers: argparse._SubParsersAction) -> None:
    evaluate = subparsers.add_parser(
        "evaluate",
        help="play a saved agent's greedy policy and print its mean return",
        description="Load an agent saved by `geql train --save` and play its greedy policy.",
        **with_examples(
            "geql evaluate blackjack.npz                 # on the env the file records",
            "geql evaluate blackjack.npz blackjack -n 200 -s 1",
        ),
    )
    evaluate.add_argument("model", help="the agent file (.npz)")
    evaluate.add_argument(
        "env",
        nargs="?",
        help="the environment it acts in (short name or Gymnasium id; default: the one the file "
        "records, with the arguments and time limit it was trained under)",
    )
    evaluate.add_argument("--episodes", "-n", type=positive_int, default=1000)
    evaluate.add_argument("--seed", "-s", type=seed_int, default=0)
    evaluate.set_defaults(handler=_evaluate)
