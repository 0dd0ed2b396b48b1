from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from motioncraft.errors import ConfigError
from motioncraft.geometry import rotations as rot

CONVENTIONS = ("columns", "rows")


def _skew(v: torch.Tensor) -> torch.Tensor:
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], -1).unflatten(-1, (3, 3))


def _expm(v: torch.Tensor) -> torch.Tensor:
    """Independent oracle: the matrix exponential of the axis-angle's skew matrix."""
    return torch.linalg.matrix_exp(_skew(v))


def _axes(n: int, gen: torch.Generator) -> torch.Tensor:
    return F.normalize(torch.randn(n, 3, generator=gen, dtype=torch.float64), dim=-1)


@pytest.fixture
def gen() -> torch.Generator:
    return torch.Generator().manual_seed(0)


@pytest.fixture
def rotvecs(gen) -> torch.Tensor:
    """Generic, near-identity and near-pi (but < pi) rotations, float64."""
    n = 64
    generic = torch.rand(n, 1, generator=gen, dtype=torch.float64) * (math.pi - 0.01)
    tiny = torch.logspace(-12, -4, n, dtype=torch.float64)[:, None]
    near_pi = math.pi - torch.logspace(-7, -2, n, dtype=torch.float64)[:, None]
    angles = torch.cat([generic, tiny, near_pi, torch.zeros(1, 1, dtype=torch.float64)])
    return _axes(len(angles), gen) * angles


def test_axis_angle_to_matrix_matches_matrix_exponential(rotvecs):
    torch.testing.assert_close(rot.axis_angle_to_matrix(rotvecs), _expm(rotvecs), atol=1e-12, rtol=0)


def test_axis_angle_matrix_round_trip(rotvecs):
    torch.testing.assert_close(rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(rotvecs)), rotvecs, atol=1e-9, rtol=0)


def test_matrix_to_axis_angle_near_zero_keeps_relative_precision(gen):
    v = _axes(8, gen) * 1e-9
    out = rot.matrix_to_axis_angle(_expm(v))
    torch.testing.assert_close(out, v, atol=1e-18, rtol=1e-6)


def test_near_pi_is_stable_and_exactly_pi_gives_an_equivalent_vector(gen):
    axes = _axes(16, gen)
    near = axes * (math.pi - 1e-6)
    torch.testing.assert_close(rot.matrix_to_axis_angle(_expm(near)), near, atol=1e-8, rtol=0)
    exact = axes * math.pi
    back = rot.matrix_to_axis_angle(_expm(exact))
    torch.testing.assert_close(back.norm(dim=-1), torch.full((16,), math.pi, dtype=torch.float64))
    torch.testing.assert_close(_expm(back), _expm(exact), atol=1e-9, rtol=0)
    # same axis up to sign
    torch.testing.assert_close((back * axes).sum(-1).abs(), torch.full((16,), math.pi, dtype=torch.float64))


def test_angles_above_pi_come_back_on_the_shortest_arc():
    v = torch.tensor([[0.0, 0.0, 1.5 * math.pi]], dtype=torch.float64)
    out = rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(v))
    torch.testing.assert_close(out, torch.tensor([[0.0, 0.0, -0.5 * math.pi]], dtype=torch.float64))


@pytest.mark.parametrize("scalar_first", [False, True])
def test_quaternion_round_trips(rotvecs, scalar_first):
    q = rot.axis_angle_to_quaternion(rotvecs, scalar_first=scalar_first)
    torch.testing.assert_close(rot.quaternion_to_axis_angle(q, scalar_first=scalar_first), rotvecs, atol=1e-9, rtol=0)
    mats = _expm(rotvecs)
    q2 = rot.matrix_to_quaternion(mats, scalar_first=scalar_first)
    torch.testing.assert_close(rot.quaternion_to_matrix(q2, scalar_first=scalar_first), mats, atol=1e-12, rtol=0)
    torch.testing.assert_close(rot.quaternion_to_matrix(-q2, scalar_first=scalar_first), mats, atol=1e-12, rtol=0)


def test_quaternion_component_order_is_explicit():
    quarter_turn_z = torch.tensor([0.0, 0.0, math.pi / 2], dtype=torch.float64)
    s = math.sqrt(0.5)
    xyzw = rot.axis_angle_to_quaternion(quarter_turn_z)
    wxyz = rot.axis_angle_to_quaternion(quarter_turn_z, scalar_first=True)
    torch.testing.assert_close(xyzw, torch.tensor([0.0, 0.0, s, s], dtype=torch.float64))
    torch.testing.assert_close(wxyz, torch.tensor([s, 0.0, 0.0, s], dtype=torch.float64))
    torch.testing.assert_close(rot.wxyz_to_xyzw(wxyz), xyzw)
    torch.testing.assert_close(rot.xyzw_to_wxyz(xyzw), wxyz)


def test_quaternions_are_normalised_before_use(rotvecs):
    q = rot.axis_angle_to_quaternion(rotvecs) * 3.0
    torch.testing.assert_close(rot.quaternion_to_matrix(q), _expm(rotvecs), atol=1e-12, rtol=0)
    torch.testing.assert_close(rot.quaternion_to_axis_angle(q), rotvecs, atol=1e-9, rtol=0)


def test_rot6d_layouts_are_the_named_columns_and_rows():
    m = torch.arange(9, dtype=torch.float64).reshape(3, 3)
    torch.testing.assert_close(rot.matrix_to_rot6d(m, convention="columns"), m[:, :2].T.flatten())
    torch.testing.assert_close(rot.matrix_to_rot6d(m, convention="rows"), m[:2, :].flatten())
    assert rot.matrix_to_rot6d(m, convention="columns").tolist() == [0, 3, 6, 1, 4, 7]
    assert rot.matrix_to_rot6d(m, convention="rows").tolist() == [0, 1, 2, 3, 4, 5]


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_rot6d_round_trips(rotvecs, convention):
    mats = _expm(rotvecs)
    d6 = rot.matrix_to_rot6d(mats, convention=convention)
    assert d6.shape == (len(rotvecs), 6)
    torch.testing.assert_close(rot.rot6d_to_matrix(d6, convention=convention), mats, atol=1e-12, rtol=0)
    d6_aa = rot.axis_angle_to_rot6d(rotvecs, convention=convention)
    torch.testing.assert_close(rot.rot6d_to_axis_angle(d6_aa, convention=convention), rotvecs, atol=1e-9, rtol=0)


def _pytorch3d_rotation_6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    # PyTorch3D's published formula: Gram-Schmidt, results stacked as rows
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = F.normalize(a1, dim=-1)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    return torch.stack((b1, b2, torch.cross(b1, b2, dim=-1)), dim=-2)


def _zhou_ortho6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    # Zhou et al.'s reference decoder: x, z = x cross y_raw, y = z cross x, stacked as columns
    x = F.normalize(d6[..., :3], dim=-1)
    z = F.normalize(torch.cross(x, d6[..., 3:], dim=-1), dim=-1)
    y = torch.cross(z, x, dim=-1)
    return torch.stack((x, y, z), dim=-1)


def test_rot6d_decoders_match_the_published_references_on_unnormalised_input(gen):
    d6 = torch.randn(32, 6, generator=gen, dtype=torch.float64) * 2.0
    torch.testing.assert_close(rot.rot6d_to_matrix(d6, convention="rows"), _pytorch3d_rotation_6d_to_matrix(d6))
    torch.testing.assert_close(rot.rot6d_to_matrix(d6, convention="columns"), _zhou_ortho6d_to_matrix(d6))
    out = rot.rot6d_to_matrix(d6, convention="columns")
    torch.testing.assert_close(out @ out.mT, torch.eye(3, dtype=torch.float64).expand(32, 3, 3))
    torch.testing.assert_close(torch.linalg.det(out), torch.ones(32, dtype=torch.float64))


def test_the_two_rot6d_conventions_differ_by_a_transpose(rotvecs):
    mats = _expm(rotvecs[:64])  # generic rotations
    rows = rot.matrix_to_rot6d(mats, convention="rows")
    cols = rot.matrix_to_rot6d(mats, convention="columns")
    assert (rows - cols).abs().amax(-1).min() > 1e-3
    torch.testing.assert_close(rows, rot.matrix_to_rot6d(mats.mT, convention="columns"))
    # decoding with the wrong convention silently yields the inverse rotation
    torch.testing.assert_close(rot.rot6d_to_matrix(rows, convention="columns"), mats.mT, atol=1e-12, rtol=0)


def test_unknown_rot6d_convention_is_a_config_error():
    with pytest.raises(ConfigError, match="columns, rows"):
        rot.matrix_to_rot6d(torch.eye(3), convention="cols")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"\(\.\.\., 6\)"):
        rot.rot6d_to_matrix(torch.zeros(3, 5), convention="rows")


def test_compose_axis_angle_multiplies_left_to_right(gen):
    a, b, c = (_axes(8, gen) * torch.rand(8, 1, generator=gen, dtype=torch.float64) * 3 for _ in range(3))
    out = rot.compose_axis_angle(a, b, c)
    torch.testing.assert_close(_expm(out), _expm(a) @ _expm(b) @ _expm(c), atol=1e-12, rtol=0)
    assert not torch.allclose(_expm(out), _expm(c) @ _expm(b) @ _expm(a))
    long_way = torch.tensor([0.0, 0.0, 1.5 * math.pi], dtype=torch.float64)
    torch.testing.assert_close(rot.compose_axis_angle(long_way), torch.tensor([0.0, 0.0, -0.5 * math.pi]).double())
    with pytest.raises(ValueError):
        rot.compose_axis_angle()


def test_nearest_rotation_keeps_rotations_and_projects_averages_onto_them(rotvecs):
    matrices = _expm(rotvecs)
    torch.testing.assert_close(rot.nearest_rotation(matrices), matrices, atol=1e-12, rtol=0)
    # the mean of two rotations about one axis is that axis's rotation by the mean angle, scaled down: projected,
    # it is the rotation by the mean angle
    axis = torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
    mean = (_expm(axis * 0.2) + _expm(axis * 1.0)) / 2
    torch.testing.assert_close(rot.nearest_rotation(mean), _expm(axis * 0.6), atol=1e-12, rtol=0)
    # a reflection-like average still comes back with determinant +1
    flipped = rot.nearest_rotation(-matrices)
    torch.testing.assert_close(torch.linalg.det(flipped), torch.ones(len(rotvecs), dtype=torch.float64))


def _geodesic(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return rot.matrix_to_axis_angle(_expm(a).mT @ _expm(b)).norm(dim=-1)


def test_slerp_endpoints_and_constant_speed(gen):
    a = _axes(16, gen) * 1.0
    b = _axes(16, gen) * 2.0
    torch.testing.assert_close(_expm(rot.slerp_axis_angle(a, b, 0.0)), _expm(a), atol=1e-12, rtol=0)
    torch.testing.assert_close(_expm(rot.slerp_axis_angle(a, b, 1.0)), _expm(b), atol=1e-12, rtol=0)
    w = torch.rand(16, generator=gen, dtype=torch.float64)  # element-wise weights
    mid = rot.slerp_axis_angle(a, b, w)
    total = _geodesic(a, b)
    torch.testing.assert_close(_geodesic(a, mid), w * total)
    torch.testing.assert_close(_geodesic(mid, b), (1 - w) * total)


def test_slerp_takes_the_shortest_path():
    a = torch.tensor([0.0, 0.0, math.radians(170)], dtype=torch.float64)
    b = torch.tensor([0.0, 0.0, math.radians(-170)], dtype=torch.float64)  # 20 degrees away through 180
    mid = rot.slerp_axis_angle(a, b, 0.5)
    torch.testing.assert_close(mid.norm(), torch.tensor(math.pi, dtype=torch.float64))
    torch.testing.assert_close(_expm(mid), _expm(torch.tensor([0.0, 0.0, math.pi], dtype=torch.float64)))


def test_batched_shapes_float32_and_finite_gradients_at_identity(gen):
    v = (torch.randn(2, 3, 4, 3, generator=gen) * 0.5).float()
    m = rot.axis_angle_to_matrix(v)
    assert m.shape == (2, 3, 4, 3, 3) and m.dtype == torch.float32
    for conv in CONVENTIONS:
        assert rot.axis_angle_to_rot6d(v, convention=conv).shape == (2, 3, 4, 6)
    torch.testing.assert_close(rot.matrix_to_axis_angle(m), v, atol=1e-5, rtol=0)
    zero = torch.zeros(5, 3, requires_grad=True)
    rot.axis_angle_to_matrix(zero).sum().backward()
    assert torch.isfinite(zero.grad).all()
    eye = torch.eye(3).repeat(5, 1, 1).requires_grad_()
    rot.matrix_to_axis_angle(eye).pow(2).sum().backward()
    assert torch.isfinite(eye.grad).all()
