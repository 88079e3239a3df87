import numpy as np
from scipy import stats

from galton.rng import release_offsets, uniform


def test_stream_is_a_pure_function_of_seed_drop_counter():
    assert uniform(3, 17, 0) == uniform(3, 17, 0)
    assert len({uniform(3, drop, 0) for drop in range(1000)}) == 1000
    assert uniform(3, 17, 0) != uniform(4, 17, 0) and uniform(3, 17, 0) != uniform(3, 17, 1)


def test_offsets_are_uniform_and_independent_of_the_split():
    whole = release_offsets(7, 0, 20000, 1.0, np.empty(20000))
    parts = np.concatenate([release_offsets(7, 0, 5000, 1.0, np.empty(5000)),
                            release_offsets(7, 5000, 15000, 1.0, np.empty(15000))])
    np.testing.assert_array_equal(whole, parts)
    assert whole.min() >= -1 and whole.max() < 1
    assert stats.kstest(whole, "uniform", args=(-1, 2)).pvalue > 1e-3
    assert abs(stats.pearsonr(whole[:-1], whole[1:]).statistic) < 4 / np.sqrt(len(whole))
