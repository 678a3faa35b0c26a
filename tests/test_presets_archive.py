"""The public presets and the archived ones: what is offered, what still loads, and the tables.

The public presets (``geql.registry.names("preset")``) are the choices everywhere a list is
shown; geql's earlier defaults are archived: absent from ``--help``, the choices and the error
messages, yet loadable as ``archive:<name>`` or by the bare name a committed spec spells, with
the same parameters and the same spec hash as before.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import geql
from geql import presets, reference, registry
from geql.agents.q_learning import QLearningParams
from geql.approximators.booster.params import BoosterParams
from geql.cli import build_parser
from geql.errors import ConfigError
from geql.experiments.specs import available_specs, load_spec

ROOT = Path(__file__).resolve().parents[1]
PUBLIC = ("geql", "paper", "geql-long-horizon", "geql-long-run")
ARCHIVED = ("geql-v1", "geql-v2", "geql-v3", "geql-v4")


def geql_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "geql", *args], capture_output=True, text=True, timeout=120
    )


def test_the_registry_offers_the_public_presets_and_archives_the_earlier_defaults() -> None:
    assert registry.names("preset") == PUBLIC
    assert registry.archived("preset") == ARCHIVED
    assert all(registry.get("preset", n).summary for n in PUBLIC + ARCHIVED)
    with pytest.raises(ConfigError) as error:
        registry.get("preset", "fast")
    assert "geql-v" not in str(error.value) and "'geql-long-run'" in str(error.value)


def test_train_help_and_choices_offer_only_the_public_presets() -> None:
    parser = build_parser()
    train = parser._subparsers._group_actions[0].choices["train"]
    (action,) = [a for a in train._actions if "--preset" in a.option_strings]
    assert action.choices is None and action.metavar == "{" + ",".join(PUBLIC) + "}"
    assert action.default == presets.DEFAULT_PRESET
    text = train.format_help()
    assert "geql-v" not in text and all(n in text for n in PUBLIC)
    bad = geql_cli("train", "blackjack", "--preset", "geql-v9")
    assert bad.returncode == 2 and len(bad.stderr.splitlines()) == 1
    assert "geql-v" not in bad.stderr.replace("'geql-v9'", "")


def test_an_archived_preset_loads_the_same_parameters_by_either_name() -> None:
    for name in ARCHIVED:
        assert presets.canonical_name(f"archive:{name}") == name
        assert presets.preset(f"archive:{name}") == presets.preset(name)
    assert presets.preset("archive:geql-v1") == presets.GEQL_V1
    plain = geql.make_agent("CartPole-v1", "booster", seed=3, preset="geql-v1")
    explicit = geql.make_agent("CartPole-v1", "booster", seed=3, preset="archive:geql-v1")
    assert plain.config == explicit.config and explicit.config["preset"] == "geql-v1"
    assert explicit.config["target_every"] == 0 and explicit.config["steps_per_tree"] == 50


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("archive:geql", "preset 'geql' is not archived: name it 'geql'"),
        ("archive:geql-v9", "unknown archived preset 'archive:geql-v9'"),
        ("geql-v9", "unknown preset 'geql-v9'; choose one of ['geql', 'paper'"),
        (3, "unknown preset 3"),
    ],
)
def test_a_bad_preset_name_is_one_line_naming_the_public_ones(name, message) -> None:
    with pytest.raises(ConfigError) as error:
        presets.preset(name)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_every_shipped_spec_keeps_the_hash_its_committed_report_names() -> None:
    # The deep-RL specs name the archived geql-v1 by its bare name: the hash covers that text and
    # what it resolves to, so both must be as when the committed reports were written.
    checked = 0
    for name in available_specs():
        report = ROOT / "docs" / "results" / name / "report.md"
        if not report.exists():
            continue
        text = report.read_text()
        recorded = re.search(r"spec hash `([0-9a-f]+)`", text).group(1)
        scale = re.search(r"scale: `(\w+)`", text).group(1)
        spec = load_spec(name)
        budget = spec.scale(scale)
        assert spec.spec_hash(budget.episodes, budget.steps)[:16] == recorded, name
        checked += 1
    assert checked >= 6


def test_a_spec_naming_an_archived_preset_resolves_to_its_table() -> None:
    spec = load_spec("hill-climbing-deep")
    config_spec = spec.configs[0]
    if spec.merged_agent_kwargs(config_spec).get("preset") != "geql-v1":
        pytest.skip("the shipped deep-RL spec no longer names geql-v1")
    resolved = spec.resolved_parameters(config_spec)
    assert resolved.get("target_every", 0) == 0  # no frozen target: the default, so not listed
    assert resolved["steps_per_tree"] == presets.GEQL_V1["steps_per_tree"] == 50


def test_a_bare_archived_name_on_the_command_line_works_with_a_note() -> None:
    done = geql_cli("train", "blackjack", "-n", "3", "--preset", "geql-v1")
    assert done.returncode == 0 and "preset geql-v1" in done.stdout
    assert "note: geql-v1 is archived" in done.stderr and "archive:geql-v1" in done.stderr
    explicit = geql_cli("train", "blackjack", "-n", "3", "--preset", "archive:geql-v1")
    assert explicit.returncode == 0 and "note" not in explicit.stderr


def test_geql_presets_lists_the_public_ones_and_all_adds_the_archive() -> None:
    listing = geql_cli("presets")
    assert listing.returncode == 0 and "geql-v" not in listing.stdout
    for name in PUBLIC:
        assert re.search(
            rf"^{re.escape(name)} +{re.escape(registry.get('preset', name).summary)}",
            listing.stdout,
            re.M,
        )
    every = geql_cli("presets", "--all")
    assert every.returncode == 0 and all(f"archive:{n}" in every.stdout for n in ARCHIVED)


def test_geql_presets_name_prints_each_setting_beside_the_paper() -> None:
    done = geql_cli("presets", "geql")
    assert done.returncode == 0
    out = done.stdout
    assert out.startswith("preset geql: ")
    booster = out.split("approximator booster\n", 1)[1].split("\n\n", 1)[0]
    assert re.search(r"^\* alpha0 +0\.2 +0\.15$", booster, re.M)  # differs: marked
    assert re.search(r"^\* l2_regularization +10 +0$", booster, re.M)
    assert re.search(r"^  max_depth +2 +2$", booster, re.M)  # the same: unmarked
    assert "max_bins" not in booster  # not set by the preset: left out
    loop = out.split("agent q_learning\n", 1)[1].split("\n\n", 1)[0]
    assert re.search(r"^\* selection_steps +0 \(booster: 2000\) +0$", loop, re.M)
    assert out == reference.format_preset_table("geql") + "\n"
    archived = geql_cli("presets", "archive:geql-v1")
    assert archived.returncode == 0 and archived.stdout.startswith("preset archive:geql-v1: ")
    assert re.search(r"^\* steps_per_tree +50 +0$", archived.stdout, re.M)


def test_geql_presets_with_a_bad_name_is_one_line_and_exit_2() -> None:
    done = geql_cli("presets", "fastest")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("geql: error: unknown preset 'fastest'")
    assert len(done.stderr.splitlines()) == 1


def test_preset_table_lists_what_each_preset_fixes() -> None:
    rows = reference.preset_table("geql-long-run")
    booster = {r.name: r for r in rows if r.component == "booster"}
    assert booster["advantage_learning"].value == 0.9 and booster["advantage_learning"].paper == 0
    assert booster["steps_per_tree"].value == 17 and booster["steps_per_tree"].differs
    assert all(r.fixed for r in rows)
    every = reference.preset_table("geql-long-run", every=True)
    assert len(every) > len(rows) and {r.name for r in every} >= {"max_bins", "selection_z"}
    # The paper preset fixes every parameter at the paper's value, so nothing differs.
    assert not any(r.differs for r in reference.preset_table("paper"))


def test_describe_shows_the_effective_defaults_beside_the_papers() -> None:
    rows = {r.name: r for r in reference.describe(BoosterParams)}
    # What make_agent gives with no preset (the geql preset's), not the dataclass default.
    agent = geql.make_agent("CartPole-v1", "booster", seed=0)
    for name in ("alpha0", "steps_per_tree", "target_every", "l2_regularization", "max_bins"):
        assert rows[name].default == agent.config[name], name
    assert (rows["alpha0"].default, rows["alpha0"].paper) == (0.2, 0.15)
    assert rows["alpha0"].differs and not rows["max_depth"].differs
    assert rows["max_depth"].constraint == "an integer in [1, 20]"
    loop = {r.name: r for r in reference.describe(QLearningParams)}
    assert loop["gamma"].default == 0.99 and loop["gamma"].paper == 0.95
    assert loop["selection_steps"].overrides == (("booster", 2000),)
    assert loop["selection_steps"].shown() == "0 (booster: 2000)"
    # Under the paper preset the effective defaults are the paper's.
    assert not any(r.differs for r in reference.describe(BoosterParams, preset="paper"))


def test_the_hyperparameter_reference_page_is_the_generated_one() -> None:
    page = ROOT / "docs" / "guide" / "hyperparameters.md"
    assert page.read_text() == reference.reference_markdown(), (
        "docs/guide/hyperparameters.md is stale: run scripts/docs_reference.py"
    )
