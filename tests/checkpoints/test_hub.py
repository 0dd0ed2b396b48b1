"""Models by Hub id: resolved offline from a folder laid out as the Hugging Face cache; push with a fake HfApi."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import motioncraft
from motioncraft.checkpoints.hub import is_hub_id, parse_hub_id, push_folder, resolve_folder
from motioncraft.errors import ConfigError, MotionCraftError

hub = pytest.importorskip("huggingface_hub")
import huggingface_hub.constants  # noqa: E402, F401  (submodules the lazy package does not expose as attributes)
import huggingface_hub.errors  # noqa: E402, F401


def add_to_cache(cache: Path, repo_id: str, folder: Path, commit: str, refs: tuple[str, ...] = ("main",)) -> Path:
    """Lay ``folder``'s files out as huggingface_hub's cache does: refs/NAME -> commit, snapshots/COMMIT/..."""
    repo = cache / f"models--{repo_id.replace('/', '--')}"
    snapshot = repo / "snapshots" / commit
    snapshot.mkdir(parents=True)
    (repo / "blobs").mkdir(exist_ok=True)
    for path in folder.iterdir():
        shutil.copyfile(path, snapshot / path.name)
    (repo / "refs").mkdir(exist_ok=True)
    for ref in refs:
        (repo / "refs" / ref).write_text(commit)
    return snapshot


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "hf-cache"
    folder.mkdir()
    monkeypatch.setattr(hub.constants, "HF_HUB_CACHE", str(folder))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    return folder


def http_error(cls, message: str, status: int):
    """A huggingface_hub HTTP error as its client raises it (a response object, no request is sent)."""
    import httpx

    response = httpx.Response(status, request=httpx.Request("GET", "https://huggingface.co/api/models/x"))
    return cls(message, response=response)


COMMIT = "0123456789abcdef0123456789abcdef01234567"
OTHER = "89abcdef0123456789abcdef0123456789abcdef"


def test_hub_id_spelling():
    assert is_hub_id("org/name") and is_hub_id("org/name@v1.0") and is_hub_id("my-org/tiny.synth@refs/pr/1")
    assert not is_hub_id("./org/name") and not is_hub_id("/abs/path") and not is_hub_id("name")
    assert parse_hub_id("org/name@abc").repo_id == "org/name" and parse_hub_id("org/name@abc").revision == "abc"
    assert str(parse_hub_id("org/name")) == "org/name"
    with pytest.raises(ConfigError, match="neither an existing folder nor"):
        parse_hub_id("a/b/c")


def test_load_by_id_offline_from_the_cache(cache, model_dir, branch_dirs):
    snapshot = add_to_cache(cache, "org/tiny", model_dir, COMMIT)
    tagged = add_to_cache(cache, "org/tiny", model_dir, OTHER, refs=("v1",))
    add_to_cache(cache, "org/tiny-speech", branch_dirs["speech"], COMMIT)
    mc = motioncraft.load("org/tiny", branches=["org/tiny-speech"], device="cpu")
    assert Path(mc.sources["model"]) == snapshot
    assert list(mc.branches) == ["speech"]
    assert resolve_folder("org/tiny@v1") == tagged
    assert resolve_folder(f"org/tiny@{OTHER}") == tagged
    motion = mc.generate(text="a person waves", seconds=0.5, steps=2)
    assert motion.num_frames == 15


def test_local_folder_wins_over_a_hub_id(cache, model_dir, tmp_path, monkeypatch):
    add_to_cache(cache, "org/tiny", model_dir, COMMIT)
    local = tmp_path / "work" / "org" / "tiny"
    shutil.copytree(model_dir, local)
    monkeypatch.chdir(tmp_path / "work")
    assert resolve_folder("org/tiny") == Path("org/tiny")
    assert Path(motioncraft.load("org/tiny", device="cpu").sources["model"]) == Path("org/tiny")


def test_missing_repo_or_revision_is_one_line_naming_it(cache, model_dir):
    add_to_cache(cache, "org/tiny", model_dir, COMMIT)
    with pytest.raises(ConfigError, match=r"model org/missing is not in the Hugging Face cache .*HF_HUB_OFFLINE"):
        motioncraft.load("org/missing")
    with pytest.raises(ConfigError, match=r"branch org/tiny@nope is not in the Hugging Face cache") as info:
        motioncraft.load("org/tiny", branches=["org/tiny@nope"])
    assert "\n" not in str(info.value)


def test_online_errors_name_the_repo_and_revision(cache, monkeypatch):
    """Not cached and online: huggingface_hub's not-found errors become one line (the download is faked)."""
    monkeypatch.setenv("HF_HUB_OFFLINE", "0")

    def fake_download(repo_id, revision=None, local_files_only=False, **kwargs):
        if local_files_only:
            raise hub.errors.LocalEntryNotFoundError("not cached")
        if repo_id == "org/gone":
            raise http_error(hub.errors.RepositoryNotFoundError, "404 Repository Not Found\nlong body", 404)
        raise http_error(hub.errors.RevisionNotFoundError, "404 Revision Not Found\nlong body", 404)

    monkeypatch.setattr(hub, "snapshot_download", fake_download)
    with pytest.raises(ConfigError, match=r"^model org/gone not found on the Hugging Face Hub"):
        resolve_folder("org/gone")
    with pytest.raises(ConfigError, match=r"^revision 'v9' not found in Hugging Face Hub repo org/tiny$"):
        resolve_folder("org/tiny@v9")


def test_generate_cli_takes_a_hub_id(cache, model_dir, tmp_path):
    from motioncraft.cli.main import main

    add_to_cache(cache, "org/tiny", model_dir, COMMIT)
    out = tmp_path / "out"
    code = main(
        [
            "generate",
            "--model",
            "org/tiny",
            "--text",
            "a person waves",
            "--seconds",
            "0.5",
            "--steps",
            "2",
            "--format",
            "npz,glb",
            "--no-progress",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert (out / "motion.glb").is_file()
    assert json.loads((out / "motion.json").read_text())["checkpoints"]["model"].endswith(COMMIT)


# -- push ----------------------------------------------------------------------------------------------
class FakeApi:
    """Records what ``push_folder`` asks of ``HfApi`` and keeps the uploaded files (no network)."""

    def __init__(self, fail: Exception | None = None):
        self.calls: list[tuple] = []
        self.files: dict[str, bytes] = {}
        self.fail = fail

    def create_repo(self, repo_id, *, repo_type, private, exist_ok):
        self.calls.append(("create_repo", repo_id, repo_type, private, exist_ok))
        if self.fail is not None:
            raise self.fail
        return f"https://huggingface.co/{repo_id}"

    def create_branch(self, repo_id, *, branch, repo_type, exist_ok):
        self.calls.append(("create_branch", repo_id, branch))

    def upload_folder(self, *, folder_path, repo_id, repo_type, revision, commit_message):
        self.calls.append(("upload_folder", repo_id, revision, commit_message))
        self.files = {p.name: p.read_bytes() for p in Path(folder_path).iterdir()}

        class Commit:
            commit_url = f"https://huggingface.co/{repo_id}/commit/{COMMIT}"

        return Commit()


@pytest.fixture
def run_folder(model_dir, tmp_path):
    """A run folder as ``motioncraft fit`` leaves it: model/, logs/version_0/config.yaml, trained on a dataset."""
    run = tmp_path / "runs" / "t2m"
    shutil.copytree(model_dir, run / "model")
    (run / "logs" / "version_0").mkdir(parents=True)
    (run / "logs" / "version_0" / "config.yaml").write_text("seed_everything: 0\nmodel: {}\n")
    data = tmp_path / "data" / "synth"
    data.mkdir(parents=True)
    manifest = {
        "name": "synth",
        "description": "Procedural test data.",
        "licences": ["CC0-1.0 (procedurally generated)"],
        "counts": {"total": {"sequences": 12, "seconds": 7200.0}},
        "modalities": {"speech": {}},
    }
    (data / "manifest.json").write_text(json.dumps(manifest))
    config = json.loads((run / "model" / "config.json").read_text())
    config["training"] = {"global_step": 1000, "epoch": 3, "data": [str(data)]}
    (run / "model" / "config.json").write_text(json.dumps(config))
    return run


def test_push_uploads_the_model_with_a_card(run_folder):
    api = FakeApi()
    url, commit = push_folder(run_folder, "org/tiny", api=api, private=True)
    assert url == "https://huggingface.co/org/tiny" and commit.endswith(COMMIT)
    assert api.calls[0] == ("create_repo", "org/tiny", "model", True, True)
    assert set(api.files) == {"config.json", "model.safetensors", "README.md", "training_config.yaml"}
    assert api.files["model.safetensors"] == (run_folder / "model" / "model.safetensors").read_bytes()
    card = api.files["README.md"].decode()
    assert card.startswith("---\nlibrary_name: motioncraft\n")
    assert "license: apache-2.0" in card  # CC0 data: the weights may carry the code's licence
    assert 'motioncraft.load("org/tiny")' in card
    assert "| backbone.num_layers | 2 |" in card
    assert "**synth**, 12 sequences, 2.00 h, conditions: speech" in card
    assert "Licence: CC0-1.0 (procedurally generated)." in card
    assert "| global_step | 1000 |" in card
    import hashlib

    digest = hashlib.sha256(api.files["model.safetensors"]).hexdigest()
    assert f"| weights SHA-256 | {digest} |" in card


def test_pushed_repo_loads_back_by_name(run_folder, cache, tmp_path):
    api = FakeApi()
    push_folder(run_folder / "model", "org/pushed", api=api)
    pushed = tmp_path / "as-uploaded"
    pushed.mkdir()
    for name, blob in api.files.items():
        (pushed / name).write_bytes(blob)
    add_to_cache(cache, "org/pushed", pushed, COMMIT)
    assert motioncraft.load("org/pushed", device="cpu").sources["backbone_id"]


def test_push_a_branch_and_unknown_licences(branch_dirs, tmp_path):
    api = FakeApi()
    push_folder(branch_dirs["speech"], "org/tiny-speech", api=api, revision="v1")
    assert ("create_branch", "org/tiny-speech", "v1") in api.calls
    assert set(api.files) == {"branch.json", "branch.safetensors", "README.md"}
    card = api.files["README.md"].decode()
    assert "**speech** control branch" in card and "license: other" in card
    assert "does not record the training data" in card


def test_push_errors(tmp_path, run_folder):
    with pytest.raises(ConfigError, match="holds no model"):
        push_folder(tmp_path, "org/x", api=FakeApi())
    with pytest.raises(ConfigError, match="without @revision"):
        push_folder(run_folder, "org/x@v1", api=FakeApi())
    failing = FakeApi(fail=http_error(hub.errors.HfHubHTTPError, "401 Unauthorized\nInvalid credentials", 401))
    with pytest.raises(MotionCraftError, match=r"^pushing to Hugging Face Hub repo org/x failed: 401 Unauthorized$"):
        push_folder(run_folder, "org/x", api=failing)


def test_push_cli(run_folder, capsys):
    from motioncraft.cli import push

    api = FakeApi()
    assert push.main([str(run_folder), "--repo", "org/tiny", "--message", "first"], api=api) == 0
    assert "pushed to https://huggingface.co/org/tiny" in capsys.readouterr().out
    assert ("upload_folder", "org/tiny", None, "first") in api.calls
    assert push.main([str(run_folder), "--repo", "org/tiny", "--dry-run"]) == 0
    assert "## Training data" in capsys.readouterr().out
