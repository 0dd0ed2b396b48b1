"""The Hugging Face model card (``README.md``) written for a model or branch folder by ``motioncraft push``.

It is built only from what the folder and its run record: the architecture (``config.json`` /
``branch.json``), the weights' size and SHA-256, the training data (each dataset's ``manifest.json``, when
the folder the run trained on still exists: name, description, size and licences), the training run
(steps, epoch, the LightningCLI config saved in the run's logs) and the software versions. What cannot be
found is said so, never guessed.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from motioncraft import __version__

__all__ = ["CardFacts", "card_facts", "model_card"]

#: dataset licences under which the weights may be shared without the data's own restrictions
_PERMISSIVE = ("CC0", "Apache", "MIT", "CC-BY-4.0", "BSD")


@dataclass
class CardFacts:
    """What the card says, gathered from the folder (see :func:`card_facts`)."""

    kind: str  # "model" or "branch"
    config: dict[str, Any]
    weights: Path
    weights_sha256: str
    weights_bytes: int
    datasets: list[dict[str, Any]] = field(default_factory=list)
    training_config: Path | None = None


def card_facts(folder: Path, kind: str, config: dict[str, Any], weights: Path, run_folder: Path | None) -> CardFacts:
    """Collect the card's facts for a model/branch ``folder`` (``config`` parsed, ``weights`` its file)."""
    digest = hashlib.sha256()
    with open(weights, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    facts = CardFacts(kind, config, weights, digest.hexdigest(), weights.stat().st_size)
    training = config.get("training", {}) if isinstance(config.get("training"), dict) else {}
    data_dirs = training.get("data") or config.get("config", {}).get("data") or []
    for entry in data_dirs if isinstance(data_dirs, list) else [data_dirs]:
        facts.datasets.append(_dataset(Path(str(entry))))
    if run_folder is not None:
        saved = sorted(run_folder.glob("logs/version_*/config.yaml"), key=lambda p: p.stat().st_mtime)
        facts.training_config = saved[-1] if saved else None
    return facts


def _dataset(path: Path) -> dict[str, Any]:
    manifest = path / "manifest.json"
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {"name": path.name, "path": str(path), "found": False}
    counts = data.get("counts", {}).get("total", {})
    return {
        "name": data.get("name", path.name),
        "path": str(path),
        "found": True,
        "description": data.get("description", ""),
        "licences": list(data.get("licences", [])),
        "sequences": counts.get("sequences"),
        "hours": None if counts.get("seconds") is None else counts["seconds"] / 3600,
        "modalities": sorted(data.get("modalities", {})),
    }


def model_card(facts: CardFacts, repo_id: str) -> str:
    """The card's Markdown text with Hub metadata (YAML front matter)."""
    licences = [lic for d in facts.datasets for lic in d.get("licences", [])]
    known = bool(facts.datasets) and all(d["found"] for d in facts.datasets)
    permissive = known and all(any(p.lower() in lic.lower() for p in _PERMISSIVE) for lic in licences)
    front = [
        "---",
        "library_name: motioncraft",
        "pipeline_tag: text-to-3d" if facts.kind == "model" else None,
        "license: apache-2.0" if permissive else "license: other",
        None if permissive else "license_name: training-data-terms",
        "tags: [motioncraft, motion-generation, smpl-x, whole-body]",
        "---",
    ]
    lines = [line for line in front if line is not None]
    lines += ["", f"# {repo_id.split('/')[-1]}", "", _summary(facts), "", "## Use", "", *_usage(facts, repo_id)]
    lines += ["", "## Architecture", "", *_table(_architecture(facts))]
    lines += ["", "## Training data", "", *_data_section(facts)]
    lines += ["", "## Training", "", *_training_section(facts)]
    lines += ["", "## Provenance", "", *_table(_provenance(facts))]
    lines += ["", "## Licence", "", *_licence_section(facts, permissive, licences)]
    return "\n".join(lines) + "\n"


def _summary(facts: CardFacts) -> str:
    if facts.kind == "model":
        return (
            "A MotionCraft (AAAI 2025) text-to-motion backbone (stage 1): whole-body "
            "SMPL-X motion (body, fingers, face, root) at 30 fps from text, with classifier-free guidance."
        )
    modality = facts.config.get("modality", "?")
    return (
        f"A MotionCraft **{modality}** control branch (stage 2) for the backbone `{facts.config.get('backbone_id')}`: "
        f"load it together with that backbone to drive motion from {modality}. It needs the plugin "
        f"`{facts.config.get('plugin', {}).get('distribution', '?')}` installed."
    )


def _usage(facts: CardFacts, repo_id: str) -> list[str]:
    if facts.kind == "model":
        python = f'mc = motioncraft.load("{repo_id}")\nmotion = mc.generate(text="a person waves", seconds=4)'
        shell = f'motioncraft generate --model {repo_id} --text "a person waves" --format npz,bvh,glb,mp4 --out out'
        serve = f"motioncraft serve --model {repo_id}"
    else:
        modality = facts.config.get("modality", "MODALITY")
        python = (
            f'mc = motioncraft.load("BACKBONE/REPO", branches=["{repo_id}"])\n'
            f'motion = mc.generate(text="a person is talking", {modality}="clip.wav")'
        )
        shell = f"motioncraft generate --model BACKBONE/REPO --branch {repo_id} --{modality} clip.wav --out out"
        serve = f"motioncraft serve --model BACKBONE/REPO --branch {repo_id}"
    return ["```python", "import motioncraft", "", python, "```", "", "```bash", shell, serve, "```"]


def _flat(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        for key, item in value.items():
            _flat(f"{prefix}.{key}" if prefix else str(key), item, out)
    elif not isinstance(value, list | tuple) or len(value) <= 8:
        out[prefix] = value


def _architecture(facts: CardFacts) -> dict[str, Any]:
    rows: dict[str, Any] = {}
    if facts.kind == "model":
        _flat("backbone", facts.config.get("model", {}).get("backbone", {}), rows)
        _flat("text", facts.config.get("model", {}).get("text", {}), rows)
        _flat("diffusion", facts.config.get("diffusion", {}), rows)
    else:
        for key in (
            "modality",
            "num_blocks",
            "cond_dim",
            "part_dim",
            "scale",
            "feature_dim",
            "feature_rate",
            "motion_fps",
        ):
            rows[key] = facts.config.get(key)
        rows["encoder"] = facts.config.get("encoder", {}).get("class")
        _flat("encoder.args", facts.config.get("encoder", {}).get("args", {}), rows)
    rows["weights"] = f"{facts.weights.name}, {facts.weights_bytes / 1e6:.2f} MB"
    return rows


def _data_section(facts: CardFacts) -> list[str]:
    if not facts.datasets:
        return ["The folder does not record the training data."]
    lines = []
    for d in facts.datasets:
        if not d["found"]:
            lines.append(
                f"* `{d['name']}` (trained from `{d['path']}`; its manifest was not found when pushing, "
                "so its size and licence are unknown here)"
            )
            continue
        size = "" if d["sequences"] is None else f", {d['sequences']} sequences"
        hours = "" if d["hours"] is None else f", {d['hours']:.2f} h"
        modalities = f", conditions: {', '.join(d['modalities'])}" if d["modalities"] else ""
        lines.append(f"* **{d['name']}**{size}{hours}{modalities}. {d['description']}".rstrip())
        lines.append(f"  Licence: {'; '.join(d['licences']) or 'not recorded'}.")
    return lines


def _training_section(facts: CardFacts) -> list[str]:
    training = facts.config.get("training", {}) if isinstance(facts.config.get("training"), dict) else {}
    run = facts.config.get("config", {}) if facts.kind == "branch" else {}
    rows = {k: v for k, v in {**training, **run}.items() if k != "data" and not isinstance(v, dict | list)}
    lines = _table(rows) if rows else ["The folder does not record training steps."]
    if facts.training_config is not None:
        lines += [
            "",
            "The full training configuration (LightningCLI, recipe with every override) is "
            "`training_config.yaml` in this repo.",
        ]
    return lines


def _provenance(facts: CardFacts) -> dict[str, Any]:
    return {
        "format": f"{facts.config.get('format')} v{facts.config.get('format_version')}",
        "written by motioncraft": facts.config.get("motioncraft_version"),
        "pushed with motioncraft": __version__,
        "backbone_id": facts.config.get("backbone_id"),
        "weights SHA-256": facts.weights_sha256,
        "plugin": None if facts.kind == "model" else json.dumps(facts.config.get("plugin", {}), sort_keys=True),
    }


def _licence_section(facts: CardFacts, permissive: bool, licences: list[str]) -> list[str]:
    code = "MotionCraft's code is Apache-2.0."
    if permissive:
        return [
            f"{code} The training data is under {', '.join(dict.fromkeys(licences))}; these weights are "
            "shared under Apache-2.0."
        ]
    listed = "; ".join(dict.fromkeys(licences)) if licences else "not recorded"
    return [
        f"{code} These weights were trained on data whose licence ({listed}) may restrict their use (e.g. "
        "non-commercial research only for AMASS/HumanML3D, BEAT2 and FineDance): the training data's terms "
        "apply to the weights. Check them before using this model."
    ]


def _table(rows: Mapping[str, Any]) -> list[str]:
    out = ["| | |", "|---|---|"]
    for key, value in rows.items():
        if value is None:
            continue
        text = json.dumps(value) if isinstance(value, list | tuple | bool) else str(value)
        out.append(f"| {key} | {text.replace('|', '/')} |")
    return out
