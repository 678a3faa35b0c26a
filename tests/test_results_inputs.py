"""Results folders as input (issue 33): what `geql run`, `report` and `reproduce` do with a
folder that changed under a run, a path that is not a folder, a signal, or crafted content.

Every bad input ends in one `geql: ...` line, and nothing read from a folder runs code.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from processes import alive, descendants
from test_experiments_fakes import fake_trial

from geql.cli import main
from geql.experiments.report import write_report
from geql.experiments.runner import make_plan, run_experiment
from geql.experiments.specs import load_spec, spec_from_dict
from geql.experiments.store import MANIFEST, ResultStore

TINY = ["--scale", "quick", "--trials", "1", "--episodes", "3", "--workers", "1", "--no-progress"]


def tiny_spec():
    return spec_from_dict(
        {
            "name": "tiny",
            "title": "Tiny",
            "env_id": "geql/NChain-v0",
            "seed": 3,
            "last_k": 2,
            "scales": {"quick": {"trials": 3, "episodes": 4}},
            "grid": {"approximators": ["tabular"], "explorations": ["iauu", "uniform"]},
        }
    )


class SerialBackend:
    """Runs each task in this process when it is collected: deterministic, no workers."""

    capacity = 1

    def __init__(self) -> None:
        self._tasks: list[tuple] = []

    def submit(self, key, fn, *args) -> None:
        self._tasks.append((key, fn, args))

    def wait_some(self):
        key, fn, args = self._tasks.pop(0)
        return [(key, fn(*args))]

    def close(self) -> None:
        self._tasks.clear()


def one_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, text
    return lines[0]


# -- 1. the manifest deleted or edited while a run runs -------------------------------------


def hook_after_first_trial(monkeypatch, action):
    """Do ``action(manifest_path)`` once, right after the run stores its first trial."""
    original = ResultStore.write_trial
    done = []

    def write_trial(self, *args, **kwargs):
        path = original(self, *args, **kwargs)
        if not done:
            done.append(True)
            action(self.manifest_path)
        return path

    monkeypatch.setattr(ResultStore, "write_trial", write_trial)


@pytest.mark.parametrize(
    ("action", "what"),
    [
        (lambda path: path.unlink(), "deleted"),
        (lambda path: path.write_text('{"spec_hash": "edited", "trials": 0}'), "changed"),
        (lambda path: path.write_text("{not json"), "changed"),
    ],
)
def test_a_manifest_lost_mid_run_is_rewritten_and_the_folder_stays_usable(
    tmp_path, monkeypatch, action, what
):
    plan = make_plan(tiny_spec(), "quick")
    run_dir = tmp_path / "tiny"
    hook_after_first_trial(monkeypatch, action)
    summary = run_experiment(plan, run_dir, SerialBackend(), progress=False, trial_fn=fake_trial)
    monkeypatch.undo()
    assert summary.manifest_restored == [what] and summary.completed == 6
    manifest = json.loads((run_dir / MANIFEST).read_text())
    assert manifest["spec_hash"] == plan.spec_hash and manifest["trials"] == 3
    again = run_experiment(plan, run_dir, SerialBackend(), progress=False, trial_fn=fake_trial)
    assert (again.skipped, again.completed, again.manifest_restored) == (6, 0, [])
    report = write_report(run_dir)
    assert (report.trials_loaded, report.trials_expected, report.warnings) == (6, 6, [])


def test_the_cli_says_when_it_rewrote_a_deleted_manifest(tmp_path, monkeypatch, capsys):
    hook_after_first_trial(monkeypatch, lambda path: path.unlink())
    assert main(["run", "nchain", *TINY, "--out", str(tmp_path)]) == 0
    monkeypatch.undo()
    run_dir = tmp_path / "nchain-quick"
    warning = one_line(capsys.readouterr().err)
    assert warning == (
        f"geql: warning: {run_dir / MANIFEST} was deleted while the run ran (1 time(s)); "
        "rewrote it from the run's own record"
    )
    assert main(["run", "nchain", *TINY, "--out", str(tmp_path)]) == 0
    assert "0 trial(s) run, 5 already done" in capsys.readouterr().out
    assert main(["report", str(run_dir)]) == 0
    captured = capsys.readouterr()
    assert "5/5 trials" in captured.out and captured.err == ""


def finished_tiny_run(tmp_path) -> Path:
    run_dir = tmp_path / "tiny"
    plan = make_plan(tiny_spec(), "quick")
    run_experiment(plan, run_dir, SerialBackend(), progress=False, trial_fn=fake_trial)
    return run_dir


def edit_manifest(run_dir: Path, **changes) -> None:
    path = run_dir / MANIFEST
    manifest = json.loads(path.read_text())
    manifest.update(changes)
    path.write_text(json.dumps(manifest))


def test_report_warns_about_trial_files_that_do_not_match_an_edited_manifest(tmp_path, capsys):
    run_dir = finished_tiny_run(tmp_path)
    edit_manifest(run_dir, spec_hash="0" * 64)
    assert main(["report", str(run_dir)]) == 0
    captured = capsys.readouterr()
    assert "0/6 trials" in captured.out
    assert one_line(captured.err) == (
        f"geql: warning: {run_dir}: 6 trial file(s) do not match manifest.json and are not "
        "counted (6 because its spec hash differs from the manifest's); was the manifest "
        "changed after they were written?"
    )
    # Not damaged, so left where they are: restoring the manifest brings them back.
    assert len(list(run_dir.glob("*/trial-*.parquet"))) == 6
    assert not list(run_dir.glob("*/*.corrupt"))
    assert "**warning**: 6 trial file(s) do not match" in (run_dir / "report.md").read_text()


def test_report_warns_about_trial_files_the_manifest_does_not_list(tmp_path, capsys):
    run_dir = finished_tiny_run(tmp_path)
    edit_manifest(run_dir, trials=1)
    assert main(["report", str(run_dir)]) == 0
    captured = capsys.readouterr()
    assert "2/2 trials" in captured.out
    assert "4 trial file(s) do not match manifest.json" in one_line(captured.err)
    assert "4 of a config or trial index it does not list" in captured.err


# -- 2. SIGTERM ends a run as Ctrl-C does ----------------------------------------------------


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
def test_sigterm_ends_a_run_with_one_line_exit_143_and_a_resumable_folder(tmp_path):
    args = ["run", "nchain", "--scale", "quick", "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "geql", *args, "--out", str(tmp_path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        while not list(tmp_path.glob("*/*/trial-*.parquet")):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "no trial file within two minutes"
            time.sleep(0.02)
        workers = descendants(proc.pid)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 143
        assert one_line(err) == "geql: terminated"  # and no leaked-semaphore warning
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(alive(p) for p in workers):
            time.sleep(0.05)
        assert not [p for p in workers if alive(p)], "worker processes outlived the run"
    finally:
        for pid in descendants(proc.pid) | workers | {proc.pid}:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        proc.wait()
    run_dir = tmp_path / "nchain-quick"
    kept = len(list(run_dir.glob("*/trial-*.parquet")))
    assert kept >= 1 and (run_dir / MANIFEST).is_file()
    out = subprocess.run(
        [sys.executable, "-m", "geql", *args, "--trials", "1", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "already done" in out.stdout and f"{5 - min(kept, 5)} trial(s) run" in out.stdout


# -- 3. --out naming a file ------------------------------------------------------------------


@pytest.mark.parametrize("command", ["run nchain", "reproduce"])
@pytest.mark.parametrize("below", [False, True])
def test_out_naming_a_file_is_one_line_before_any_work(tmp_path, capsys, command, below):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    out = afile / "sub" if below else afile
    assert main([*command.split(), *TINY, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    where = f"is inside {afile}, which is" if below else "is"
    assert one_line(captured.err) == (
        f"geql: error: --out {out} {where} a file, not a folder; give a folder"
    )
    assert captured.out == "" and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_a_run_folder_that_is_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "nchain-quick").write_text("not a folder")
    assert main(["run", "nchain", *TINY, "--out", str(tmp_path)]) == 2
    assert one_line(capsys.readouterr().err) == (
        f"geql: error: {tmp_path / 'nchain-quick'} is a file, not a results folder; "
        "use another --out"
    )


# -- 4. report suggests only what exists ------------------------------------------------------


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", None])
def test_report_on_a_bad_manifest_suggests_what_report_can_do(tmp_path, capsys, content):
    run_dir = finished_tiny_run(tmp_path)
    if content is None:
        (run_dir / MANIFEST).unlink()
    else:
        (run_dir / MANIFEST).write_text(content)
    assert main(["report", str(run_dir)]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"geql: error: {run_dir / MANIFEST} ")
    assert "pass --force" not in line and "--out" not in line
    assert "`geql run SPEC --force` moves this folder aside" in line


def test_run_on_a_bad_manifest_still_names_its_own_options(tmp_path, capsys):
    (tmp_path / "nchain-quick").mkdir()
    (tmp_path / "nchain-quick" / MANIFEST).write_text("{not json")
    assert main(["run", "nchain", *TINY, "--out", str(tmp_path)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "is unreadable" in line and line.endswith(
        "pass --force to move this results folder aside or --out to use another one"
    )


# -- 5. a crafted results folder never runs code -----------------------------------------------


@pytest.fixture
def marker_module(tmp_path, monkeypatch):
    """A module ``geqlmarker`` that writes a marker file when imported; yields the marker."""
    folder = tmp_path / "modules"
    folder.mkdir()
    marker = tmp_path / "MARKER"
    (folder / "geqlmarker.py").write_text(
        f"import pathlib\npathlib.Path({str(marker)!r}).write_text('imported')\n"
        "Env = object\nsystem = print\n"
    )
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("PYTHONPATH", f"{folder}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    yield marker
    sys.modules.pop("geqlmarker", None)


class _Import:
    """Unpickling this imports a module: what a pickled payload in a file would do."""

    def __init__(self, module: str) -> None:
        self.module = module

    def __reduce__(self):
        return (__import__, (self.module,))


def write_parquet(path: Path, table: pa.Table) -> None:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, write_page_checksum=True)
    path.write_bytes(sink.getvalue().to_pybytes())


def crafted_trials(run_dir: Path, spec_hash: str, episodes: int, configs: list[str]) -> None:
    """Trial files that name code: a pickled extension type, a list record, a FIFO."""
    payload = pickle.dumps(_Import("geqlmarker"))
    evil = pa.field(
        "return",
        pa.float64(),
        metadata={
            b"ARROW:extension:name": b"arrow.py_extension_type",
            b"ARROW:extension:metadata": payload,
        },
    )
    n = episodes
    columns = {
        "return": pa.array(np.zeros(n)),
        "length": pa.array(np.ones(n, dtype=np.int64)),
        "wall_time": pa.array(np.zeros(n)),
    }
    identity = {"spec_hash": spec_hash, "trial": 0, "columns": list(columns)}
    for index, config in enumerate(configs):
        folder = run_dir / config
        folder.mkdir(parents=True, exist_ok=True)
        meta = {b"geql.trial": json.dumps({**identity, "config": config}).encode()}
        if index % 3 == 0:
            rest = [pa.field(k, v.type) for k, v in columns.items()][1:]
            schema = pa.schema([evil, *rest])
            table = pa.table(columns, schema=schema.with_metadata(meta))
        elif index % 3 == 1:
            table = pa.table(columns).replace_schema_metadata({b"geql.trial": b"[1, 2]"})
        else:
            os.mkfifo(folder / "trial-0.parquet")
            continue
        write_parquet(folder / "trial-0.parquet", table)


def crafted_manifest(plan, **spec_changes) -> dict:
    manifest = plan.manifest()
    manifest["spec"] = {**manifest["spec"], **spec_changes}
    # A pickle where the visual system's hash would be: never unpickled, only compared.
    manifest["shared"] = {"visual-system.npz": "0" * 64}
    return manifest


def test_run_and_report_on_crafted_trial_files_run_no_code(tmp_path, marker_module, capsys):
    spec = load_spec("nchain")
    plan = make_plan(spec, "quick", 1, 3)
    run_dir = tmp_path / "nchain-quick"
    run_dir.mkdir()
    (run_dir / MANIFEST).write_text(json.dumps(plan.manifest()))
    (run_dir / "failures.json").write_bytes(pickle.dumps(_Import("geqlmarker")))
    crafted_trials(run_dir, plan.spec_hash, 3, [c.name for c in spec.configs])
    assert main(["report", str(run_dir)]) == 0  # all five refused as corrupt, none read
    assert "0/5 trials" in capsys.readouterr().out
    assert len(list(run_dir.glob("*/*.corrupt"))) == 5
    crafted_trials(run_dir, plan.spec_hash, 3, [c.name for c in spec.configs])
    assert main(["run", "nchain", *TINY, "--out", str(tmp_path)]) == 0
    assert "5 corrupt file(s) recomputed" in capsys.readouterr().out
    assert not marker_module.exists()


@pytest.mark.parametrize("env_id", ["geqlmarker:Env-v0", "os:system"])
def test_a_manifest_naming_a_module_env_is_refused_without_importing_it(
    tmp_path, marker_module, capsys, env_id
):
    # A folder is a file anyone may hand over: a 'module:id' env is refused as in a spec.
    plan = make_plan(load_spec("nchain"), "quick", 1, 3)
    run_dir = tmp_path / "nchain-quick"
    run_dir.mkdir()
    (run_dir / MANIFEST).write_text(json.dumps(crafted_manifest(plan, env_id=env_id)))
    assert main(["report", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "names a module" in err[0]
    assert not (run_dir / "report.md").exists()
    assert not marker_module.exists()


def test_a_report_on_an_env_registered_elsewhere_needs_no_registration(
    tmp_path, marker_module, capsys
):
    # The report never makes the env: an id this process has not registered is only text.
    plan = make_plan(load_spec("nchain"), "quick", 1, 3)
    run_dir = tmp_path / "nchain-quick"
    run_dir.mkdir()
    manifest = crafted_manifest(plan, env_id="someones/OwnEnv-v0")
    (run_dir / MANIFEST).write_text(json.dumps(manifest))
    assert main(["report", str(run_dir)]) == 0
    assert "0/5 trials" in capsys.readouterr().out
    assert "env `someones/OwnEnv-v0`" in (run_dir / "report.md").read_text()
    assert not marker_module.exists()


@pytest.mark.parametrize(
    ("change", "refusal"),
    [
        ({"featurizer": "geqlmarker:system"}, "unknown featurizer 'geqlmarker:system'"),
        ({"agent_kwargs": {"preset": "geqlmarker:Env"}}, "unknown preset 'geqlmarker:Env'"),
        ({"configs": [{"name": "x", "approximator": "geqlmarker:Env"}]}, "'geqlmarker:Env'"),
    ],
)
def test_a_manifest_naming_code_is_refused_by_report_and_run(
    tmp_path, marker_module, capsys, change, refusal
):
    plan = make_plan(load_spec("nchain"), "quick", 1, 3)
    run_dir = tmp_path / "nchain-quick"
    run_dir.mkdir()
    (run_dir / MANIFEST).write_text(json.dumps(crafted_manifest(plan, **change)))
    assert main(["report", str(run_dir)]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"geql: error: {run_dir / MANIFEST} holds an invalid spec: ")
    assert refusal in line
    # The run compares the folder with its own spec (the hash) and uses nothing else of it.
    edited = crafted_manifest(plan, **change) | {"spec_hash": "f" * 64}
    (run_dir / MANIFEST).write_text(json.dumps(edited))
    assert main(["run", "nchain", *TINY, "--out", str(tmp_path)]) == 2
    assert "pass --force" in one_line(capsys.readouterr().err)
    assert not marker_module.exists()


def test_a_crafted_shared_visual_system_is_refused_unpickled(tmp_path, marker_module, capsys):
    plan = make_plan(load_spec("visual-grid"), "quick", 1, 3)
    run_dir = tmp_path / "visual-grid-quick"
    (run_dir / "shared").mkdir(parents=True)
    buffer = io.BytesIO()
    np.savez(buffer, format=np.array([_Import("geqlmarker")], dtype=object))
    data = buffer.getvalue()
    (run_dir / "shared" / "visual-system.npz").write_bytes(data)
    manifest = plan.manifest() | {"shared": {"visual-system.npz": hashlib.sha256(data).hexdigest()}}
    (run_dir / MANIFEST).write_text(json.dumps(manifest))
    assert main(["run", "visual-grid", *TINY, "--out", str(tmp_path)]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith("geql: error: ") and "visual-system.npz is corrupt" in line
    assert not marker_module.exists()


@pytest.mark.parametrize(
    "content",
    ["[" * 100_000, '{"spec_hash": "x", "trials": "many", "shared": [1], "created": 5}'],
)
def test_a_malformed_manifest_is_one_line_for_run(tmp_path, capsys, content):
    run_dir = tmp_path / "nchain-quick"
    run_dir.mkdir()
    (run_dir / MANIFEST).write_text(content)
    assert main(["run", "nchain", *TINY, "--out", str(tmp_path)]) == 2
    assert one_line(capsys.readouterr().err).startswith("geql: error: ")
    assert main(["report", str(run_dir)]) == 2
    assert one_line(capsys.readouterr().err).startswith("geql: error: ")
