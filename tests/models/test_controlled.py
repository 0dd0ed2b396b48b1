"""ControlledModel: any set of branches on one backbone, exact at initialisation, summed, scaled, guided."""

from __future__ import annotations

import itertools

import pytest
import torch

from motioncraft.diffusion import ClassifierFreeGuidance
from motioncraft.errors import ConfigError
from motioncraft.models import BackboneConfig
from motioncraft.models.control_branch import ControlBranch
from motioncraft.models.controlled import ControlledModel
from motioncraft.models.text_to_motion import TextToMotionModel
from motioncraft.plugins.registry import Registry
from motioncraft.testing.models import TINY_BACKBONE, TINY_ENCODER, TINY_TEXT, randomize

BACKBONE, TEXT, ENCODER = dict(TINY_BACKBONE), dict(TINY_TEXT), dict(TINY_ENCODER)
SPECS = Registry.discover().specs()
FRAMES = 12


@pytest.fixture(scope="module")
def base() -> TextToMotionModel:
    torch.manual_seed(0)
    return randomize(TextToMotionModel(BackboneConfig.named("tiny", **BACKBONE), TEXT)).eval()


@pytest.fixture(scope="module")
def batch(base):
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        text = base.encode_text(["a person waves both hands", "someone talks"])
    return {
        "x_t": torch.randn(2, FRAMES, 322, generator=gen),
        "t": torch.tensor([30, 700]),
        "text": text,
        "frame_mask": torch.tensor([[True] * FRAMES, [True] * (FRAMES - 3) + [False] * 3]),
        "conds": {
            name: (torch.randn(2, FRAMES, spec.feature_dim, generator=gen), torch.ones(2, FRAMES, dtype=torch.bool))
            for name, spec in SPECS.items()
        },
    }


def new_branch(base, name: str) -> ControlBranch:
    return ControlBranch.for_modality(base.backbone, SPECS[name], cond_dim=8, encoder_options=ENCODER).eval()


def run(model, batch, names, **kwargs):
    with torch.no_grad():
        conds = {n: batch["conds"][n] for n in names}
        return model(batch["x_t"], batch["t"], batch["text"], batch["frame_mask"], conds, **kwargs)


def train_alone(base, name: str, batch, steps: int = 3) -> ControlBranch:
    """A few optimiser steps of one branch on its own (the base is never in the optimiser)."""
    torch.manual_seed(hash(name) % 1000)
    branch = new_branch(base, name)
    model = ControlledModel(base, {name: branch})
    optimizer = torch.optim.Adam(branch.parameters(), lr=1e-2)
    target = torch.randn(2, FRAMES, 322, generator=torch.Generator().manual_seed(9))
    for _ in range(steps):
        conds = {name: batch["conds"][name]}
        pred = model(batch["x_t"], batch["t"], batch["text"], batch["frame_mask"], conds)
        loss = (pred - target).square().mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return branch.eval()


ALL_SUBSETS = [c for r in range(1, len(SPECS) + 1) for c in itertools.combinations(sorted(SPECS), r)]


@pytest.mark.parametrize("names", ALL_SUBSETS, ids=["+".join(c) for c in ALL_SUBSETS])
def test_untrained_branches_leave_the_output_exactly_unchanged(base, batch, names):
    with torch.no_grad():
        bare = base(batch["x_t"], batch["t"], batch["text"], batch["frame_mask"])
    model = ControlledModel(base, {n: new_branch(base, n) for n in names})
    assert torch.equal(run(model, batch, names), bare)
    assert torch.equal(run(model, batch, ()), bare)


def test_separately_trained_branches_combine_and_zero_scale_isolates_each(base, batch):
    before = {k: v.clone() for k, v in base.state_dict().items()}
    speech, music = train_alone(base, "speech", batch), train_alone(base, "music", batch)
    assert all(torch.equal(v, before[k]) for k, v in base.state_dict().items()), "training a branch moved the base"
    with torch.no_grad():
        bare = base(batch["x_t"], batch["t"], batch["text"], batch["frame_mask"])
    model = ControlledModel(base, {"speech": speech, "music": music})
    both = run(model, batch, ("speech", "music"))
    alone = {n: run(ControlledModel(base, {n: b}), batch, (n,)) for n, b in (("speech", speech), ("music", music))}
    assert not torch.allclose(both, bare) and not torch.allclose(alone["speech"], bare)
    assert not torch.allclose(alone["music"], bare)
    assert not torch.allclose(both, alone["speech"]) and not torch.allclose(both, alone["music"])
    assert torch.equal(run(model, batch, ("speech", "music"), scales={"music": 0.0}), alone["speech"])
    assert torch.equal(run(model, batch, ("speech", "music"), scales={"speech": 0.0}), alone["music"])
    assert torch.equal(run(model, batch, ("speech",)), alone["speech"])  # a branch without a condition is off


def test_guidance_adapter_switches_text_and_branches_per_row(base, batch):
    branch = randomize(new_branch(base, "speech"), seed=3)
    model = ControlledModel(base, {"speech": branch})
    adapter = model.guided(batch["text"], {"speech": batch["conds"]["speech"]}, batch["frame_mask"])
    x2, t2 = batch["x_t"].repeat(2, 1, 1), batch["t"].repeat(2)
    active = {"text": torch.tensor([True, True, False, False]), "speech": torch.tensor([False, False, True, True])}
    with torch.no_grad():
        out = adapter(x2, t2, active)
        text_only = base(batch["x_t"], batch["t"], batch["text"], batch["frame_mask"])
        no_text = batch["text"].where(torch.zeros(2, dtype=torch.bool))
        speech_only = model(
            batch["x_t"], batch["t"], no_text, batch["frame_mask"], {"speech": batch["conds"]["speech"]}
        )
    torch.testing.assert_close(out[:2], text_only)
    torch.testing.assert_close(out[2:], speech_only)
    assert not torch.allclose(speech_only, text_only)


def test_each_condition_gets_its_own_guidance_weight(base, batch):
    branch = randomize(new_branch(base, "speech"), seed=4)
    model = ControlledModel(base, {"speech": branch})
    adapter = model.guided(batch["text"], {"speech": batch["conds"]["speech"]}, batch["frame_mask"])
    guided = ClassifierFreeGuidance(adapter, {"text": 2.0, "speech": 1.5})
    x, t = batch["x_t"], batch["t"]
    off, on = torch.zeros(2, dtype=torch.bool), torch.ones(2, dtype=torch.bool)
    with torch.no_grad():
        result = guided(x, t)
        null = adapter(x, t, {"text": off, "speech": off})
        text = adapter(x, t, {"text": on, "speech": off})
        speech = adapter(x, t, {"text": off, "speech": on})
    torch.testing.assert_close(result, null + 2.0 * (text - null) + 1.5 * (speech - null), atol=1e-4, rtol=1e-4)


def test_names_and_sizes_are_checked(base, batch):
    model = ControlledModel(base, {"speech": new_branch(base, "speech")})
    with pytest.raises(ConfigError, match="no such control branch"):
        run(model, batch, ("music",))
    with pytest.raises(ConfigError, match="scales for music"):
        run(model, batch, ("speech",), scales={"music": 1.0})
    with pytest.raises(ConfigError, match="reserved"):
        model.add_branch("text", new_branch(base, "speech"))
    adapter = model.guided(batch["text"], {"speech": batch["conds"]["speech"]})
    with pytest.raises(ConfigError, match="neither 'text' nor an attached branch"):
        adapter(batch["x_t"], batch["t"], {"music": torch.ones(2, dtype=torch.bool)})
    other = TextToMotionModel(BackboneConfig.named("tiny", **{**BACKBONE, "part_dim": 32}), TEXT)
    with pytest.raises(ConfigError, match="does not fit"):
        ControlledModel(other, {"speech": new_branch(base, "speech")})
    removed = model.remove_branch("speech")
    assert isinstance(removed, ControlBranch) and len(model.branches) == 0


def test_branches_see_the_text_conditioned_timestep_embedding_of_a_text_in_time_backbone(batch):
    torch.manual_seed(0)
    base = randomize(TextToMotionModel(BackboneConfig.named("tiny", **BACKBONE, text_in_time=True), TEXT)).eval()
    branch = new_branch(base, "speech")
    model = ControlledModel(base, {"speech": branch})
    seen: list[torch.Tensor] = []
    branch.blocks[0].register_forward_pre_hook(lambda _module, args: seen.append(args[1]))
    with torch.no_grad():
        bare = base(batch["x_t"], batch["t"], batch["text"], batch["frame_mask"])
        out = run(model, batch, ("speech",))
        _, t_emb, _ = base.backbone.prepare(batch["x_t"], batch["t"], batch["text"].tokens, batch["text"].mask)
        _, plain = base.backbone.embed(batch["x_t"], batch["t"])
    assert torch.equal(out, bare)  # an untrained branch changes nothing here too
    torch.testing.assert_close(seen[0], t_emb)
    assert not torch.allclose(seen[0], plain)
