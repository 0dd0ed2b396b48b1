"""The MC-Bench layout against docs/design.md §2 and against the MotionCraft authors' per-dataset statistics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from motioncraft.motion import layout

# docs/design.md §2, table "Motion representation".
EXPECTED_SLICES = {
    "root_orient": (0, 3),
    "pose_body": (3, 66),
    "pose_hand": (66, 156),
    "pose_jaw": (156, 159),
    "face_expr": (159, 209),
    "face_shape": (209, 309),
    "trans": (309, 312),
    "betas": (312, 322),
}

# docs/design.md §2, SMPL-X joint order (55).
_BODY_JOINT_NAMES = (
    "pelvis left_hip right_hip spine1 left_knee right_knee spine2 left_ankle right_ankle spine3 left_foot right_foot "
    "neck left_collar right_collar head left_shoulder right_shoulder left_elbow right_elbow left_wrist right_wrist "
    "jaw left_eye right_eye"
)
SMPLX_JOINT_NAMES = _BODY_JOINT_NAMES.split() + [f"{side}_hand{i}" for side in ("left", "right") for i in range(15)]

# docs/design.md §2, "The 12 body-part tokens".
EXPECTED_PART_JOINTS = {
    "head": (12, 15, 22),
    "spine": (3, 6, 9),
    "left_arm": (13, 16, 18, 20),
    "right_arm": (14, 17, 19, 21),
    "left_leg": (1, 4, 7, 10),
    "right_leg": (2, 5, 8, 11),
    "root": (0,),
    "trans": (),
    "face": (),
    "left_hand": tuple(range(25, 40)),
    "right_hand": tuple(range(40, 55)),
    "global": tuple(range(23)) + tuple(range(25, 55)),
}

STATS = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "motioncraft-stats"


def _span(name: str) -> list[int]:
    start, stop = EXPECTED_SLICES[name]
    return list(range(start, stop))


def _constant_runs(std: np.ndarray, tol: float = 1e-8) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of dims whose std is (numerically) zero."""
    flags = np.concatenate([[False], std <= tol, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(flags))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _load_std(name: str) -> np.ndarray:
    path = STATS / f"motioncraft_{name}_std.npy"
    if not path.is_file():
        pytest.skip(f"authors' stats not found at {path} (team-only sample data; docs/design.md §10)")
    std = np.load(path, allow_pickle=False)
    assert std.shape == (layout.FRAME_DIM,)
    return std


def test_slices_match_design_and_tile_the_frame() -> None:
    assert {k: (s.start, s.stop) for k, s in layout.SLICES.items()} == EXPECTED_SLICES
    stops = [0] + [s.stop for s in layout.SLICES.values()]
    assert [s.start for s in layout.SLICES.values()] == stops[:-1]
    assert stops[-1] == layout.FRAME_DIM == 322
    assert layout.FPS == 30.0


def test_joint_dims() -> None:
    assert layout.joint_dims(0) == slice(0, 3)
    assert layout.joint_dims(1) == slice(3, 6)
    assert layout.joint_dims(21) == slice(63, 66)
    assert layout.joint_dims(22) == slice(156, 159)
    assert layout.joint_dims(25) == slice(66, 69)
    assert layout.joint_dims(40) == slice(111, 114)
    assert layout.joint_dims(54) == slice(153, 156)
    for eye in (23, 24, 55, -1):
        with pytest.raises(ValueError):
            layout.joint_dims(eye)


def test_parts_names_joints_and_dims() -> None:
    assert tuple(EXPECTED_PART_JOINTS) == layout.PART_NAMES
    assert layout.NUM_PARTS == 12
    for p in layout.PARTS:
        assert p.joints == EXPECTED_PART_JOINTS[p.name], p.name
        assert p.index == layout.PART_NAMES.index(p.name)
        assert p.dim == len(p.dims)
    by = layout.PART_BY_NAME
    assert list(by["head"].dims) == [*range(36, 39), *range(45, 48), *range(156, 159)]
    assert list(by["root"].dims) == _span("root_orient") + _span("betas")
    assert list(by["trans"].dims) == _span("trans")
    assert list(by["face"].dims) == _span("face_expr") + _span("face_shape")
    assert by["face"].dim == 150
    assert list(by["left_hand"].dims) == list(range(66, 111))
    assert list(by["right_hand"].dims) == list(range(111, 156))
    assert list(by["global"].dims) == list(range(322))
    # Joint-driven parts read exactly their joints' axis-angle values.
    for name in ("head", "spine", "left_arm", "right_arm", "left_leg", "right_leg", "left_hand", "right_hand"):
        p = by[name]
        expected = [i for j in p.joints for i in range(layout.joint_dims(j).start, layout.joint_dims(j).stop)]
        assert list(p.dims) == expected, name


def test_left_and_right_follow_smplx_names() -> None:
    assert len(SMPLX_JOINT_NAMES) == 55
    # The authors' code swapped left/right; ours must follow SMPL-X joint names.
    for p in layout.PARTS:
        for side in ("left", "right"):
            if p.name.startswith(side):
                assert all(SMPLX_JOINT_NAMES[j].startswith(side) for j in p.joints), p.name


def test_local_parts_cover_every_dim_exactly_once() -> None:
    assert [p.name for p in layout.LOCAL_PARTS] == [n for n in layout.PART_NAMES if n != "global"]
    counts = np.zeros(layout.FRAME_DIM, dtype=int)
    for p in layout.LOCAL_PARTS:
        np.add.at(counts, list(p.dims), 1)
    assert (counts == 1).all()


def test_split_merge_round_trip() -> None:
    x = torch.randn(2, 5, layout.FRAME_DIM)
    parts = layout.split_parts(x)
    assert set(parts) == set(layout.PART_NAMES)
    assert parts["left_hand"].shape == (2, 5, 45)
    assert torch.equal(parts["face"], x[..., 159:309])
    assert torch.equal(parts["global"], x)
    assert torch.equal(layout.merge_parts(parts), x)
    del parts["global"]
    assert torch.equal(layout.merge_parts(parts), x)


def test_split_merge_errors() -> None:
    with pytest.raises(ValueError, match="322"):
        layout.split_parts(torch.zeros(3, 321))
    parts = layout.split_parts(torch.zeros(3, layout.FRAME_DIM))
    with pytest.raises(KeyError, match="missing face"):
        layout.merge_parts({k: v for k, v in parts.items() if k != "face"})
    parts["trans"] = torch.zeros(3, 4)
    with pytest.raises(ValueError, match="trans"):
        layout.merge_parts(parts)
    with pytest.raises(KeyError, match="expected one of"):
        layout.part("torso")


def test_dim_and_part_masks() -> None:
    assert layout.dim_mask().all() and layout.dim_mask().shape == (322,)
    body_only = layout.dim_mask(["pose_body"])
    assert body_only.nonzero().flatten().tolist() == _span("pose_body")
    no_face = layout.dim_mask({"face": False, "pose_hand": True})
    assert not no_face[159:309].any() and no_face[:159].all() and no_face[309:].all()
    parts = dict(zip(layout.PART_NAMES, layout.part_mask(no_face).tolist(), strict=True))
    assert parts == {n: n != "face" for n in layout.PART_NAMES}
    batched = layout.part_mask(torch.stack([no_face, layout.dim_mask(["trans"])]))
    assert batched.shape == (2, 12)
    assert batched[1].nonzero().flatten().tolist() == [
        layout.PART_NAMES.index("trans"),
        layout.PART_NAMES.index("global"),
    ]


def test_authors_beat2_stats_place_expressions_in_face_shape_slot() -> None:
    std = _load_std("beats2")
    # Constant: our expression slot (the authors left it empty) and betas.
    assert _constant_runs(std) == [EXPECTED_SLICES["face_expr"], EXPECTED_SLICES["betas"]]
    s = layout.SLICES
    assert (std[s["face_shape"]] > 0).all()  # their 100 expressions sit in the face-shape slot
    assert (std[s["pose_hand"]] > 0).all() and (std[s["pose_jaw"]] > 0).all()


def test_authors_finedance_stats_line_up_with_our_slices() -> None:
    std = _load_std("finedance")
    feet = (layout.joint_dims(10).start, layout.joint_dims(11).stop)  # left_foot, right_foot of pose_body
    assert feet == (30, 36)
    jaw_and_face = (layout.SLICES["pose_jaw"].start, layout.SLICES["face_shape"].stop)
    assert _constant_runs(std) == [feet, jaw_and_face, EXPECTED_SLICES["betas"]]


def test_authors_humanml3d_stats_have_nearly_static_hands() -> None:
    std = _load_std("humanml3d_align")
    s = layout.SLICES
    # AMASS rarely has finger capture: every hand dim varies less than any body dim.
    assert std[s["pose_hand"]].max() < std[s["pose_body"]].min()
    assert _constant_runs(std) == []
