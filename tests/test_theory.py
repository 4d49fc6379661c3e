"""dem.theory against numbers worked out by hand from the paper's formulas and constants
(Gravish et al. 2012: C = 8.74, alpha = 2.648; w = 14 D), not against itself."""
import math

import numpy as np
import pytest

from dem import theory

C, ALPHA = 8.74, 2.648  # the paper's fits
W = 14.0  # the paper's w, in D


def test_convex_area_is_l_minus_D_times_w_minus_2D_clipped():
    # l/w = 0.34: l = 4.76 D, (4.76 - 1)(14 - 2) = 3.76 x 12 = 45.12 D^2
    assert theory.convex_area(0.34 * W, W) == pytest.approx(45.12, rel=1e-12)
    assert theory.convex_area(0.5, W) == 0.0  # l < D: no centre line can cross the internal plane
    assert theory.convex_area(5.0, 1.5) == 0.0  # w < 2 D
    assert theory.convex_area(9.0, 14.0, D=2.0) == pytest.approx((9 - 2) * (14 - 4))
    assert np.allclose(theory.convex_area(np.array([0.0, 1.0, 2.0]), W), [0.0, 0.0, 12.0])


def test_random_contact_model_at_paper_constants():
    """v_p = 20 D^3, v_e = 1000 D^3, l/w = 0.34, by hand:
    phi = 8.74 x 20 / 1000 = 0.1748;  X = 20 x 45.12 / (1000 pi) = 0.287243;
    <N> = (4 x 8.74 / 2.648) X = 13.202417 x 0.287243 = 3.792300;  rho = 8.74 / 1000;
    rho_ent = <N> rho = 0.0331447 = (4 C^2 / (pi alpha)) v_p A / v_e^2."""
    v_p, v_e, l = 20.0, 1000.0, 0.34 * W
    assert theory.packing_fraction(C, v_p, v_e) == pytest.approx(0.1748, rel=1e-12)
    assert theory.entanglement_factor(v_p, v_e, l, W) == pytest.approx(0.2872428, rel=1e-6)
    assert theory.mean_entanglements(C, ALPHA, v_p, v_e, l, W) == pytest.approx(3.7922997, rel=1e-6)
    assert theory.number_density(C, v_e) == pytest.approx(0.00874, rel=1e-12)
    assert theory.entanglement_density(C, ALPHA, v_p, v_e, l, W) == pytest.approx(0.0331447, rel=1e-5)
    assert theory.mean_entanglements(C, ALPHA, v_p, v_e, 0.9, W) == 0.0


def test_rods_at_the_paper_constant_and_onsagers_excluded_volume():
    """A spherocylinder of length 14 D (l/w = 0): v_p = pi/4 x 14 + pi/6 = 11.5192 D^3 and the
    isotropic excluded volume 4 pi/3 + 2 pi x 14 + pi/2 x 14^2 = 400.029 D^3 give
    phi = 8.74 x 11.5192 / 400.029 = 0.25168 (random rods at L/D = 14)."""
    v_p = math.pi / 4 * 14 + math.pi / 6
    v_e = 4 * math.pi / 3 + 2 * math.pi * 14 + math.pi / 2 * 14**2
    assert (v_p, v_e) == (pytest.approx(11.51917, rel=1e-6), pytest.approx(400.0295, rel=1e-6))
    assert theory.packing_fraction(C, v_p, v_e) == pytest.approx(0.251675, rel=1e-5)
