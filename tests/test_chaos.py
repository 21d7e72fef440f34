import numpy as np
import pytest

from companion.chaos import AdaptedSystem, StandardSystem, largest_lyapunov_exponent
from companion.config import ChenParams, LorenzParams

SYSTEMS = [StandardSystem.lorenz(LorenzParams()), StandardSystem.chen(ChenParams()),
           StandardSystem.lorenz(LorenzParams(sigma=16.0, r=45.92, b=4.0)),
           StandardSystem.chen(ChenParams(a=40.0, b=3.0, c=28.0))]


@pytest.mark.parametrize("standard", SYSTEMS, ids=lambda s: f"{s.name}-p{s.p:g}")
@pytest.mark.parametrize("mu_m, lateral_scale", [(5.0, 1.0), (0.7, 1.0), (42.0, 0.3), (13.3, 2.5)])
def test_adapted_field_is_the_push_forward_of_the_standard_one(standard, mu_m, lateral_scale):
    adapted = AdaptedSystem(standard, mu_m, lateral_scale)
    m = adapted.transform
    m_inv = np.linalg.inv(m)
    rng = np.random.default_rng(11)
    for state in rng.normal(scale=[2 * mu_m, 10.0, 20.0], size=(200, 3)):
        pushed = m @ standard.field(m_inv @ state)
        assert np.allclose(adapted.field(*state), pushed, rtol=1e-10, atol=1e-9 * (1 + np.abs(pushed).max()))


@pytest.mark.parametrize("standard", SYSTEMS, ids=lambda s: f"{s.name}-p{s.p:g}")
def test_transform_moves_the_twin_equilibria_onto_the_pois(standard):
    adapted = AdaptedSystem(standard, 5.0)
    for eq_std in standard.equilibria():
        assert np.allclose(standard.field(eq_std), 0.0, atol=1e-9)
    mapped = np.array(sorted(tuple(adapted.transform @ e) for e in standard.equilibria()))
    expected = np.array(sorted(adapted.equilibria()))
    assert np.allclose(mapped, expected, atol=1e-9)
    assert {round(x, 9) for x, _, _ in adapted.equilibria()} == {0.0, 5.0, -5.0}


def test_standard_equilibria_are_on_the_pois_with_the_papers_heights():
    lorenz = AdaptedSystem(StandardSystem.lorenz(LorenzParams()), 5.0)
    chen = AdaptedSystem(StandardSystem.chen(ChenParams()), 5.0)
    assert lorenz.equilibria() == ((0.0, 0.0, 0.0), (5.0, 0.0, 27.0), (-5.0, 0.0, 27.0))
    assert chen.equilibria() == ((0.0, 0.0, 0.0), (5.0, 0.0, 21.0), (-5.0, 0.0, 21.0))
    for system in (lorenz, chen):
        for eq in system.equilibria():
            assert np.allclose(system.field(*eq), 0.0, atol=1e-12)
    # The paper's P2 = (6 sqrt 2, 6 sqrt 2, 27) and E2 = (3 sqrt 7, 3 sqrt 7, 21).
    assert StandardSystem.lorenz(LorenzParams()).equilibria()[1] == pytest.approx([6 * 2**0.5, 6 * 2**0.5, 27.0])
    assert StandardSystem.chen(ChenParams()).equilibria()[1] == pytest.approx([3 * 7**0.5, 3 * 7**0.5, 21.0])


def test_paper_printed_lorenz_3_6_is_not_the_push_forward():
    """Eq. (3.6) prints -(r-1)/2 xhat in xhat'; with it (mu, 0, 27) would not even be an equilibrium."""
    sigma, r, b, mu = 10.0, 28.0, 8.0 / 3.0, 5.0
    alpha = (2 * b * (r - 1)) ** 0.5 / mu

    def printed_xhat_dot(x, y, z):
        return -0.5 * (r - 1) * x - (r - 2 * sigma + 1) / (2 * alpha) * y - 0.5 * x * z + y * z / (2 * alpha)

    assert printed_xhat_dot(mu, 0.0, r - 1) == pytest.approx(-(r - 1) * mu)
    assert AdaptedSystem(StandardSystem.lorenz(LorenzParams()), mu).field(mu, 0.0, r - 1)[0] == pytest.approx(0.0)


def test_chen_3_8_as_printed_matches_the_push_forward():
    a, b, c, mu = 35.0, 3.0, 28.0, 5.0
    beta = (2 * b * (2 * c - a)) ** 0.5 / mu
    adapted = AdaptedSystem(StandardSystem.chen(ChenParams()), mu)
    rng = np.random.default_rng(5)
    for x, y, z in rng.normal(scale=10.0, size=(50, 3)):
        printed = (0.5 * (2 * c - a) * x + 3 * a / (2 * beta) * y - 0.5 * x * z + y * z / (2 * beta),
                   0.5 * beta * (2 * c - a) * x - 0.5 * a * y - 0.5 * beta * x * z + 0.5 * y * z,
                   -b * z + 0.5 * beta**2 * x**2 - 0.5 * y**2)
        assert adapted.field(x, y, z) == pytest.approx(printed)


def test_planar_velocity_is_affine_in_zhat():
    adapted = AdaptedSystem(StandardSystem.lorenz(LorenzParams()), 4.0, 0.8)
    ux, uy, wx, wy = adapted.planar_field_in_z(1.3, -2.1)
    for z in (0.0, 10.0, 33.0):
        fx, fy, _ = adapted.field(1.3, -2.1, z)
        assert (fx, fy) == pytest.approx((ux + z * wx, uy + z * wy))


def test_largest_lyapunov_exponent_of_lorenz_is_near_0_906():
    assert largest_lyapunov_exponent(StandardSystem.lorenz(LorenzParams()), duration=300.0, dt=0.01) == pytest.approx(0.906, abs=0.05)


def test_largest_lyapunov_exponent_of_chen_is_near_2_02():
    assert largest_lyapunov_exponent(StandardSystem.chen(ChenParams()), duration=200.0, dt=0.005) == pytest.approx(2.02, abs=0.1)
