"""Models and branches by name on the Hugging Face Hub: ``org/name[@revision]`` -> a local folder.

    folder = resolve_folder("motioncraft/tiny-synth@v1")   # cache first, download only if missing
    motioncraft.load("motioncraft/tiny-synth", branches=["motioncraft/tiny-synth-speech"])

A path that exists on disk always wins over a Hub id of the same spelling. A Hub id is looked up in the
Hugging Face cache first (``HF_HUB_CACHE`` / ``HF_HOME``, the same cache ``transformers`` uses); only when
it is not there, and ``HF_HUB_OFFLINE`` is not set, is the repo downloaded (its model/branch files, the card
and the training config, nothing else). Every failure is one :class:`~motioncraft.errors.ConfigError` line
naming the repo and revision.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from motioncraft.errors import ConfigError, MotionCraftError

__all__ = ["HUB_FILES", "HubRef", "find_pushable", "is_hub_id", "parse_hub_id", "push_folder", "resolve_folder"]

#: files fetched from a repo: the model / branch folder formats, the card and the training config
HUB_FILES = ("config.json", "model.safetensors", "branch.json", "branch.safetensors", "README.md", "*.yaml")
_REPO_PART = r"[A-Za-z0-9](?:[A-Za-z0-9._-]{0,94}[A-Za-z0-9])?"
_HUB_ID = re.compile(rf"^(?P<repo>{_REPO_PART}/{_REPO_PART})(?:@(?P<revision>[A-Za-z0-9._/-]{{1,200}}))?$")


class HubRef(tuple):
    """``(repo_id, revision)``; revision None means the default branch."""

    __slots__ = ()

    def __new__(cls, repo_id: str, revision: str | None = None) -> HubRef:
        return super().__new__(cls, (repo_id, revision))

    @property
    def repo_id(self) -> str:
        return self[0]

    @property
    def revision(self) -> str | None:
        return self[1]

    def __str__(self) -> str:
        return self.repo_id + (f"@{self.revision}" if self.revision else "")


def is_hub_id(ref: str | os.PathLike[str]) -> bool:
    """Whether ``ref`` is spelled like ``org/name[@revision]`` (and is not an existing path)."""
    text = os.fspath(ref)
    return not Path(text).exists() and _HUB_ID.match(text) is not None and not text.startswith((".", "/", "~"))


def parse_hub_id(ref: str) -> HubRef:
    """``"org/name@rev"`` -> ``HubRef("org/name", "rev")``; anything else is a :class:`ConfigError`."""
    match = _HUB_ID.match(ref)
    if match is None:
        raise ConfigError(f"{ref!r} is neither an existing folder nor a Hugging Face Hub id org/name[@revision]")
    return HubRef(match["repo"], match["revision"])


def resolve_folder(ref: str | os.PathLike[str], *, what: str = "model") -> Path:
    """The local folder for ``ref``: an existing path as given, else a Hub id resolved through the cache.

    ``what`` (``"model"``, ``"branch"``) only words the error messages.
    """
    path = Path(os.fspath(ref)).expanduser()
    if path.exists() or not is_hub_id(ref):
        return path
    hub = _hub()
    repo = parse_hub_id(os.fspath(ref))
    try:
        return Path(
            hub.snapshot_download(
                repo.repo_id, revision=repo.revision, allow_patterns=list(HUB_FILES), local_files_only=True
            )
        )
    except hub.errors.LocalEntryNotFoundError:
        pass
    if _offline():
        raise ConfigError(
            f"{what} {repo} is not in the Hugging Face cache ({_cache_dir()}) and HF_HUB_OFFLINE is set; "
            "download it once online, or pass a local folder"
        )
    try:
        return Path(hub.snapshot_download(repo.repo_id, revision=repo.revision, allow_patterns=list(HUB_FILES)))
    except hub.errors.RevisionNotFoundError:
        raise ConfigError(f"revision {repo.revision!r} not found in Hugging Face Hub repo {repo.repo_id}") from None
    except hub.errors.RepositoryNotFoundError:
        raise ConfigError(
            f"{what} {repo.repo_id} not found on the Hugging Face Hub (private repos need 'hf auth login')"
        ) from None
    except (hub.errors.LocalEntryNotFoundError, hub.errors.HfHubHTTPError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"cannot download {what} {repo} from the Hugging Face Hub ({first})") from None


def find_pushable(folder: str | os.PathLike[str]) -> tuple[Path, str, Path | None]:
    """``(model/branch folder, "model" | "branch", run folder or None)`` for a run folder or the folder itself."""
    from motioncraft.checkpoints.branch import BRANCH_CONFIG
    from motioncraft.checkpoints.bundle import BUNDLE_CONFIG

    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError("is not a folder; give a run folder (…/runs/NAME) or its model/ or branch/", path=folder)
    for sub, name, kind in (
        ("", BUNDLE_CONFIG, "model"),
        ("", BRANCH_CONFIG, "branch"),
        ("model", BUNDLE_CONFIG, "model"),
        ("branch", BRANCH_CONFIG, "branch"),
    ):
        if (folder / sub / name).is_file():
            return folder / sub, kind, (folder if sub else folder.parent)
    raise ConfigError(
        "holds no model (config.json) or branch (branch.json), nor a model/ or branch/ folder", path=folder
    )


def push_folder(
    folder: str | os.PathLike[str],
    repo_id: str,
    *,
    private: bool = False,
    revision: str | None = None,
    commit_message: str | None = None,
    api: Any = None,
) -> tuple[str, str]:
    """Upload a model or branch folder with a generated model card; returns ``(repo url, commit url)``.

    ``folder`` is a run folder (with ``model/`` or ``branch/``) or that folder itself. The repo is created
    if missing. Uploaded: the weights, their config, ``README.md`` (:mod:`.model_card`) and, when the run
    saved one, ``training_config.yaml``. ``api``: an :class:`huggingface_hub.HfApi` (default: a new one,
    authenticated as ``hf auth login`` or ``HF_TOKEN`` set up).
    """
    from motioncraft.checkpoints.branch import BRANCH_WEIGHTS, read_branch_config
    from motioncraft.checkpoints.bundle import BUNDLE_WEIGHTS, read_bundle_config
    from motioncraft.checkpoints.model_card import card_facts, model_card
    from motioncraft.io.atomic import atomic_write_text

    repo = parse_hub_id(repo_id)
    if repo.revision is not None:
        raise ConfigError(f"--repo takes org/name without @revision (got {repo_id!r}); use --revision for a branch")
    source, kind, run = find_pushable(folder)
    read = read_bundle_config if kind == "model" else read_branch_config
    source, config = read(source)
    weights = source / (BUNDLE_WEIGHTS if kind == "model" else BRANCH_WEIGHTS)
    facts = card_facts(source, kind, config, weights, run)
    if api is None:
        api = _hub().HfApi()
    staging = Path(tempfile.mkdtemp(prefix="motioncraft-push-"))
    try:
        for path in (weights, source / ("config.json" if kind == "model" else "branch.json")):
            _link_or_copy(path, staging / path.name)
        if facts.training_config is not None:
            shutil.copyfile(facts.training_config, staging / "training_config.yaml")
        atomic_write_text(staging / "README.md", model_card(facts, repo.repo_id))
        try:
            url = api.create_repo(repo.repo_id, repo_type="model", private=private, exist_ok=True)
            if revision is not None:
                api.create_branch(repo.repo_id, branch=revision, repo_type="model", exist_ok=True)
            commit = api.upload_folder(
                folder_path=str(staging),
                repo_id=repo.repo_id,
                repo_type="model",
                revision=revision,
                commit_message=commit_message or f"Upload MotionCraft {kind} with motioncraft push",
            )
        except (_hub().errors.HfHubHTTPError, OSError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise MotionCraftError(f"pushing to Hugging Face Hub repo {repo.repo_id} failed: {first}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return str(url), str(getattr(commit, "commit_url", commit))


def _link_or_copy(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


def _offline() -> bool:
    return os.environ.get("HF_HUB_OFFLINE", "").strip().upper() in {"1", "ON", "YES", "TRUE"}


def _cache_dir() -> str:
    from huggingface_hub import constants

    return str(constants.HF_HUB_CACHE)


def _hub():
    try:
        import huggingface_hub
        import huggingface_hub.errors  # noqa: F401  (the exception types used above)
    except ImportError:  # pragma: no cover - transformers depends on it
        raise MotionCraftError("models by Hub id need huggingface_hub: pip install huggingface_hub") from None
    return huggingface_hub
