"""The degenerate-line threshold of eq. 12 (|z_d - z_ref| <= 1e-12), tested on both sides.

Added for mutants that survived ``mutmut`` (docs/testing.md): a threshold on the squared
length changed to ``1e-12 * 2`` or ``1e-12 ** 3`` went unseen, as did the refusal's message.
"""

import numpy as np
import pytest

from vmcdp_cli.model.pcp import is_degenerate, pcp_parameter, pcp_point


@pytest.mark.parametrize("length", [1e-9, 1e-11])
def test_short_but_not_degenerate_lines_are_projected_exactly(length):
    ref = np.array([1.0, -2.0])
    target = ref + length * np.array([0.6, 0.8])
    assert not is_degenerate(ref, target)
    v = np.array([0.0, 0.25, 1.0, 1.5])
    np.testing.assert_allclose(pcp_parameter(pcp_point(v, ref, target), ref, target), v, atol=1e-3)


@pytest.mark.parametrize("length", [1e-13, 0.0])
def test_lines_shorter_than_the_threshold_are_refused_by_name(length):
    ref = np.array([1.0, -2.0])
    target = ref + length * np.array([0.6, 0.8])
    assert is_degenerate(ref, target)
    with pytest.raises(ValueError, match="^degenerate VMC line: the reference state coincides with the target$"):
        pcp_parameter(np.zeros((1, 2)), ref, target)
