"""The sensors' noise stream: drawing n at once gives the very numbers n single draws give."""

from __future__ import annotations

import numpy as np

from hil.sensors import Noise


def test_take_gives_the_same_numbers_as_single_draws_across_block_boundaries():
    one, batch = Noise(np.random.SeedSequence(7), block=10), Noise(np.random.SeedSequence(7), block=10)
    singles = [one() for _ in range(47)]
    taken = []
    for n in (3, 6, 1, 3, 6, 6, 3, 3, 6, 3, 6, 1):  # 47 draws; several takes straddle a block's end
        taken += batch.take(n)
    assert taken == singles
    assert batch() == one()  # and the streams stay in step afterwards
