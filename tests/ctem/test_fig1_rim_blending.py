"""Paper Fig. 1 with the engine's own crater form: the rim-blending choice.

Two 1 km craters (one centred, one 1 km to the left), then a 2.48 km crater at the
centre (1000^2 px at 6 m/px). The centred crater is cookie-cut away; the offset one is
partly cut and, as the paper's figure shows, still countable with the default rim
blending (exponent 20, the 2024 code). With v1.1's exponent 2 the blending fills its
remaining bowl and it is not (docs/validation.md).
"""

import pytest

from ctem.morphology import RIM_BLEND_EXPONENT, RIM_BLEND_EXPONENT_V11
from scripts._load import load_script


@pytest.fixture(scope="module")
def script():
    return load_script("fig1_cookie_cut")


def test_default_blending_keeps_the_partly_cut_crater_countable(script):
    assert RIM_BLEND_EXPONENT == 20.0
    out = script.simulate()
    a, b = out["A"][1], out["B"][1]
    assert a.countable.tolist() == [True, True]
    assert b.n_pixels[0] == 0 and not b.countable[0]          # centred 1 km crater erased
    assert 0 < b.n_pixels[1] < a.n_pixels[1] / 2               # offset crater partly cut
    assert b.countable[1] and b.r_d[1] > 0.9
    assert b.countable[2] and b.r_d[2] == pytest.approx(1.0, abs=1e-6)


def test_v11_blending_fills_the_partly_cut_crater(script):
    b = script.simulate(blend_exponent=RIM_BLEND_EXPONENT_V11)["B"][1]
    assert not b.countable[1] and b.r_d[1] < 0.6
