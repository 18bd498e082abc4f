"""Gradients of special points of periodic orbits (orbits/_defining.py) against central finite
differences of points re-located by independent routes: scipy's `fsolve` on the standard
extended fold system $\\{\\varphi(y) - y, (M - I)v, \\ell\\cdot v - 1\\}$, or `brentq` on a
multiplier test function along orbits re-shot by `fsolve`, both on the monodromy of
`monodromy_matrix` (the shooting code's variational flow, not the defining system's)."""

import dataclasses
import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize as so

from jaxosc.continuation._branch import SpecialPoint
from jaxosc.model._oscillator import vector_field
from jaxosc.model._params import case_params
from jaxosc.orbits._defining import (
    OrbitPointSystem,
    orbit_point_gradients,
    orbit_point_sensitivity,
    polish,
    refine_orbit_point,
)
from jaxosc.orbits._floquet import omega_lens, orbit_amplitudes, oscillator_period
from jaxosc.orbits._shooting import Shooting, _flow, _phase_field, make_residual

# Starting guesses only (the references are re-located from them by scipy): the folds of case
# A's main branch from `floquet --continue` (without friction near 1.7171, with 1.60685).
GUESS = {
    False: (1.7170591, (-0.78094543, 1.55919081, 0.07207576, -0.06278624)),
    True: (1.6068466, (0.74115828, -1.37269038, -0.07918877, 0.06936466)),
}


@functools.partial(jax.jit, static_argnums=(3, 4))
def _flow_jit(params, y, w, spp, k):
    g = _phase_field(vector_field, oscillator_period, omega_lens, k)
    cfg = Shooting(steps_per_period=spp)
    return _flow(g, k, cfg, jnp.asarray(y), jnp.asarray(w), params, jnp.asarray(0.0), "monodromy")


def _mono(params, y, w, spp, k=1):
    """φ_kT(y) and M by the shooting code's variational flow (as `monodromy_matrix`)."""
    y1, M = _flow_jit(params, np.asarray(y, float), float(w), spp, k)
    return np.asarray(y1), np.asarray(M)


def relocate_fold(params, z0, spp):
    """(y, ω, v) of the fold near `z0` by fsolve on the standard extended system."""
    ell = np.array(z0[5:])

    def F(z):
        y1, M = _mono(params, z[:4], z[4], spp)
        return np.concatenate([y1 - z[:4], (M - np.eye(4)) @ z[5:], [ell @ z[5:] - 1.0]])

    z, info, ok, msg = so.fsolve(F, z0, xtol=1e-13, full_output=True)
    assert ok == 1 and np.max(np.abs(F(z))) < 1e-10, msg
    return z


def fold_start(params, friction, spp):
    w, y = GUESS[friction]
    _, M = _mono(params, np.array(y), w, spp)
    mu, V = np.linalg.eig(M)
    v = np.real(V[:, np.argmin(np.abs(mu - 1.0))])
    return relocate_fold(params, np.concatenate([y, [w], v / np.linalg.norm(v)]), spp)


def fd_check(params, z, spp, names, grads, amps=None, rel=1e-5):
    for name in names:
        v0 = float(getattr(params, name))
        h = 1e-4 * abs(v0)
        zs = [relocate_fold(params.replace(**{name: v0 + s * h}), z, spp) for s in (1, -1)]
        fd = (zs[0][4] - zs[1][4]) / (2 * h)
        assert grads[name] == pytest.approx(fd, rel=rel, abs=1e-9), name
        if amps is not None:
            a = [
                orbit_amplitudes(
                    params.replace(**{name: v0 + s * h}, omega=zz[4]),
                    zz[None, :4],
                    steps_per_period=spp,
                )["harmonic"][0]
                for s, zz in zip((1, -1), zs, strict=True)
            ]
            np.testing.assert_allclose(amps[name], (a[0] - a[1]) / (2 * h), rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("friction", [False, True])
def test_fold_gradients_match_relocated_points(friction):
    spp = 200  # a coarse map (the check is of its exact derivative); one compiled solve
    params = case_params("A")
    params = params if friction else params.without_friction()
    z = fold_start(params, friction, spp)
    sp = SpecialPoint(kind="fold", value=z[4], state=z[:4], eigenvalues=np.zeros(4))
    names = ("q", "kappa13")
    g = orbit_point_gradients(sp, params, names, config=Shooting(steps_per_period=spp))
    assert g.reason is None and g.condition < 1e6
    fd_check(params, z, spp, names, g.value)


def test_symmetry_breaking_branch_point_has_no_gradient():
    sp = SpecialPoint(kind="branch_point", value=1.078, state=np.ones(4), eigenvalues=np.ones(4))
    g = orbit_point_gradients(sp, case_params("B"), ("q",))
    assert g.value is None and "not a regular point" in g.reason
    g = orbit_point_gradients(
        dataclasses.replace(sp, kind="fold"),
        case_params("B"),
        ("q",),
        config=Shooting(method="dopri5"),
    )
    assert g.value is None and "fixed-step" in g.reason


@pytest.mark.slow
def test_second_derivatives_through_the_custom_jvp():
    """jvp-of-jvp through the shooting residual's `custom_jvp` gives ∂M/∂(y, ω) exactly as
    the plain flow of the defining system does, and drops other parameters (so G uses the
    plain flow)."""
    p = case_params("A").without_friction().replace(omega=1.5)
    cfg = Shooting(steps_per_period=20)
    R = make_residual(_phase_field(vector_field, oscillator_period, omega_lens, 1), 1, cfg, True)
    y, lam, ph = jnp.array([0.7, -1.2, 0.05, 0.03]), jnp.asarray(1.5), jnp.asarray(0.0)
    d2 = jax.jit(jax.jacfwd(jax.jacfwd(lambda y_, l_: R(y_, l_, p, ph), (0, 1)), (0, 1)))(y, lam)
    system = OrbitPointSystem(b=jnp.zeros(4), c=jnp.zeros(4), config=cfg)
    X = jnp.concatenate([y, lam[None]])
    dM = jax.jacfwd(lambda X_: system.flow(X_, p)[1])(X)
    np.testing.assert_allclose(d2[0][0], dM[:, :, :4], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d2[0][1], dM[:, :, 4], rtol=1e-12, atol=1e-12)
    dq_custom = jax.jacfwd(lambda q: R(y, lam, p.replace(q=q), ph))(p.q)
    dq_plain = jax.jacfwd(lambda q: system.flow(X, p.replace(q=q))[0])(p.q)
    assert np.all(np.asarray(dq_custom) == 0.0) and np.min(np.abs(dq_plain)) > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("friction", [False, True])
def test_fold_gradients_all_kinds_of_names(friction):
    """More names, amplitude gradients, a physical name through `to_nondimensional`,
    `polish` and `refine_orbit_point` (jax.grad through a located fold)."""
    from jaxosc.averaging._response import GRADIENT_NAMES, PhysicalMap, _physical_value
    from jaxosc.model._params import physical_case

    spp = 400
    params = case_params("A")
    params = params if friction else params.without_friction()
    z = fold_start(params, friction, spp)
    sp = SpecialPoint(kind="fold", value=z[4] + 1e-6, state=z[:4], eigenvalues=np.zeros(4))
    cfg = Shooting(steps_per_period=spp)
    names = ("q", "kappa13", "kappa15", "mu", "p", "zeta1") + (("sigma1",) if friction else ())
    g = orbit_point_gradients(sp, params, names, config=cfg)
    fd_check(params, z, spp, names, g.value, g.amplitude)

    system = OrbitPointSystem(b=jnp.zeros(4), c=jnp.zeros(4), config=cfg)
    X, res = polish(system, jnp.asarray(np.append(sp.state, sp.value)), params)
    assert float(X[-1]) == pytest.approx(z[4], abs=1e-10) and res < 1e-6

    phys = PhysicalMap(physical_case("A"), {}, friction=friction)
    theta = {"k13": jnp.asarray(_physical_value(phys.phys, "k13"))}
    gp = orbit_point_sensitivity(sp, phys, theta, config=cfg)
    # k13 sets both carts' cubic stiffness: the chain rule through kappa13 and kappa23
    dp = jax.jacfwd(lambda t: phys(t))(theta)
    moved = [f for f in GRADIENT_NAMES if float(getattr(dp, f)["k13"]) != 0.0]
    assert set(moved) == {"kappa13", "kappa23"}
    gn = orbit_point_gradients(sp, params, moved, config=cfg)
    chain = sum(gn.value[f] * float(getattr(dp, f)["k13"]) for f in moved)
    assert gp.value["k13"] == pytest.approx(chain, rel=1e-6)

    dX = jax.jacfwd(lambda q: refine_orbit_point(sp, params.replace(q=q), config=cfg))(params.q)
    assert float(dX[-1]) == pytest.approx(g.value["q"], rel=1e-6)
    grad = jax.grad(lambda q: refine_orbit_point(sp, params.replace(q=q), config=cfg)[-1])
    assert float(grad(params.q)) == pytest.approx(g.value["q"], rel=1e-6)


def _shoot(params, w, y, spp):
    """The orbit through `y` at `w`: Newton with the shooting code's monodromy."""
    for _ in range(30):
        y1, M = _mono(params, y, w, spp)
        dy = np.linalg.solve(M - np.eye(4), y1 - y)
        y = y - dy
        if np.max(np.abs(dy)) < 1e-13:
            return y
    assert np.max(np.abs(_mono(params, y, w, spp)[0] - y)) < 1e-11
    return y


def relocate_by_test(params, w0, y0, spp, test, width=2e-3):
    """ω of the root of `test(multipliers)` along orbits re-shot near `y0` (the trivial orbit
    when `y0` is 0), by brentq."""
    last = [np.asarray(y0, float)]

    def f(w):
        if np.any(last[0]):
            last[0] = _shoot(params, w, last[0], spp)
        return test(np.linalg.eigvals(_mono(params, last[0], w, spp)[1]))

    return so.brentq(f, w0 - width, w0 + width, xtol=1e-14, rtol=1e-14)


def _ns(mu):
    return np.prod([mu[i] * mu[j] - 1 for i in range(4) for j in range(i + 1, 4)]).real


def _edge(mu):
    return np.prod(mu - 1).real


# Guesses from `floquet --continue`: case B without friction, Neimark–Sacker of the main
# branch; case A without friction, where the main branch meets the trivial orbit.
POINTS = (
    ("B", "neimark_sacker", 1.0893795, (-0.07701902, 0.48886180, 0.06683415, -0.67624627)),
    ("A", "branch_point", 1.1077613, (0.0, 0.0, 0.0, 0.0)),
)


@pytest.mark.slow
@pytest.mark.parametrize("case, kind, w, y", POINTS)
def test_torus_and_edge_points_match_relocated_points(case, kind, w, y):
    """A Neimark–Sacker point and a tongue edge (the zero-state branch point) against brentq
    on their test functions (∏(μ_iμ_j − 1), det(M − I) of the trivial orbit)."""
    spp = 200
    params = case_params(case).without_friction()
    test = _ns if kind == "neimark_sacker" else _edge
    y0 = _shoot(params, w, np.asarray(y), spp) if np.any(y) else np.zeros(4)
    w0 = relocate_by_test(params, w, y0, spp, test)
    sp = SpecialPoint(kind=kind, value=w0, state=y0, eigenvalues=np.zeros(4))
    names = ("q", "kappa13", "zeta1")
    g = orbit_point_gradients(sp, params, names, config=Shooting(steps_per_period=spp))
    assert g.reason is None
    for name in names:
        v0 = float(getattr(params, name))
        h = 1e-4 * abs(v0)
        ws = [
            relocate_by_test(params.replace(**{name: v0 + s * h}), w0, y0, spp, test)
            for s in (1, -1)
        ]
        assert g.value[name] == pytest.approx((ws[0] - ws[1]) / (2 * h), rel=1e-5), name


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--continue", "--gradients", "q,bogus"], "unknown gradient name 'bogus'"),
        (["--gradients", "q"], "--gradients needs --continue"),
        (["--continue", "--gradients", ","], "--gradients expects NAME"),
    ],
)
def test_cli_gradients_bad_input_exits_2(extra, message, tmp_path, capsys):
    from jaxosc.floquet import main

    assert main(["--case", "A", "--out", str(tmp_path), "--json", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.slow
def test_cli_continue_gradients(tmp_path, capsys):
    """`floquet --continue --gradients`: the fold of case A without friction carries dω/dq
    as central differences of fsolve re-locations give it, a physical name, and keys."""
    from jaxosc.floquet import main

    spp = 200
    params = case_params("A").without_friction()
    w, y = GUESS[False]
    argv = ["--case", "A", "--no-friction", "--omega", "1.71", "--ic", ",".join(map(str, y))]
    argv += ["--continue", "--omega-min", "1.7", "--omega-max", "1.73", "--switch-depth", "0"]
    argv += ["--steps-per-period", str(spp), "--gradients", "q,k13", "--no-plot"]
    assert main([*argv, "--out", str(tmp_path), "--json", "--no-checkpoint"]) == 0
    out = json.loads(capsys.readouterr().out)
    (fold,) = [s for s in out["special_points"] if s["type"] == "fold"]
    assert fold["gradients_reason"] is None and set(fold["gradients"]) == {"q", "k13"}
    assert len(fold["amplitude_gradients"]["q"]) == 2 and fold["a1"] > 0
    z = fold_start(params, False, spp)
    h = 1e-4 * float(params.q)
    zs = [relocate_fold(params.replace(q=params.q + s * h), z, spp) for s in (1, -1)]
    assert fold["gradients"]["q"] == pytest.approx((zs[0][4] - zs[1][4]) / (2 * h), rel=1e-5)
