"""Loads of several masses: the box rescaled to a mass keeps its geometry and its statics scale with the mass."""

from __future__ import annotations

import numpy as np
import pytest

from codesign_jax.dynamics import gravity_vector
from codesign_jax.robots.box import box_load
from codesign_jax.statics.batch import with_load_mass


@pytest.mark.parametrize("mass", [0.5, 5.0, 12.0])
def test_a_load_of_another_mass_scales_masses_and_inertias_and_keeps_its_geometry(mass):
    box = box_load()
    heavy = with_load_mass(box, mass)
    s = mass / float(np.sum(box.params.mass))
    assert float(np.sum(heavy.params.mass)) == pytest.approx(mass, rel=1e-12)
    np.testing.assert_allclose(heavy.params.mass, s * np.asarray(box.params.mass), rtol=1e-12)
    np.testing.assert_allclose(heavy.params.inertia, s * np.asarray(box.params.inertia), rtol=1e-12)
    np.testing.assert_array_equal(heavy.params.com, box.params.com)
    np.testing.assert_array_equal(heavy.params.joint_pos, box.params.joint_pos)
    # The load's weight, and so every static torque it causes, is linear in its mass.
    q = np.asarray(box.neutral())
    np.testing.assert_allclose(gravity_vector(heavy, q), s * np.asarray(gravity_vector(box, q)), rtol=1e-12, atol=1e-12)
