"""``motioncraft plugins list|doctor`` with the real plugins and with fake broken distributions."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import uuid
from pathlib import Path

import pytest

from motioncraft.cli.plugins import main as plugins_main
from motioncraft.plugins.registry import Registry

GROUP = "motioncraft.modalities"
SPEC_SOURCE = """
    from motioncraft.plugins.spec import ModalitySpec

    def extract(source, sample_rate=None):
        return source

    class Encoder:
        pass

    def make_spec():
        return ModalitySpec(name={name!r}, api_version={api}, version="0.1", description="fake",
                            feature_dim=1, feature_rate=30.0, extractor_ref=__name__ + ":extract",
                            encoder_ref=__name__ + ":Encoder")

    SPEC = make_spec()
    """


def write_dist(root: Path, dist: str, entry_point: tuple[str, str], module: tuple[str, str]) -> None:
    """A minimal installed distribution: ``<dist>-0.1.dist-info`` with METADATA and entry_points.txt."""
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{GROUP}]\n{entry_point[0]} = {entry_point[1]}\n")
    (root / f"{module[0]}.py").write_text(textwrap.dedent(module[1]))


@pytest.fixture(scope="module")
def fake_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with four fake plugin distributions: broken, old API, duplicate of speech, and a good one."""
    root = tmp_path_factory.mktemp("fake_site")
    tag = uuid.uuid4().hex[:8]
    write_dist(root, "fake-broken", ("broken", f"fb_{tag}:SPEC"), (f"fb_{tag}", "raise ImportError('needs libfoo.so')"))
    write_dist(
        root, "fake-oldapi", ("oldapi", f"fo_{tag}:SPEC"), (f"fo_{tag}", SPEC_SOURCE.format(name="oldapi", api=99))
    )
    write_dist(root, "fake-dup", ("speech", f"fd_{tag}:SPEC"), (f"fd_{tag}", SPEC_SOURCE.format(name="speech", api=1)))
    write_dist(
        root, "fake-good", ("good", f"fg_{tag}:make_spec"), (f"fg_{tag}", SPEC_SOURCE.format(name="good", api=1))
    )
    return root


def run_cli(*args: str, cwd: Path, pythonpath: Path | None = None, **env: str) -> subprocess.CompletedProcess[str]:
    full_env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD")}
    if pythonpath is not None:
        full_env["PYTHONPATH"] = str(pythonpath)
    full_env.update(COLUMNS="200", **env)
    return subprocess.run(
        [sys.executable, "-m", "motioncraft.cli.main", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=full_env,
        timeout=120,
    )


def test_list_json_shows_both_real_plugins_from_their_distributions(tmp_path: Path) -> None:
    done = run_cli("plugins", "list", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    records = {r["name"]: r for r in json.loads(done.stdout)}
    assert records["speech"]["distribution"] == "motioncraft-speech"
    assert records["music"]["distribution"] == "motioncraft-music"
    assert records["speech"]["status"] == records["music"]["status"] == "ok"
    assert records["music"]["api_version"] == 2


def test_list_table(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "200")
    monkeypatch.delenv("MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD", raising=False)
    assert plugins_main(["list"]) == 0
    out = capsys.readouterr().out
    for header in ("name", "distribution", "version", "API", "status", "error"):
        assert header in out
    speech_row = next(line for line in out.splitlines() if " speech " in line)
    assert "motioncraft-speech" in speech_row and " ok " in speech_row


def test_broken_plugins_are_listed_not_fatal(fake_site: Path, tmp_path: Path) -> None:
    assert run_cli("--help", cwd=tmp_path, pythonpath=fake_site).returncode == 0
    done = run_cli("plugins", "list", "--json", cwd=tmp_path, pythonpath=fake_site)
    assert done.returncode == 0, done.stderr
    records = {(r["name"], r["distribution"]): r for r in json.loads(done.stdout)}
    broken = records["broken", "fake-broken"]
    assert (broken["status"], broken["error"]) == ("broken", "ImportError: needs libfoo.so")
    assert records["oldapi", "fake-oldapi"]["status"] == "incompatible"
    assert records["oldapi", "fake-oldapi"]["api_version"] == 99
    dup = records["speech", "fake-dup"]
    assert dup["status"] == "duplicate" and "motioncraft-speech" in dup["error"]
    assert records["speech", "motioncraft-speech"]["status"] == "ok"
    assert records["good", "fake-good"]["status"] == "ok"  # a factory entry point

    table = run_cli("plugins", "list", cwd=tmp_path, pythonpath=fake_site)
    assert table.returncode == 0
    row = next(line for line in table.stdout.splitlines() if "fake-broken" in line)
    assert "broken" in row and "needs libfoo.so" in row


def test_strict_plugins_fails_with_one_line(fake_site: Path, tmp_path: Path) -> None:
    done = run_cli("--strict-plugins", "plugins", "list", cwd=tmp_path, pythonpath=fake_site)
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.splitlines()) == 1 and done.stderr.startswith("motioncraft: error: 3 modality plugin(s)")
    for fragment in ("broken from fake-broken", "oldapi from fake-oldapi", "speech from fake-dup"):
        assert fragment in done.stderr
    assert run_cli("--strict-plugins", "plugins", "list", cwd=tmp_path).returncode == 0


def test_doctor_checks_each_part(fake_site: Path, tmp_path: Path) -> None:
    good = run_cli("plugins", "doctor", "good", cwd=tmp_path, pythonpath=fake_site)
    assert good.returncode == 0, good.stdout + good.stderr
    assert [line.split()[:2] for line in good.stdout.splitlines()[1:3]] == [["✓", "entry"], ["✓", "extractor:"]]
    assert "all 1 plugin(s) OK" in good.stdout

    bad = run_cli("plugins", "doctor", "broken", "oldapi", "--json", cwd=tmp_path, pythonpath=fake_site)
    assert bad.returncode == 2
    checks = {r["name"]: {c["check"]: c for c in r["checks"]} for r in json.loads(bad.stdout)}
    assert checks["broken"]["entry point"]["ok"] is False
    assert "needs libfoo.so" in checks["broken"]["entry point"]["detail"]
    assert checks["oldapi"]["entry point"]["ok"] is False and checks["oldapi"]["extractor"]["ok"] is True

    text = run_cli("plugins", "doctor", "broken", cwd=tmp_path, pythonpath=fake_site)
    assert text.returncode == 2 and "✗ entry point" in text.stdout and "Traceback" not in text.stderr


def test_doctor_of_a_missing_modality_names_the_package(tmp_path: Path) -> None:
    done = run_cli("plugins", "doctor", "gaze", cwd=tmp_path)
    assert done.returncode == 2
    installed = sorted(Registry.discover().specs())  # the shipped plugins, and whatever else is installed
    assert {"music", "speech"} <= set(installed)
    assert done.stderr.strip() == (
        f"motioncraft: error: no installed plugin provides modality 'gaze' (installed modalities: {', '.join(installed)})"
    )


def test_disabled_autoload_lists_nothing(tmp_path: Path, fake_site: Path) -> None:
    done = run_cli(
        "plugins", "list", "--json", cwd=tmp_path, pythonpath=fake_site, MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD="1"
    )
    assert (done.returncode, json.loads(done.stdout)) == (0, [])
    done = run_cli("plugins", "list", cwd=tmp_path, MOTIONCRAFT_DISABLE_PLUGIN_AUTOLOAD="1")
    assert done.returncode == 0 and "disabled" in done.stderr


def test_list_does_not_import_torch(tmp_path: Path) -> None:
    code = textwrap.dedent(
        """
        import contextlib, io, sys
        from motioncraft.cli.main import main
        with contextlib.redirect_stdout(io.StringIO()):
            rc = main(["plugins", "list"])
        print(rc, sorted({m.split(".")[0] for m in sys.modules} & {"torch", "lightning", "librosa"}))
        """
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True)
    assert done.stdout.strip() == "0 []"
