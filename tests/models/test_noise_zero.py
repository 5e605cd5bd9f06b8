"""The edge noise at its boundary: a zero amplitude returns the vectors unchanged and draws nothing; a negative or
non-finite amplitude is refused."""
import numpy as np
import pytest

from legvision.models.errors import ConfigError
from legvision.models.noise import perturb_unit_vectors


def test_zero_amplitude_is_the_identity_and_leaves_the_stream_alone():
    v = np.array([[0.0, 0.0, 1.0], [0.6, 0.8, 0.0]])
    rng = np.random.default_rng(3)
    out = perturb_unit_vectors(v, 0.0, rng)
    np.testing.assert_array_equal(out, v)
    assert out is not v
    assert rng.uniform() == np.random.default_rng(3).uniform()  # nothing drawn


@pytest.mark.parametrize("amplitude", [-1e-9, np.nan, np.inf])
def test_negative_or_non_finite_amplitudes_are_refused(amplitude):
    with pytest.raises(ConfigError, match="non-negative number"):
        perturb_unit_vectors(np.array([[0.0, 0.0, 1.0]]), amplitude, np.random.default_rng(0))
