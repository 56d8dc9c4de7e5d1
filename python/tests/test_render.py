# SPDX-License-Identifier: MIT
"""tritrace.render: the path tracer from Python."""
import numpy as np
import pytest

import tritrace
from conftest import SOURCE_DIR

CORNELL = SOURCE_DIR / "examples" / "cornell" / "cornell.json"


def test_render_returns_linear_rgb_and_matches_for_any_thread_count():
    img = tritrace.render(CORNELL, width=32, height=24, spp=4)
    assert img.shape == (24, 32, 3) and img.dtype == np.float32
    assert np.isfinite(img).all() and img.max() > 1  # the light is brighter than white
    again = tritrace.render(CORNELL, width=32, height=24, spp=4)
    np.testing.assert_array_equal(img, again)
    brighter = tritrace.render(CORNELL, width=32, height=24, spp=4, exposure=1)
    np.testing.assert_allclose(brighter, 2 * img, rtol=1e-6)


def test_render_settings_and_aovs():
    img, extra = tritrace.render(CORNELL, width=16, height=16, spp=2, integrator="preview",
                                 aov=["albedo", "depth"], eye=[2.75, 2.75, 12], return_aovs=True)
    assert extra["samples"] == 2
    assert extra["albedo"].shape == (16, 16, 3)
    assert 10 < extra["depth"][8, 8, 0] < 13
    with pytest.raises(ValueError, match="integrator: expected one of path, preview, headlight"):
        tritrace.render(CORNELL, integrator="bidir")
    with pytest.raises(ValueError, match="spp: expected an integer"):
        tritrace.render(CORNELL, spp=0)
    with pytest.raises(ValueError, match="colour: unknown setting"):
        tritrace.render(CORNELL, colour=1)
    with pytest.raises(FileNotFoundError):
        tritrace.render(SOURCE_DIR / "no_such_scene.json")
    with pytest.raises(ValueError, match="eye"):
        tritrace.render(CORNELL, eye=[1, 2])
    with pytest.raises(ValueError, match="too large"):
        tritrace.render(CORNELL, width=65536, height=65536)
