"""Counter-based RNG: a pure function of (fingerprint, seed, epoch, index), process-independent."""

import os
import subprocess
import sys

import numpy as np
import pytest

from lenscope.train.engine.rng import child_rng, counter_key, counter_rng


def test_same_arguments_same_numbers():
    a = counter_rng("fp", 3, 1, "tuple", 5, 2).random(8)
    b = counter_rng("fp", 3, 1, "tuple", 5, 2).random(8)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("args", [("fq", 3, 1, 5), ("fp", 4, 1, 5), ("fp", 3, 2, 5), ("fp", 3, 1, 6)])
def test_any_changed_argument_changes_the_stream(args):
    base = counter_rng("fp", 3, 1, 5).random(4)
    assert not np.array_equal(base, counter_rng(*args).random(4))


def test_index_path_is_not_ambiguous():
    assert not np.array_equal(counter_key("fp", 1, 1, 12, 3), counter_key("fp", 1, 1, 1, 23))


def test_key_is_philox_128_bits():
    k = counter_key("fp", 0, 0)
    assert k.dtype == np.uint64 and k.shape == (2,)
    assert isinstance(counter_rng("fp", 0, 0).bit_generator, np.random.Philox)


def test_fingerprint_must_be_text():
    with pytest.raises(ValueError, match="fingerprint"):
        counter_rng(123, 0, 0)


def test_child_rng_is_deterministic_and_named():
    a = child_rng(counter_rng("fp", 0, 0), "optics").random(3)
    b = child_rng(counter_rng("fp", 0, 0), "optics").random(3)
    c = child_rng(counter_rng("fp", 0, 0), "camera").random(3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_independent_of_hash_seed_and_process():
    code = "from lenscope.train.engine.rng import counter_rng; print(counter_rng('fp', 7, 2, 'tuple', 9).integers(0, 2**62))"
    outs = []
    for hs in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=hs)
        outs.append(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout)
    assert outs[0] == outs[1]
    assert int(outs[0]) == int(counter_rng("fp", 7, 2, "tuple", 9).integers(0, 2**62))
