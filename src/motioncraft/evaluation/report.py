"""Evaluation reports: ``results.json`` and ``results.md`` (tables laid out like the paper's), and ablation tables.

Everything here is a pure function of the results dict that :func:`motioncraft.evaluation.runner.evaluate` (or
:func:`motioncraft.evaluation.ablation.run_ablation`) returns, so a report can be re-rendered from its JSON.
Figures are ``mean ± half-width of the 95% confidence interval`` with 3 decimals (scientific notation below
0.001), ``—`` where a metric is undefined.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from motioncraft.evaluation.runner import METRICS, MetricInfo, describe_skipped
from motioncraft.evaluation.sanity import SANITY_METRICS
from motioncraft.io.atomic import atomic_write_text, ensure_writable

__all__ = [
    "ABLATION_JSON",
    "ABLATION_MD",
    "RESULTS_JSON",
    "RESULTS_MD",
    "check_outputs",
    "format_summary",
    "render_ablation_markdown",
    "render_json",
    "render_markdown",
    "results_table",
    "sanity_table",
    "travel_table",
    "write_ablation",
    "write_results",
]

RESULTS_JSON = "results.json"
RESULTS_MD = "results.md"
ABLATION_JSON = "ablation.json"
ABLATION_MD = "ablation.md"
DIGITS = 3
MISSING = "—"
#: how a sample count is named in the counts table
_COUNT_WORDS = {
    "num_samples": "samples",
    "num_dropped": "dropped",
    "num_real": "real",
    "num_generated": "generated",
    "num_pairs": "pairs",
    "num_sequences": "sequences",
    "num_skipped": "skipped",
    "num_frames": "frames",
    "num_groups": "groups",
    "num_frames_real": "real frames",
    "num_frames_generated": "generated frames",
    "num_values": "values",
}
_CHECK = {True: "✓", False: "✗"}


# ------------------------------------------------------------------------------------------------ numbers
def format_number(value: float | None, digits: int = DIGITS) -> str:
    """``value`` with ``digits`` decimals, in scientific notation when it would round to 0."""
    if value is None:
        return MISSING
    if value != 0 and abs(value) < 10.0**-digits:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}f}"


def format_summary(summary: Mapping[str, Any] | None, digits: int = DIGITS) -> str:
    """``"0.663 ± 0.006"`` from a :func:`~motioncraft.evaluation.runner.summarize` dict (no interval: the mean)."""
    if not summary or summary.get("mean") is None:
        return MISSING
    mean = format_number(summary["mean"], digits)
    return mean if summary.get("ci95") is None else f"{mean} ± {format_number(summary['ci95'], digits)}"


def _info(key: str, results: Mapping[str, Any] | None = None) -> MetricInfo:
    """How metric ``key`` is shown: a core metric's, or a plugin metric's from ``results["metric_info"]``."""
    if key in METRICS:
        return METRICS[key]
    return MetricInfo(**(results or {}).get("metric_info", {})[key])


def _header(key: str, results: Mapping[str, Any] | None = None) -> str:
    info = _info(key, results)
    return f"{info.group} {info.label} {info.arrow}" if info.group else f"{info.label} {info.arrow}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], align: Sequence[str]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _counts(counts: Mapping[str, int]) -> str:
    if not counts:
        return MISSING
    return ", ".join(f"{v} {_COUNT_WORDS.get(k, k)}" for k, v in counts.items())


# ------------------------------------------------------------------------------------------------ one run
def results_table(results: Mapping[str, Any]) -> str:
    """The main Markdown table: one row per method (GT first), one column per metric in the paper's order."""
    metrics = results["metrics"]
    rows = [[row["label"], *(format_summary(row["metrics"].get(k)) for k in metrics)] for row in results["rows"]]
    return _table(["Method", *(_header(k, results) for k in metrics)], rows, [":--", *("--:" for _ in metrics)])


def sanity_table(results: Mapping[str, Any]) -> str:
    """The motion-sanity table: one row per method (GT first), one column per sanity metric with its unit."""
    keys = results["sanity"]["metrics"]
    rows = [[row["label"], *(format_summary(row["metrics"].get(k)) for k in keys)] for row in results["rows"]]
    return _table(["Method", *(SANITY_METRICS[k].header for k in keys)], rows, [":--", *("--:" for _ in keys)])


#: travel groups listed in results.md (all of them are in results.json)
TRAVEL_ROWS = 20


def travel_table(results: Mapping[str, Any], limit: int = TRAVEL_ROWS) -> str:
    """Root travel per group of test clips: the travelling groups first (by ground-truth median), at most ``limit``."""
    travel = results["sanity"]["travel"]
    groups = sorted(travel["groups"], key=lambda g: (not g["travelling"], -g["gt_median"]))
    label = next((r["label"] for r in results["rows"] if r["kind"] == "generated"), "generated")
    rows = [
        [
            g["group"],
            str(g["num_clips"]),
            format_number(g["gt_median"]),
            format_summary(g["generated_median"]),
            format_summary(g["ratio"]),
        ]
        for g in groups[:limit]
    ]
    header = ["Group", "Clips", "GT median travel (m)", f"{label} median travel (m)", "Ratio"]
    table = _table(header, rows, [":--", "--:", "--:", "--:", "--:"])
    if len(groups) > limit:
        table += f"\n\n{len(groups) - limit} more groups in `{RESULTS_JSON}`."
    return table


def _sanity_section(results: Mapping[str, Any]) -> list[str]:
    sanity = results.get("sanity")
    if not sanity or not sanity.get("metrics"):
        return []
    step = next((r["counts"].get("root_step") for r in results["rows"] if r["counts"].get("root_step")), None)
    scored = f" over {_counts(step)}" if step else ""
    parts = [
        "## Motion sanity",
        "",
        sanity_table(results),
        "",
        f"Computed from forward kinematics of the raw motions{scored} (GT row: the real test motions, the same "
        f"for every repeat). Floor (sole level): y = {format_number(sanity['floor_y'])} m, the {sanity['floor']}"
        ". Energy: mean joint speed over the ground truth's (body: 22 joints, hands: 30 finger joints).",
    ]
    travel = sanity.get("travel")
    if travel and travel["groups"]:
        parts += [
            "",
            f"### Root travel per group of test clips (grouped by {travel['grouping']})",
            "",
            travel_table(results),
            "",
            f"Travel ratio: median over the groups whose GT median travel is at least {travel['travelling_m']} m of "
            "the generated median over the GT median.",
        ]
    return parts


def counts_table(results: Mapping[str, Any]) -> str:
    """Sample counts behind every figure (metrics of one group sharing counts are one line)."""
    lines, seen = [], set()
    for key in results["metrics"]:
        info = _info(key, results)
        name = info.group or info.label
        counts = [row["counts"].get(key, {}) for row in results["rows"]]
        if info.group and (name, json.dumps(counts, sort_keys=True)) in seen:
            continue
        seen.add((name, json.dumps(counts, sort_keys=True)))
        lines.append([name, *(_counts(c) for c in counts)])
    return _table(["Metric", *(row["label"] for row in results["rows"])], lines, [":--"] * (len(results["rows"]) + 1))


def _interval_note(results: Mapping[str, Any]) -> str:
    n = results["protocol"]["repeats"]
    if n < 2:
        return "One repeat: figures are single values without a confidence interval."
    dof = f"{n - 1} degree{'s' if n > 2 else ''} of freedom"
    return f"Mean ± half-width of the 95% confidence interval over {n} repeats (Student's t, {dof})."


def _provenance(results: Mapping[str, Any]) -> list[str]:
    data, protocol = results["dataset"], results["protocol"]
    left_out = results.get("skipped") or {}
    skipped = f"; left out: {describe_skipped(left_out)}" if left_out else ""
    window = f", windows of {protocol['window']} frames every {protocol['stride']}" if protocol.get("window") else ""
    evaluator = results.get("evaluator")
    model = results.get("model") or {}
    branches = model.get("branches") or {}
    branch_text = ", ".join(f"{m} `{p}`" for m, p in branches.items()) or "none"
    if model.get("conditioning"):
        branch_text += f" ({model['conditioning']})"
    model_text = f"`{model['model']}`" if model.get("model") else "in-memory generator"
    if model.get("backbone_id"):
        model_text += f" (backbone `{model['backbone_id']}`)"
    versions = ", ".join(f"{k} {v}" for k, v in results.get("versions", {}).items())
    ranking = f"; R-Precision in batches of {protocol['r_precision_batch']}" if "top1" in results["metrics"] else ""
    form = protocol.get("guidance_form")
    guided = f"; {form} text+control guidance" if form and branches and not model.get("conditioning") else ""
    if protocol.get("guidance"):
        guided += "; guidance " + ",".join(f"{k}={v:g}" for k, v in protocol["guidance"].items())
    if protocol.get("cleanup"):
        guided += f"; cleanup {','.join(protocol['cleanup'])}"
    return [
        f"- dataset: `{data['name']}` (manifest `{data['fingerprint']}`), split `{data['split']}`: "
        f"{results['num_samples']} samples{window}{skipped}",
        f"- evaluator: {evaluator['describe'] if evaluator else 'not used'}",
        f"- model: {model_text}; branches: {branch_text}",
        f"- protocol: {protocol['repeats']} repeats ({protocol['seeds']}); {protocol['sampler']} sampler, "
        f"steps: {protocol['steps']}; {protocol.get('precision', 'fp32')}{guided}; "
        f"generation batches of {protocol['batch_size']}{ranking}; "
        f"Diversity over {protocol['diversity_pairs']} random pairs (all pairs with fewer samples)",
        f"- created {results['created']} with {versions}",
    ]


def render_markdown(results: Mapping[str, Any]) -> str:
    """``results.md``: the table, the sample counts, the provenance and any notes."""
    data = results["dataset"]
    parts = [f"# MC-Bench {results['title']} ({results['task']}): `{data['name']}`, split `{data['split']}`", ""]
    if results["metrics"]:
        parts += [results_table(results), ""]
    parts.append(_interval_note(results) + " GT: the real test motions scored against themselves (and their captions).")
    if results["metrics"]:
        parts += ["", "## Sample counts", "", counts_table(results)]
    sanity = _sanity_section(results)
    if sanity:
        parts += ["", *sanity]
    parts += ["", "## Provenance", "", *_provenance(results)]
    if results.get("notes"):
        parts += ["", "## Notes", "", *(f"- {n}" for n in results["notes"])]
    return "\n".join(parts) + "\n"


def render_json(results: Mapping[str, Any]) -> str:
    """``results.json``: the results dict, indented, with no NaN (undefined values are ``null``)."""
    return json.dumps(results, indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def check_outputs(out_dir: str | Path, names: Sequence[str] = (RESULTS_JSON, RESULTS_MD), *, overwrite: bool) -> Path:
    """Refuse (before any work) to replace existing results unless ``overwrite``; returns the folder."""
    out_dir = Path(out_dir)
    for name in names:
        ensure_writable(out_dir / name, overwrite=overwrite)
    return out_dir


def write_results(results: Mapping[str, Any], out_dir: str | Path, *, overwrite: bool = False) -> tuple[Path, Path]:
    """Write ``results.json`` and ``results.md`` atomically into ``out_dir``; returns their paths."""
    out_dir = check_outputs(out_dir, overwrite=overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = atomic_write_text(out_dir / RESULTS_JSON, render_json(results), overwrite=overwrite)
    md_path = atomic_write_text(out_dir / RESULTS_MD, render_markdown(results), overwrite=overwrite)
    return json_path, md_path


# ------------------------------------------------------------------------------------------------ ablation
def _best(rows: Sequence[Mapping[str, Any]], key: str) -> float | None:
    means = [r["metrics"].get(key, {}).get("mean") for r in rows]
    means = [m for m in means if m is not None]
    if len(means) < 2:
        return None
    return max(means) if METRICS[key].higher_is_better else min(means)


def _cells(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> list[list[str]]:
    """Metric cells of ``rows``; the best value of each column in bold (the paper's red background)."""
    best = {k: _best(rows, k) for k in metrics}
    out = []
    for row in rows:
        cells = []
        for k in metrics:
            summary = row["metrics"].get(k)
            text = format_summary(summary)
            mean = None if not summary else summary.get("mean")
            cells.append(f"**{text}**" if best[k] is not None and mean == best[k] else text)
        out.append(cells)
    return out


def _size_label(row: Mapping[str, Any]) -> str:
    params = row["parameters"]
    amount = f"{params / 1e6:.2f}M" if params >= 1e5 else f"{params / 1e3:.1f}K"
    return f"MotionCraft-{row['size'].title()}-({row['num_layers']}, {row['part_dim']}, {amount})"


def _default_model_space(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The model space of the ``full`` row (the reference of every table), else of the first row."""
    full = next((r for r in rows if r["name"] == "full"), rows[0] if rows else {})
    return full.get("model_space")


def _space_cells(space: Mapping[str, Any] | None) -> list[str]:
    if not space:
        return ["", "", "", "", ""]
    weights = ", ".join(f"{k} {v:g}" for k, v in (space.get("loss_weights") or {}).items()) or "—"
    return [
        _CHECK[bool(space["canonical_windows"])],
        str(space["root_encoding"]),
        f"{float(space['velocity_loss_weight']):g}",
        weights,
        str(space.get("prediction", "x0")),  # ablation.json files from before the option read as the paper's x0
    ]


def render_ablation_markdown(ablation: Mapping[str, Any]) -> str:
    """The ablation table like the paper's: (a) static/dynamic graph switches, (b) model sizes (both graphs on),
    and (c) the model space and loss (canonical windows, root encoding, loss terms, prediction) of the reference size;
    (a) and (b) hold only the rows with the ``full`` row's model space."""
    metrics = ablation["metrics"]
    rows = ablation["rows"]
    reference = ablation.get("reference_size", "tiny")
    default_space = _default_model_space(rows)
    space_rows = [r for r in rows if r["size"] == reference and r["dynamic_graph"] and r["static_graph"]]
    rows = [r for r in rows if r.get("model_space", default_space) == default_space]
    design = sorted((r for r in rows if r["size"] == reference), key=lambda r: (r["dynamic_graph"], r["static_graph"]))
    scaling = sorted((r for r in rows if r["dynamic_graph"] and r["static_graph"]), key=lambda r: r["parameters"])
    headers = [_header(k) for k in metrics]
    align = ["--:"] * len(metrics)
    data = ablation["dataset"]
    parts = [
        f"# MotionCraft ablation: {ablation['title']} on `{data['name']}`, split `{data['split']}`",
        "",
        f"Every row trained for its recipe's steps (or `--max-steps`) and scored with {ablation['protocol']['repeats']} "
        "repeats; mean ± 95% confidence half-width (Student's t). Best value of each column in bold.",
    ]
    if design:
        body = [
            [_CHECK[r["dynamic_graph"]], _CHECK[r["static_graph"]], r["name"], *cells]
            for r, cells in zip(design, _cells(design, metrics), strict=True)
        ]
        table = _table(["Dynamic-Spatial", "Static-Spatial", "Row", *headers], body, [":-:", ":-:", ":--", *align])
        parts += ["", "## (a) Model design", "", table]
    if any(r["size"] != reference for r in scaling):  # the reference row alone is no scaling study
        body = [[_size_label(r), r["name"], *cells] for r, cells in zip(scaling, _cells(scaling, metrics), strict=True)]
        table = _table(["Model (layers, D_b, params)", "Row", *headers], body, [":--", ":--", *align])
        parts += ["", "## (b) Scaling", "", table]
    if any(r.get("model_space", default_space) != default_space for r in space_rows):
        body = [
            [*_space_cells(r.get("model_space", default_space)), r["name"], *cells]
            for r, cells in zip(space_rows, _cells(space_rows, metrics), strict=True)
        ]
        heads = ["Canonical windows", "Root", "L_vel weight", "Loss weights", "Prediction", "Row"]
        table = _table([*heads, *headers], body, [":-:", ":-:", "--:", ":--", ":-:", ":--", *align])
        parts += ["", "## (c) Model space and loss", "", table]
    gt = ablation.get("ground_truth")
    if gt:
        values = ", ".join(f"{_header(k)[:-2]} {format_summary(gt.get(k))}" for k in metrics)
        parts += ["", f"Ground truth: {values}."]
    steps = ", ".join(f"{r['name']} {r['global_step']}" for r in ablation["rows"])
    versions = ", ".join(f"{k} {v}" for k, v in ablation.get("versions", {}).items())
    parts += [
        "",
        f"Training steps: {steps}. Per-row results (counts, provenance): `<row>/eval/{RESULTS_MD}`.",
        f"Created {ablation['created']} with {versions}.",
    ]
    return "\n".join(parts) + "\n"


def write_ablation(ablation: Mapping[str, Any], out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``ablation.json`` and ``ablation.md`` atomically (they are rewritten as rows complete)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = atomic_write_text(out_dir / ABLATION_JSON, render_json(ablation))
    md_path = atomic_write_text(out_dir / ABLATION_MD, render_ablation_markdown(ablation))
    return json_path, md_path
