from __future__ import annotations

import pytest
import torch

from motioncraft.evaluation.metrics import FrechetDistance, frechet_distance, gaussian_stats


def _fid(real: torch.Tensor, generated: torch.Tensor, **kwargs) -> dict:
    metric = FrechetDistance(real.shape[1], **kwargs)
    metric.update(real, real=True)
    metric.update(generated, real=False)
    return metric.compute()


def test_a_set_against_itself_is_zero():
    x = torch.randn(500, 6, generator=torch.Generator().manual_seed(0)) @ torch.randn(6, 6)
    out = _fid(x, x)
    assert out["fid"].item() == pytest.approx(0.0, abs=1e-8)
    assert (out["num_real"].item(), out["num_generated"].item()) == (500, 500)


def test_diagonal_gaussians_match_the_closed_form():
    f64 = {"dtype": torch.float64}
    mu1, mu2 = torch.tensor([0.0, 1.0, -2.0], **f64), torch.tensor([0.5, -1.0, 0.0], **f64)
    var1, var2 = torch.tensor([1.0, 4.0, 0.25], **f64), torch.tensor([2.0, 1.0, 1.0], **f64)
    closed = ((mu1 - mu2) ** 2).sum() + (var1 + var2 - 2 * (var1 * var2).sqrt()).sum()
    exact = frechet_distance(mu1, torch.diag(var1), mu2, torch.diag(var2))
    assert exact.item() == pytest.approx(closed.item(), rel=1e-10)
    # and from samples of those Gaussians
    g = torch.Generator().manual_seed(1)
    real = mu1 + var1.sqrt() * torch.randn(40000, 3, generator=g, **f64)
    generated = mu2 + var2.sqrt() * torch.randn(40000, 3, generator=g, **f64)
    assert _fid(real, generated)["fid"].item() == pytest.approx(closed.item(), rel=0.03)


def test_general_covariances_agree_with_scipy_sqrtm():
    linalg = pytest.importorskip("scipy.linalg")
    g = torch.Generator().manual_seed(2)
    a, b = torch.randn(5, 5, generator=g, dtype=torch.float64), torch.randn(5, 5, generator=g, dtype=torch.float64)
    s1, s2 = a @ a.T + 0.1 * torch.eye(5, dtype=torch.float64), b @ b.T
    mu1, mu2 = torch.randn(5, generator=g, dtype=torch.float64), torch.randn(5, generator=g, dtype=torch.float64)
    covmean = linalg.sqrtm((s1 @ s2).numpy()).real
    expected = ((mu1 - mu2) ** 2).sum().item() + torch.trace(s1 + s2).item() - 2 * covmean.trace()
    assert frechet_distance(mu1, s1, mu2, s2).item() == pytest.approx(expected, rel=1e-8)


def test_standardize_uses_one_shared_transform():
    g = torch.Generator().manual_seed(3)
    real = torch.randn(4000, 2, generator=g)
    generated = torch.randn(4000, 2, generator=g) + torch.tensor([3.0, 0.0])
    scale = torch.tensor([100.0, 0.01])  # unrelated units: the shared z-score undoes them
    plain = _fid(real, generated)["fid"].item()
    scaled = _fid(real * scale, generated * scale, standardize=True)["fid"].item()
    assert plain == pytest.approx(9.0, rel=0.05)
    assert scaled == pytest.approx(plain, rel=0.02)
    # z-scoring each set with its own statistics (the authors' flaw) would have erased the shift
    assert scaled > 8.0


def test_min_std_floors_a_nearly_constant_real_dimension():
    g = torch.Generator().manual_seed(5)
    real = torch.stack([torch.randn(2000, generator=g), 1e-6 * torch.randn(2000, generator=g)], dim=1)
    generated = real + torch.tensor([0.0, 0.01])  # a 1 cm drift where the real set (almost) never moves
    unfloored = _fid(real, generated, standardize=True)["fid"].item()
    floored = _fid(real, generated, standardize=True, min_std=0.01)["fid"].item()
    assert unfloored > 1e7  # (0.01 / 1e-6)^2: the near-constant dimension swamps everything
    assert floored == pytest.approx(1.0, rel=0.05)  # one floor's worth of shift = one std
    per_dim = _fid(real, generated, standardize=True, min_std=torch.tensor([1e-3, 0.01]))["fid"].item()
    assert per_dim == pytest.approx(floored, rel=1e-6)  # the first std (≈ 1) is above either floor
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="min_std must be positive"):
            FrechetDistance(2, standardize=True, min_std=bad)
    with pytest.raises(ValueError, match=r"\(2,\)"):
        FrechetDistance(2, standardize=True, min_std=torch.ones(3))


def test_fewer_samples_than_dimensions_warns_and_reports_counts():
    x = torch.randn(10, 16, generator=torch.Generator().manual_seed(4))
    with pytest.warns(UserWarning, match="fewer samples than dimensions"):
        out = _fid(x, x + 1)
    assert out["num_real"].item() == 10


def test_too_few_samples_and_bad_shapes_are_errors():
    metric = FrechetDistance(3)
    metric.update(torch.randn(1, 3), real=True)
    metric.update(torch.randn(5, 3), real=False)
    with pytest.raises(ValueError, match="at least 2 real"):
        metric.compute()
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        metric.update(torch.randn(4, 2), real=True)
    with pytest.raises(ValueError, match="NaN"):
        metric.update(torch.full((2, 3), float("nan")), real=True)


def test_states_merge_like_one_update():
    g = torch.Generator().manual_seed(5)
    real, generated = torch.randn(300, 4, generator=g), torch.randn(300, 4, generator=g) * 2
    whole = _fid(real, generated)["fid"]
    first, second = FrechetDistance(4), FrechetDistance(4)
    first.update(real[:100], real=True)
    first.update(generated[:250], real=False)
    second.update(real[100:], real=True)
    second.update(generated[250:], real=False)
    first.merge_state(second)
    assert torch.allclose(first.compute()["fid"], whole, rtol=1e-9)
    halves = FrechetDistance(4)
    for part in (slice(0, 150), slice(150, 300)):
        halves.update(real[part], real=True)
        halves.update(generated[part], real=False)
    assert torch.allclose(halves.compute()["fid"], whole, rtol=1e-9)


def test_gaussian_stats_is_the_unbiased_covariance():
    x = torch.tensor([[0.0, 1.0], [2.0, 1.0], [4.0, 4.0]])
    mean, cov = gaussian_stats(x)
    assert torch.allclose(mean, torch.tensor([2.0, 2.0], dtype=torch.float64))
    assert cov[0, 0].item() == pytest.approx(4.0) and cov[1, 1].item() == pytest.approx(3.0)
