import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_primitive(rng, eps_lo=0.1, eps_hi=1.9):
    from sqfit import Superquadric

    size = rng.uniform(0.05, 0.5, 3)
    eps = rng.uniform(eps_lo, eps_hi, 2)
    t = rng.uniform(-1, 1, 3)
    q = rng.normal(size=4)
    return Superquadric(size, eps, t, q)
