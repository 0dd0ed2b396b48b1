"""Report rendering: the paper-like tables (golden layouts), number formats, counts, atomic writes."""

from __future__ import annotations

import copy
import json

import pytest

from motioncraft.errors import OutputExistsError
from motioncraft.evaluation.report import (
    RESULTS_JSON,
    RESULTS_MD,
    check_outputs,
    format_number,
    format_summary,
    render_ablation_markdown,
    render_json,
    render_markdown,
    write_results,
)


def summary(mean, ci, n=3):
    return {"mean": mean, "std": None, "ci95": ci, "n": n, "values": []}


def t2m_results() -> dict:
    """Results shaped like :func:`evaluate`'s, with the paper's T2M GT and MotionCraft-Mix figures."""
    s = summary
    return {
        "format": "motioncraft.eval-results",
        "format_version": 1,
        "task": "t2m",
        "title": "Text-to-Motion",
        "metrics": ["top1", "top2", "top3", "fid", "diversity", "mm_dist"],
        "dataset": {"name": "humanml3d", "fingerprint": "0123456789abcdef", "path": "data/hml", "split": "test"},
        "num_samples": 4384,
        "skipped": {"too_short": 12},
        "evaluator": {
            "checksum": "feedc0de",
            "describe": "evaluator feedc0de, trained on humanml3d (manifest 0123456789abcdef), layout mcbench-322-abc",
        },
        "model": {"model": "runs/t2m/model", "backbone_id": "b0b0", "branches": {}},
        "protocol": {
            "repeats": 20,
            "steps": 50,
            "sampler": "ddim",
            "seed": 0,
            "batch_size": 32,
            "diversity_pairs": 300,
            "r_precision_batch": 32,
            "window": None,
            "stride": None,
            "seeds": "repeat r uses seed 0 + r",
        },
        "rows": [
            {
                "label": "GT",
                "kind": "real",
                "metrics": {
                    "top1": s(0.6634, 0.0061),
                    "top2": s(0.807, 0.002),
                    "top3": s(0.864, 0.002),
                    "fid": s(0.0, 0.0),
                    "diversity": s(36.4231, 0.183),
                    "mm_dist": s(15.567, 0.036),
                },
                "counts": {
                    "top1": {"num_samples": 4384, "num_dropped": 0},
                    "top2": {"num_samples": 4384, "num_dropped": 0},
                    "top3": {"num_samples": 4384, "num_dropped": 0},
                    "fid": {"num_real": 4384, "num_generated": 4384},
                    "diversity": {"num_samples": 4384, "num_pairs": 300},
                    "mm_dist": {"num_samples": 4384},
                },
            },
            {
                "label": "MotionCraft",
                "kind": "generated",
                "metrics": {
                    "top1": s(0.6, 0.003),
                    "top2": s(0.747, 0.004),
                    "top3": s(0.812, None),
                    "fid": s(6.707, 0.0004),
                    "diversity": None,
                    "mm_dist": {"mean": None, "ci95": None},
                },
                "counts": {
                    "top1": {"num_samples": 4384, "num_dropped": 0},
                    "top2": {"num_samples": 4384, "num_dropped": 0},
                    "top3": {"num_samples": 4384, "num_dropped": 0},
                    "fid": {"num_real": 4384, "num_generated": 4384},
                    "diversity": {"num_samples": 4384, "num_pairs": 300},
                    "mm_dist": {},
                },
            },
        ],
        "notes": ["MM Dist: undefined in this example"],
        "created": "2025-01-02T03:04:05+00:00",
        "versions": {"motioncraft": "0.1.0", "torch": "2.4.0"},
    }


T2M_GOLDEN = """\
# MC-Bench Text-to-Motion (t2m): `humanml3d`, split `test`

| Method | R Precision Top-1 ↑ | R Precision Top-2 ↑ | R Precision Top-3 ↑ | FID ↓ | Div ↑ | MM Dist ↓ |
|:--|--:|--:|--:|--:|--:|--:|
| GT | 0.663 ± 0.006 | 0.807 ± 0.002 | 0.864 ± 0.002 | 0.000 ± 0.000 | 36.423 ± 0.183 | 15.567 ± 0.036 |
| MotionCraft | 0.600 ± 0.003 | 0.747 ± 0.004 | 0.812 | 6.707 ± 4.00e-04 | — | — |

Mean ± half-width of the 95% confidence interval over 20 repeats (Student's t, 19 degrees of freedom). GT: the real test motions scored against themselves (and their captions).

## Sample counts

| Metric | GT | MotionCraft |
|:--|:--|:--|
| R Precision | 4384 samples, 0 dropped | 4384 samples, 0 dropped |
| FID | 4384 real, 4384 generated | 4384 real, 4384 generated |
| Div | 4384 samples, 300 pairs | 4384 samples, 300 pairs |
| MM Dist | 4384 samples | — |

## Provenance

- dataset: `humanml3d` (manifest `0123456789abcdef`), split `test`: 4384 samples; left out: 12 shorter than min_frames / the window
- evaluator: evaluator feedc0de, trained on humanml3d (manifest 0123456789abcdef), layout mcbench-322-abc
- model: `runs/t2m/model` (backbone `b0b0`); branches: none
- protocol: 20 repeats (repeat r uses seed 0 + r); ddim sampler, steps: 50; fp32; generation batches of 32; R-Precision in batches of 32; Diversity over 300 random pairs (all pairs with fewer samples)
- created 2025-01-02T03:04:05+00:00 with motioncraft 0.1.0, torch 2.4.0

## Notes

- MM Dist: undefined in this example
"""


def ablation_results() -> dict:
    s = summary

    def row(name, static, dynamic, size, layers, dim, params, top1, fid):
        return {
            "name": name,
            "static_graph": static,
            "dynamic_graph": dynamic,
            "size": size,
            "num_layers": layers,
            "part_dim": dim,
            "parameters": params,
            "global_step": 400,
            "metrics": {"top1": s(top1, 0.01, 2), "fid": s(fid, 0.1, 2)},
        }

    return {
        "title": "Text-to-Motion",
        "metrics": ["top1", "fid"],
        "dataset": {"name": "synth", "split": "test"},
        "protocol": {"repeats": 2},
        "reference_size": "tiny",
        "ground_truth": {"top1": s(0.9, 0.0), "fid": s(0.0, 0.0)},
        "rows": [
            row("full", True, True, "tiny", 4, 64, 30_220_000, 0.6, 6.7),
            row("both-off", False, False, "tiny", 4, 64, 30_000_000, 0.58, 8.9),
            row("static-off", False, True, "tiny", 4, 64, 30_100_000, 0.58, 8.4),
            row("small", True, True, "small", 4, 128, 41_500_000, 0.65, 5.6),
        ],
        "created": "2025-01-02T03:04:05+00:00",
        "versions": {"motioncraft": "0.1.0"},
    }


ABLATION_GOLDEN = """\
# MotionCraft ablation: Text-to-Motion on `synth`, split `test`

Every row trained for its recipe's steps (or `--max-steps`) and scored with 2 repeats; mean ± 95% confidence half-width (Student's t). Best value of each column in bold.

## (a) Model design

| Dynamic-Spatial | Static-Spatial | Row | R Precision Top-1 ↑ | FID ↓ |
|:-:|:-:|:--|--:|--:|
| ✗ | ✗ | both-off | 0.580 ± 0.010 | 8.900 ± 0.100 |
| ✓ | ✗ | static-off | 0.580 ± 0.010 | 8.400 ± 0.100 |
| ✓ | ✓ | full | **0.600 ± 0.010** | **6.700 ± 0.100** |

## (b) Scaling

| Model (layers, D_b, params) | Row | R Precision Top-1 ↑ | FID ↓ |
|:--|:--|--:|--:|
| MotionCraft-Tiny-(4, 64, 30.22M) | full | 0.600 ± 0.010 | 6.700 ± 0.100 |
| MotionCraft-Small-(4, 128, 41.50M) | small | **0.650 ± 0.010** | **5.600 ± 0.100** |

Ground truth: R Precision Top-1 0.900 ± 0.000, FID 0.000 ± 0.000.

Training steps: full 400, both-off 400, static-off 400, small 400. Per-row results (counts, provenance): `<row>/eval/results.md`.
Created 2025-01-02T03:04:05+00:00 with motioncraft 0.1.0.
"""


def test_t2m_table_is_laid_out_like_the_paper():
    assert render_markdown(t2m_results()) == T2M_GOLDEN


def test_ablation_table_has_design_and_scaling_halves_with_the_best_in_bold():
    assert render_ablation_markdown(ablation_results()) == ABLATION_GOLDEN


def test_without_rows_of_other_sizes_there_is_no_scaling_half():
    ablation = ablation_results()
    ablation["rows"] = [r for r in ablation["rows"] if r["size"] == "tiny"]
    text = render_ablation_markdown(ablation)
    assert "## (a) Model design" in text and "## (b) Scaling" not in text


@pytest.mark.parametrize(
    ("value", "text"),
    [(None, "—"), (0.0, "0.000"), (12.3456, "12.346"), (-0.5, "-0.500"), (0.000123, "1.23e-04"), (1e-9, "1.00e-09")],
)
def test_numbers_have_three_decimals_or_a_scientific_form(value, text):
    assert format_number(value) == text


def test_summaries_show_the_interval_when_there_is_one():
    assert format_summary(summary(0.5, 0.01)) == "0.500 ± 0.010"
    assert format_summary(summary(0.5, None, n=1)) == "0.500"
    assert format_summary(summary(None, None)) == "—" and format_summary(None) == "—"


def test_s2g_counts_keep_one_line_per_metric_and_skip_the_r_precision_protocol():
    results = t2m_results()
    results.update(task="s2g", title="Speech-to-Gesture", metrics=["fid_h", "face_l2"], evaluator=None)
    results["protocol"].update(window=64, stride=64)
    for row in results["rows"]:
        row["metrics"] = {"fid_h": summary(1.0, 0.1), "face_l2": summary(2e-5, 1e-6)}
        row["counts"] = {
            "fid_h": {"num_real": 12, "num_generated": 12},
            "face_l2": {"num_values": 38400, "num_sequences": 12},
        }
    text = render_markdown(results)
    assert "| Method | FID_H ↓ | Face L2 ↓ |" in text
    assert "| Face L2 | 38400 values, 12 sequences | 38400 values, 12 sequences |" in text
    assert "| 2.00e-05 ± 1.00e-06 |" in text
    assert "windows of 64 frames every 64" in text and "- evaluator: not used" in text
    assert "R-Precision" not in text


def test_results_are_written_atomically_and_not_overwritten(tmp_path):
    results = t2m_results()
    json_path, md_path = write_results(results, tmp_path / "out")
    assert json.loads(json_path.read_text()) == results
    assert md_path.read_text() == T2M_GOLDEN
    with pytest.raises(OutputExistsError, match="--overwrite"):
        write_results(results, tmp_path / "out")
    with pytest.raises(OutputExistsError):
        check_outputs(tmp_path / "out", overwrite=False)
    changed = copy.deepcopy(results)
    changed["rows"][1]["label"] = "Other"
    write_results(changed, tmp_path / "out", overwrite=True)
    assert "| Other |" in (tmp_path / "out" / RESULTS_MD).read_text()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [RESULTS_JSON, RESULTS_MD]  # no temporaries


def test_json_refuses_nan():
    results = t2m_results()
    results["rows"][0]["metrics"]["fid"]["mean"] = float("nan")
    with pytest.raises(ValueError):
        render_json(results)


def test_model_space_rows_get_their_own_table_and_stay_out_of_the_design_and_scaling_halves():
    ablation = ablation_results()
    default = {"canonical_windows": True, "root_encoding": "velocity", "velocity_loss_weight": 1.0, "loss_weights": {}}
    for r in ablation["rows"]:
        r["model_space"] = dict(default)
    paper = dict(
        ablation["rows"][0], name="space-paper", metrics={"top1": summary(0.5, 0.01, 2), "fid": summary(9.0, 0.1, 2)}
    )
    paper["model_space"] = {
        "canonical_windows": False,
        "root_encoding": "absolute",
        "velocity_loss_weight": 0.0,
        "loss_weights": {"trans": 10.0},
        "prediction": "v",
    }
    ablation["rows"].append(paper)
    text = render_ablation_markdown(ablation)
    design, space = text.split("## (c) Model space and loss")
    assert "space-paper" not in design.split("Ground truth")[0]
    assert "| ✓ | velocity | 1 | — | x0 | full | **0.600 ± 0.010** | **6.700 ± 0.100** |" in space
    assert "| ✗ | absolute | 0 | trans 10 | v | space-paper | 0.500 ± 0.010 | 9.000 ± 0.100 |" in space
    # without model-space rows there is no such table (and older ablation.json files have no model_space)
    assert "(c)" not in render_ablation_markdown(ablation_results())
