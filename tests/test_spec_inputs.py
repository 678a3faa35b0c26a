"""Bad spec files: one ``geql: error:`` line naming the spec, the entry and the key; no code run.

Each cause goes through the real CLI once (exit 2, one line, no traceback, nothing written) and
through the library (a ConfigError). Issue 33.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import sys
from pathlib import Path

import pytest

from geql.cli import main
from geql.errors import ConfigError
from geql.experiments.specs import load_spec, spec_from_dict

SPECS = Path(__file__).parent / "../src/geql/experiments/specs"
NCHAIN = (SPECS / "nchain.toml").read_text()
# What a message must never show: Python's own words for a bad call.
INTERNALS = ("__init__", "positional argument", "keyword argument", "Traceback", "NoneType")


def _edited(old: str, new: str, text: str = NCHAIN) -> str:
    assert old in text
    return text.replace(old, new, 1)


def _refused_by_the_cli(text: str | bytes, tmp_path: Path, capsys, monkeypatch) -> str:
    """``geql run`` on a spec with ``text``, from an empty folder: the one error line it prints."""
    spec = tmp_path / "spec" / "edited.toml"
    spec.parent.mkdir(parents=True)
    spec.write_bytes(text if isinstance(text, bytes) else text.encode())
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    out = tmp_path / "results"
    code = main(["run", str(spec), "--scale", "quick", "--trials", "1", "--out", str(out)])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("geql: error:"), captured.err
    assert not any(word in captured.err for word in INTERNALS), captured.err
    assert not out.exists() and not list(cwd.iterdir()), "a refused spec must write nothing"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["cwd", "edited.toml", "spec"]
    return lines[0]


def _refused(data: dict, message: str) -> str:
    with pytest.raises(ConfigError) as caught:
        spec_from_dict(data, "test.toml")
    text = str(caught.value)
    assert message in text and "\n" not in text, text
    assert not any(word in text for word in INTERNALS), text
    return text


def _full_spec(**changes) -> dict:
    """A spec dict that sets every optional field of every entry (so each can be spoilt)."""
    data = {
        "name": "toy",
        "title": "Toy",
        "env_id": "geql/NChain-v0",
        "seed": 7,
        "description": "words",
        "env_kwargs": {"max_episode_steps": 20},
        "featurizer": "default",
        "agent_kwargs": {"preset": "paper"},
        "last_k": 2,
        "ylabel": "return",
        "step_info": ["state"],
        "greedy_episodes": 2,
        "paper_greedy": {"rmax": 1.5},
        "compute": False,
        "scales": {"quick": {"trials": 3, "episodes": 4}},
        "configs": [
            {
                "name": "tab",
                "approximator": "tabular",
                "exploration": "iauu",
                "agent_kwargs": {"rho": 0.5},
                "label": "tabular",
                "color": "red",
                "linestyle": "-",
                "band": True,
            },
            {"name": "rmax", "approximator": "rmax"},
        ],
        "claims": [
            {
                "id": "c",
                "text": "t",
                "kind": "greater",
                "pairs": [["tab", "rmax"]],
                "metric": "run_mean",
                "alpha": 0.05,
            },
            {"id": "d", "text": "t", "kind": "learns", "configs": ["tab"], "from_episode": 1},
        ],
        "profile": {
            "key": "state",
            "configs": ["tab", "rmax"],
            "blocks": 2,
            "ylabel": "state",
            "colors": {"rmax": "black"},
        },
    }
    data.update(changes)
    return data


def _games_spec(**changes) -> dict:
    """A spec on a games axis that sets every optional field of a game and a gamed config."""
    data = _full_spec(
        games=[
            {"name": "short", "env_id": "geql/NChain-v0", "reference": 2.0, "label": "Short"},
            {"name": "long", "env_id": "geql/NChain-v0", "reference": 4.0},
        ],
        reference_label="a published agent",
        paper_greedy={"long.rmax": 1.5},
        claims=[],
        profile=None,
    )
    del data["env_id"]
    data["scales"] = {"quick": {"trials": 3, "steps": 40}}
    data["configs"] = [*data["configs"], {"name": "x", "approximator": "rmax", "game": "long"}]
    data.update(changes)
    return data


def _spoilt(where: str, key: str, value) -> dict:
    if where in ("game", "gamed config", "steps scale"):
        data = _games_spec()
        entry = {
            "game": data["games"][0],
            "gamed config": data["configs"][-1],
            "steps scale": data["scales"]["quick"],
        }[where]
        entry[key] = value
        return data
    data = _full_spec()
    entry = {
        "spec": data,
        "config": data["configs"][0],
        "claim": data["claims"][0],
        "learns claim": data["claims"][1],
        "scale": data["scales"]["quick"],
        "profile": data["profile"],
    }[where]
    entry[key] = value
    return data


def test_the_full_spec_is_valid_and_round_trips() -> None:
    spec = spec_from_dict(_full_spec())
    assert spec_from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_the_games_spec_is_valid_expands_per_game_and_round_trips() -> None:
    spec = spec_from_dict(_games_spec())
    # Every config without a game, once per game, game-major; "x" plays only its own game.
    assert [c.name for c in spec.configs] == [
        "short.tab", "short.rmax", "long.tab", "long.rmax", "x",
    ]  # fmt: skip
    assert [c.game for c in spec.configs] == ["short", "short", "long", "long", "long"]
    assert spec.config("long.tab").base_name() == "tab"
    assert spec.scales["quick"].steps == 40 and spec.scales["quick"].episodes is None
    # A manifest's spec holds the expanded configs: read back, nothing expands again.
    assert spec_from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


# -- 1. nesting too deep to parse ---------------------------------------------------------------


def test_deeply_nested_arrays_are_one_line_naming_the_spec(tmp_path, capsys, monkeypatch) -> None:
    deep = "x = " + "[" * 2000 + "]" * 2000 + "\n"
    line = _refused_by_the_cli(deep + NCHAIN, tmp_path, capsys, monkeypatch)
    assert "edited.toml" in line and "too deeply" in line, line


def test_nested_values_that_parse_are_still_bounded(tmp_path) -> None:
    # Deep enough for TOML, too deep for a value: later JSON writing and messages stay safe.
    spec = tmp_path / "deep.toml"
    value = "[" * 100 + "1" + "]" * 100
    spec.write_text(_edited("max_episode_steps = 50", f"max_episode_steps = 50\nx = {value}"))
    with pytest.raises(ConfigError, match="env_kwargs must be a table of plain"):
        load_spec(spec)
    # JSON (a results manifest) nests deeper than TOML can.
    data = _full_spec(env_kwargs={"x": [[[[]]]]})
    node = data["env_kwargs"]["x"]
    for _ in range(900):
        node.append([])
        node = node[-1]
    _refused(data, "env_kwargs must be a table of plain")


# -- 2. values of the wrong type ----------------------------------------------------------------


def test_band_false_as_a_string_is_refused_not_drawn(tmp_path, capsys, monkeypatch) -> None:
    text = _edited("band = true", 'band = "false"')
    line = _refused_by_the_cli(text, tmp_path, capsys, monkeypatch)
    assert line == (
        "geql: error: spec 'nchain', config 'tabular-iauu': band must be true or false, got 'false'"
    )


# Every field of every entry, spoilt with a value of another type: (entry, key, value, message).
WRONG_TYPES = [
    ("spec", "name", 5, "name must be a string"),
    ("spec", "title", 5, "title must be a string"),
    ("spec", "env_id", ["geql/NChain-v0"], "env_id must be a string"),
    ("spec", "seed", "7", "seed must be an integer"),
    ("spec", "seed", 7.0, "seed must be an integer"),
    ("spec", "seed", True, "seed must be an integer"),
    ("spec", "seed", 2**70, "seed must be an integer"),
    ("spec", "description", 1.5, "description must be a string"),
    ("spec", "env_kwargs", "max_episode_steps=20", "env_kwargs must be a table"),
    ("spec", "env_kwargs", {"when": datetime.date(2024, 1, 1)}, "plain"),
    ("spec", "featurizer", 0, "featurizer must be a string"),
    ("spec", "agent_kwargs", ["preset"], "agent_kwargs must be a table"),
    ("spec", "last_k", 2.5, "last_k must be an integer"),
    ("spec", "ylabel", False, "ylabel must be a string"),
    ("spec", "step_info", "state", "step_info must be a list of strings"),
    ("spec", "step_info", [1], "step_info must be a list of strings"),
    ("spec", "greedy_episodes", "2", "greedy_episodes must be an integer"),
    ("spec", "paper_greedy", {"rmax": "high"}, "paper_greedy must be a table of finite numbers"),
    ("spec", "paper_greedy", {"rmax": math.inf}, "paper_greedy must be a table of finite"),
    ("spec", "compute", "false", "compute must be true or false"),
    ("spec", "compute", 0, "compute must be true or false"),
    ("spec", "configs", {"name": "x"}, "configs must be an array of tables"),
    ("spec", "configs", ["tab"], "config number 1 must be a table"),
    ("spec", "claims", "c", "claims must be an array of tables"),
    ("spec", "scales", [1], "scales must be a table"),
    ("spec", "scales", {"quick": 3}, "scale 'quick' must be a table"),
    ("spec", "profile", "state", "profile must be a table"),
    ("spec", "grid", ["tabular"], "grid must be a table"),
    ("config", "name", 3, "config 3: name must be a string"),
    ("config", "approximator", None, "approximator must be a string"),
    ("config", "exploration", 1, "exploration must be a string"),
    ("config", "agent_kwargs", "rho=0.5", "agent_kwargs must be a table"),
    ("config", "label", 42, "config 'tab': label must be a string, got 42"),
    ("config", "color", [1, 0, 0], "color must be a string"),
    ("config", "linestyle", 1, "linestyle must be a string"),
    ("config", "featurizer", 2, "featurizer must be a string"),
    ("config", "band", "false", "band must be true or false, got 'false'"),
    ("config", "band", 1, "band must be true or false"),
    ("claim", "id", 1, "claim 1: id must be a string"),
    ("claim", "text", ["t"], "text must be a string"),
    ("claim", "kind", True, "kind must be a string"),
    ("claim", "pairs", ["tab", "rmax"], "pairs must be a list of lists of 2 strings"),
    ("claim", "pairs", [["tab", "rmax", "tab"]], "pairs must be a list of lists of 2 strings"),
    ("claim", "pairs", [["tab"]], "pairs must be a list of lists of 2 strings"),
    ("claim", "metric", 0, "metric must be a string"),
    ("claim", "alpha", "0.05", "alpha must be a finite number"),
    ("claim", "alpha", math.nan, "alpha must be a finite number"),
    ("claim", "alpha", True, "alpha must be a finite number"),
    ("learns claim", "configs", "tab", "configs must be a list of strings"),
    ("learns claim", "from_episode", 1.5, "from_episode must be an integer"),
    ("scale", "trials", "3", "scale 'quick': trials must be an integer"),
    ("scale", "episodes", 4.0, "episodes must be an integer"),
    ("profile", "key", 1, "profile: key must be a string"),
    ("profile", "configs", "tab", "configs must be a list of strings"),
    ("profile", "blocks", "2", "blocks must be an integer"),
    ("profile", "ylabel", 0, "ylabel must be a string"),
    ("profile", "colors", {"rmax": 0}, "colors must be a table of strings"),
    ("spec", "games", {"name": "g"}, "games must be an array of tables"),
    ("spec", "games", ["g"], "game number 1 must be a table"),
    ("spec", "reference_label", 3, "reference_label must be a string"),
    ("gamed config", "game", 1, "config 'x': game must be a string"),
    ("steps scale", "steps", 40.0, "scale 'quick': steps must be an integer"),
    ("steps scale", "steps", "40", "steps must be an integer"),
    ("game", "name", 1, "game 1: name must be a string"),
    ("game", "env_id", ["geql/NChain-v0"], "game 'short': env_id must be a string"),
    ("game", "reference", "2", "reference must be a finite number"),
    ("game", "reference", math.inf, "reference must be a finite number"),
    ("game", "label", 0, "label must be a string"),
]


@pytest.mark.parametrize("entry,key,value,message", WRONG_TYPES)
def test_every_field_is_type_checked(entry, key, value, message) -> None:
    text = _refused(_spoilt(entry, key, value), message)
    if entry != "spec" or key != "name":
        assert text.startswith("spec 'toy'"), text


def test_every_field_of_every_entry_is_in_the_table() -> None:
    from geql.experiments.specs import (
        ClaimSpec,
        ConfigSpec,
        ExperimentSpec,
        GameSpec,
        ProfileSpec,
        Scale,
    )

    prefixes = ("learns ", "gamed ", "steps ")
    tested = set()
    for e, k, _, _ in WRONG_TYPES:
        for prefix in prefixes:
            e = e.removeprefix(prefix)
        tested.add((e, k))
    entries = {
        "spec": ExperimentSpec,
        "config": ConfigSpec,
        "claim": ClaimSpec,
        "scale": Scale,
        "profile": ProfileSpec,
        "game": GameSpec,
    }
    for entry, cls in entries.items():
        for name in cls.__dataclass_fields__:
            assert (entry, name) in tested, f"{cls.__name__}.{name} has no wrong-type case"


def test_the_library_type_checks_specs_built_in_code_too() -> None:
    spec = spec_from_dict(_full_spec())
    config = dataclasses.replace(spec.configs[0], band="false")
    with pytest.raises(ConfigError, match="config 'tab': band must be true or false"):
        dataclasses.replace(spec, configs=(config, *spec.configs[1:]))


def test_duplicate_claim_ids_and_a_config_compared_with_itself_are_refused(
    tmp_path, capsys, monkeypatch
) -> None:
    claim = '\n[[claims]]\nid = "{id}"\ntext = "t"\nkind = "greater"\npairs = [[{pair}]]\n'
    twice = claim.format(id="c", pair='"rmax", "tabular-iauu"') * 2
    line = _refused_by_the_cli(NCHAIN + twice, tmp_path / "a", capsys, monkeypatch)
    assert "claim ids must be unique; 'c' is used twice" in line, line
    itself = claim.format(id="self", pair='"rmax", "rmax"')
    line = _refused_by_the_cli(NCHAIN + itself, tmp_path / "b", capsys, monkeypatch)
    assert line == (
        "geql: error: spec 'nchain', claim 'self': pair ['rmax', 'rmax'] compares 'rmax' "
        "with itself"
    )
    _refused(_spoilt("learns claim", "configs", ["tab", "tab"]), "configs lists 'tab' twice")
    _refused(_spoilt("claim", "pairs", [["tab", "rmax"]] * 2), "pairs lists ['tab', 'rmax'] twice")
    _refused(_spoilt("profile", "configs", ["tab", "tab"]), "configs lists 'tab' twice")
    _refused(_full_spec(step_info=["state", "state"]), "step_info lists 'state' twice")


def test_a_byte_order_mark_is_accepted(tmp_path) -> None:
    spec = tmp_path / "bom.toml"
    spec.write_bytes(b"\xef\xbb\xbf" + NCHAIN.encode())
    assert load_spec(spec) == load_spec("nchain")


def test_a_config_name_that_is_no_folder_name_is_refused() -> None:
    for name in ("a\nb", "a\\b", "a\x00b", ".hidden"):
        configs = [{"name": name, "approximator": "rmax"}]
        _refused(_full_spec(configs=configs, claims=[], profile=None), "not a valid folder")


# -- 3. missing and unknown keys, in the spec's terms -------------------------------------------


def test_an_empty_spec_names_the_missing_keys(tmp_path, capsys, monkeypatch) -> None:
    line = _refused_by_the_cli("", tmp_path, capsys, monkeypatch)
    assert "edited.toml" in line and "missing required keys" in line, line
    assert all(key in line for key in ("'name'", "'title'", "'env_id'", "'seed'")), line


def test_a_spec_without_title_or_env_id_names_it(tmp_path, capsys, monkeypatch) -> None:
    text = _edited('title = "n-Chain"\n', "")
    line = _refused_by_the_cli(text, tmp_path / "a", capsys, monkeypatch)
    assert line == "geql: error: spec 'nchain' is missing required keys ['title']"
    text = _edited('env_id = "geql/NChain-v0"\n', "")
    line = _refused_by_the_cli(text, tmp_path / "b", capsys, monkeypatch)
    assert line == "geql: error: spec 'nchain' is missing required keys ['env_id']"


def test_an_unknown_key_in_a_config_is_named_with_the_choices(
    tmp_path, capsys, monkeypatch
) -> None:
    line = _refused_by_the_cli(
        _edited("band = true", "band = true\nbogus = 1"), tmp_path, capsys, monkeypatch
    )
    assert line.startswith(
        "geql: error: spec 'nchain', config 'tabular-iauu' has unknown keys ['bogus']; "
        "expected one of ['agent_kwargs', 'approximator', 'band', 'color'"
    ), line


@pytest.mark.parametrize(
    "entry,message",
    [
        ("spec", "spec 'toy' has unknown keys ['bogus']"),
        ("config", "spec 'toy', config 'tab' has unknown keys ['bogus']"),
        ("claim", "spec 'toy', claim 'c' has unknown keys ['bogus']"),
        ("scale", "spec 'toy', scale 'quick' has unknown keys ['bogus']"),
        ("profile", "spec 'toy', profile has unknown keys ['bogus']"),
    ],
)
def test_unknown_keys_are_named_in_every_entry(entry, message) -> None:
    _refused(_spoilt(entry, "bogus", 1), message)


def test_missing_and_unknown_keys_in_configs_claims_scales_grid() -> None:
    _refused(_full_spec(configs=[{"name": "x"}]), "config 'x' is missing required keys")
    _refused(_full_spec(configs=[{"approximator": "rmax"}]), "config number 1 is missing")
    _refused(_full_spec(claims=[{"id": "c"}]), "claim 'c' is missing required keys")
    _refused(_full_spec(scales={"quick": {"trials": 3}}), "scale 'quick' is missing")
    _refused(_full_spec(scales={"tiny": {"trials": 3, "episodes": 4}}), "scales has unknown keys")
    grid = {"approximators": ["tabular"], "explorations": ["iauu"], "bogus": 1}
    _refused(_full_spec(grid=grid), "spec 'toy', grid has unknown keys ['bogus']")
    _refused(_full_spec(grid={"approximators": ["tabular"]}), "grid is missing required keys")
    _refused(_full_spec(grid={}), "grid is missing required keys")
    grid = {"approximators": "tabular", "explorations": ["iauu"]}
    _refused(_full_spec(grid=grid), "grid: approximators must be a list of strings")
    grid = {"approximators": ["tabular"], "explorations": ["iauu"], "agent_kwargs": {"x": 1}}
    _refused(_full_spec(grid=grid), "grid: agent_kwargs must be a table of tables")
    _refused(_full_spec(titel="x"), "unknown keys ['titel'] (did you mean 'title'?)")


# -- 4. a spec never names code -----------------------------------------------------------------


@pytest.fixture
def marker_module(tmp_path, monkeypatch):
    """An importable module that, if anything imported it, would leave a marker file."""
    marker = tmp_path / "imported.marker"
    folder = tmp_path / "modules"
    folder.mkdir()
    (folder / "geql_test_marker_mod.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('imported')\n"
        "import gymnasium\nclass Env(gymnasium.Env): pass\nthing = Env\n"
    )
    monkeypatch.syspath_prepend(str(folder))
    yield marker
    assert not marker.exists(), "a name read from a spec was imported"
    assert "geql_test_marker_mod" not in sys.modules


def test_an_env_id_naming_a_module_is_refused_and_never_imported(
    marker_module, tmp_path, capsys, monkeypatch
) -> None:
    text = _edited('"geql/NChain-v0"', '"geql_test_marker_mod:Env-v0"')
    line = _refused_by_the_cli(text, tmp_path / "a", capsys, monkeypatch)
    assert "env_id 'geql_test_marker_mod:Env-v0' names a module" in line, line
    assert "register the env in code" in line, line
    line = _refused_by_the_cli(
        _edited('"geql/NChain-v0"', '"os:system"'), tmp_path / "b", capsys, monkeypatch
    )
    assert "env_id 'os:system' names a module" in line, line


def test_an_unregistered_env_id_is_refused_with_a_suggestion(tmp_path, capsys, monkeypatch):
    text = _edited('"geql/NChain-v0"', '"geql/NChian-v0"')
    line = _refused_by_the_cli(text, tmp_path, capsys, monkeypatch)
    assert line == (
        "geql: error: spec 'nchain': env_id 'geql/NChian-v0' is not a registered Gymnasium "
        "environment (did you mean 'geql/NChain-v0'?)"
    )


@pytest.mark.parametrize(
    "changes",
    [
        {"featurizer": "geql_test_marker_mod:thing"},
        {"configs": [{"name": "x", "approximator": "geql_test_marker_mod:Env"}]},
        {"configs": [{"name": "x", "approximator": "tabular", "exploration": "os:system"}]},
        {"configs": [{"name": "x", "approximator": "geql_test_marker_mod:Env", "exploration": ""}]},
        {"agent_kwargs": {"preset": "geql_test_marker_mod:thing"}},
        {"configs": [{"name": "x", "approximator": "rmax", "agent_kwargs": {"preset": "os:x"}}]},
    ],
)
def test_component_names_are_only_looked_up_never_imported(marker_module, changes) -> None:
    data = _full_spec(claims=[], profile=None, paper_greedy={}, **changes)
    with pytest.raises(ConfigError, match="unknown|expected one of|choose one of"):
        spec_from_dict(data)


# -- 5. step budgets and the games axis ---------------------------------------------------------


@pytest.mark.parametrize(
    "changes,message",
    [
        ({"env_id": "geql/NChain-v0"}, "spec 'toy': give env_id or games, not both"),
        ({"games": []}, "spec 'toy': needs an env_id (or a games axis)"),
        (
            {"configs": [{"name": "x", "approximator": "rmax", "game": "wide"}]},
            "config 'x' names game 'wide', which is not one of the spec's games",
        ),
        (
            {"games": [{"name": "g", "env_id": "geql/NChain-v0"}] * 2, "paper_greedy": {}},
            "game names must be unique; 'g' is used twice",
        ),
        (
            {"games": [{"name": "a b", "env_id": "geql/NChain-v0"}], "paper_greedy": {}},
            "game name 'a b' must be letters, digits",
        ),
        (
            {"games": [{"name": "g", "env_id": "x.y:Env-v0"}], "paper_greedy": {}},
            "names a module",
        ),
        (
            {"games": [{"name": "g", "env_id": "geql/NChain-v0", "reference": 0}]},
            "game 'g': reference must not be 0",
        ),
        ({"games": [{"env_id": "geql/NChain-v0"}]}, "game number 1 is missing required keys"),
        ({"scales": {"quick": {"trials": 1, "steps": 5, "episodes": 2}}}, "not both"),
        ({"scales": {"quick": {"trials": 1, "steps": 0}}}, "needs trials >= 1 and steps >= 1"),
        ({"scales": {"quick": {"trials": 1}}}, "is missing required keys ['episodes'] (or"),
    ],
)
def test_games_and_step_budget_rules_are_one_line(changes, message) -> None:
    _refused(_games_spec(**changes), message)


def test_a_games_spec_refused_by_the_cli_is_one_line_and_writes_nothing(
    tmp_path, capsys, monkeypatch
) -> None:
    text = (
        'name = "g"\ntitle = "G"\nseed = 1\n[scales.quick]\ntrials = 1\nsteps = 10\n'
        '[[configs]]\nname = "r"\napproximator = "rmax"\n'
        '[[games]]\nname = "g"\nenv_id = "geql/NoSuchChain-v0"\n'
    )
    line = _refused_by_the_cli(text, tmp_path, capsys, monkeypatch)
    assert "geql/NoSuchChain-v0" in line and "not a registered" in line, line


def test_new_fields_left_out_keep_every_shipped_hash() -> None:
    # What the spec hash of a spec without a step budget or games reads: no new key.
    spec = load_spec("nchain")
    identity = spec.results_identity(30)
    assert "steps" not in identity and identity["episodes"] == 30
    assert all("game" not in c and "env_id" not in c for c in identity["configs"])
    assert spec.spec_hash(30) == spec.spec_hash(30, None)
    assert spec.spec_hash(30) != spec.spec_hash(None, 30)
