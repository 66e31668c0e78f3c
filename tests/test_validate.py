"""rotortfe._validate: the shared argument checks and their messages."""

import numpy as np
import pytest

from rotortfe import _validate
from rotortfe.errors import InputError, InputTypeError


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_count_rejects_bools_calling_them_bools(value):
    with pytest.raises(InputTypeError, match=rf"`nt` must be an integer, got the bool {bool(value)}\.$"):
        _validate.count(value, "nt")


def test_count_messages_for_floats_and_other_types():
    with pytest.raises(InputTypeError, match=r"got the float 4\.0; pass int\(4\.0\)"):
        _validate.count(4.0, "nt")
    with pytest.raises(InputTypeError, match="got str '3'"):
        _validate.count("3", "nt")
    with pytest.raises(InputError, match="`ns` must be >= 2"):
        _validate.count(1, "ns", minimum=2)
    assert _validate.count(np.int64(3), "nt") == 3
