import math

import torch

from strobenet import losses as L


def test_nocs_loss_is_the_mean_foreground_distance():
    pred = torch.zeros(1, 1, 3, 2, 2)
    target = torch.zeros(1, 1, 3, 2, 2)
    target[0, 0, 0, 0, 0] = 3.0
    target[0, 0, 1, 0, 0] = 4.0  # distance 5 at the one foreground pixel ...
    target[0, 0, 0, 1, 1] = 100.0  # ... and a huge error on background, ignored
    fg = torch.tensor([[[[1.0, 0.0], [0.0, 0.0]]]])
    assert torch.isclose(L.nocs_loss(pred, target, fg), torch.tensor(5.0), atol=1e-5)
    assert L.nocs_loss(pred, target, torch.zeros_like(fg)) == 0  # empty foreground: 0, not NaN


def test_vote_loss_compares_every_pixel_vote_with_its_view_target():
    votes = torch.zeros(1, 2, 1, 3, 2, 2)
    target = torch.tensor([[[[1.0, 0.0, 0.0]], [[0.0, 2.0, 0.0]]]])  # (B, Q, J, 3)
    fg = torch.ones(1, 2, 2, 2)
    assert torch.isclose(L.vote_loss(votes, target, fg), torch.tensor(1.5))


def test_consistency_compares_pivots_always_and_motions_only_within_a_pose():
    pivot = torch.tensor([[[[0.0, 0.0, 0.0]], [[0.0, 3.0, 4.0]]]])  # 5 apart
    motion = torch.tensor([[[[1.0, 0.0, 0.0]], [[-1.0, 0.0, 0.0]]]])  # 2 apart
    different = L.consistency_loss(pivot, motion, torch.tensor([[0, 1]]))
    same = L.consistency_loss(pivot, motion, torch.tensor([[0, 0]]))
    assert torch.isclose(different, torch.tensor(5.0))
    assert torch.isclose(same, torch.tensor(3.5))
    assert L.consistency_loss(pivot[:, :1], motion[:, :1], torch.tensor([[0]])) == 0


def test_part_and_occupancy_losses_are_cross_entropies():
    logits = torch.zeros(1, 1, 3, 2, 2)
    ids = torch.zeros(1, 1, 2, 2, dtype=torch.long)
    assert torch.isclose(L.part_loss(logits, ids), torch.log(torch.tensor(3.0)))
    assert torch.isclose(L.occupancy_loss(torch.zeros(1, 4), torch.ones(1, 4)), torch.log(torch.tensor(2.0)))


def test_the_part_loss_over_the_object_ignores_the_background_and_its_class():
    # P = 2 parts: logits (background, part 1, part 2) per pixel; one background pixel, three object ones
    ids = torch.tensor([[[[0, 1], [2, 2]]]])
    logits = torch.zeros(1, 1, 3, 2, 2)
    logits[0, 0, 0] = 50.0  # the background class wins everywhere: "image" pays for it on the object pixels
    logits[0, 0, 1, 0, 1] = math.log(3.0)  # part 1's pixel: softmax over the 2 parts gives it 3/4
    assert L.part_loss(logits, ids, "image") > 30
    expected = (-math.log(3 / 4) + 2 * math.log(2.0)) / 3  # part 2's pixels: 1/2 each
    assert torch.isclose(L.part_loss(logits, ids, "object"), torch.tensor(expected))
    logits[0, 0, 1:, 0, 0] = torch.tensor([-20.0, 20.0])  # the background pixel: anything, it does not count
    assert torch.isclose(L.part_loss(logits, ids, "object"), torch.tensor(expected))
    assert L.part_loss(logits, torch.zeros_like(ids), "object") == 0  # no object pixel: nothing to learn
    both = L.part_loss(logits, ids, "both")
    assert torch.isclose(both, L.part_loss(logits, ids, "image") + L.part_loss(logits, ids, "object"))

