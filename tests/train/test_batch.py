"""Batch.from_views: the one producer of the trainer's typed batch."""

import numpy as np
import pytest
import torch

from lenscope.train.batch import DENSE, Batch


def _view(rng: np.random.Generator, h: int, w: int) -> dict:
    return {"img": rng.random((3, h, w), dtype=np.float32), "aspect": float(np.log(w / h)), "is_pano": False,
            "rays": rng.random((h, w, 3), dtype=np.float32), "depth": rng.random((h, w), dtype=np.float32),
            "mask": rng.random((h, w)) > 0.5, "weights": rng.random((h, w)),  # float64: cast on stacking
            "cam_R": np.eye(3), "cam_quat": rng.random(4), "cam_t": rng.random(3)}


def test_from_views_puts_view_i_of_tuple_b_at_b_i():
    rng = np.random.default_rng(0)
    B, K = 2, 3  # B != K: a swapped layout cannot pass
    tuples = [[_view(rng, 5, 7) for _ in range(K)] for _ in range(B)]
    batch = Batch.from_views(tuples, [{"index": b} for b in range(B)], [1.0, 2.0])
    assert batch.img.shape == (B, K, 3, 5, 7) and batch.rays.shape == (B, K, 5, 7, 3)
    assert batch.cam_R.shape == (B, K, 3, 3) and batch.k == K and not batch.per_view
    assert batch.weights.dtype == torch.float32 and batch.mask.dtype == torch.bool
    for b in range(B):
        for i in range(K):
            for key in (*DENSE, "cam_R", "cam_quat", "cam_t"):
                want = tuples[b][i][key].astype(batch[key].numpy().dtype)
                np.testing.assert_array_equal(batch[key][b, i].numpy(), want, err_msg=f"{key} [{b}, {i}]")
    np.testing.assert_array_equal(batch.scale.numpy(), [1.0, 2.0])


def test_from_views_per_view_lists_when_shapes_differ():
    rng = np.random.default_rng(1)
    shapes = [(5, 7), (6, 4)]
    tuples = [[_view(rng, *shapes[i]) for i in range(2)] for _ in range(3)]
    batch = Batch.from_views(tuples, [{}] * 3, [1.0] * 3)
    assert batch.per_view and [tuple(t.shape) for t in batch.depth] == [(3, 5, 7), (3, 6, 4)]
    for b in range(3):
        for i in range(2):
            np.testing.assert_array_equal(batch.img[i][b].numpy(), tuples[b][i]["img"])
    assert batch.cam_t.shape == (3, 2, 3)  # the small fields stay (B, K, ...)


def test_from_views_rejects_ragged_input():
    rng = np.random.default_rng(2)
    with pytest.raises(ValueError, match="matching tuples"):
        Batch.from_views([[_view(rng, 4, 4)]], [], [1.0])
    with pytest.raises(ValueError, match="every tuple needs 2 views"):
        Batch.from_views([[_view(rng, 4, 4)] * 2, [_view(rng, 4, 4)]], [{}] * 2, [1.0] * 2)


@pytest.mark.parametrize("per_view", [False, True])
def test_from_views_shared_stacks_into_shared_memory(per_view):
    rng = np.random.default_rng(3)
    shapes = [(5, 7), (6, 4)] if per_view else [(5, 7), (5, 7)]
    tuples = [[_view(rng, *shapes[i]) for i in range(2)] for _ in range(3)]
    metas = [{"scene": "s", "poses": [0, 1], "mode": "test", "index": [0, 0, j]} for j in range(3)]
    private = Batch.from_views(tuples, metas, [1.0] * 3)
    shared = Batch.from_views(tuples, metas, [1.0] * 3, shared=True)
    assert shared.digest() == private.digest()
    for key in (*DENSE, "cam_R", "cam_quat", "cam_t"):
        for s, p in zip(*(v if isinstance(v, list) else [v] for v in (shared[key], private[key]))):
            # a DataLoader worker's pickler moves a tensor whose storage is not shared into shared memory
            assert s.is_shared() and not p.is_shared(), key
            assert s.dtype == p.dtype and s.shape == p.shape and s.is_contiguous(), key
