"""Gradients of located CxA special points (implicit differentiation of the bordered defining
systems) against central differences of points re-located by the *standard* extended systems
(solved here with scipy), against a closed-form Mathieu tongue edge, and the CLI flag."""

import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize

from jaxosc import case_params
from jaxosc.averaging._response import (
    FLOWS,
    PhysicalMap,
    cxa_problem,
    frequency_response_branches,
    special_point_gradients,
    trivial_branch_points,
)
from jaxosc.continuation._sensitivity import point_gradients, point_sensitivity, refine_point
from jaxosc.model._params import physical_case, to_nondimensional

NAMES = ("q", "kappa13", "zeta1", "mu", "p", "sigma1")


def _F(z, w, params):
    return FLOWS["sign"](z, params.replace(omega=w))


def _Jf(z, w, params):
    return jax.jacfwd(_F)(z, w, params)


def _fold_system(X, phi0, params):
    z, w, phi = X[:4], X[4], X[5:]
    return jnp.concatenate([_F(z, w, params), _Jf(z, w, params) @ phi, (phi0 @ phi - 1)[None]])


def _hopf_system(X, q0, l0, params):
    z, w, q, kap = X[:4], X[4], X[5:9], X[9]
    A = _Jf(z, w, params)
    norm = jnp.stack([q0 @ q - 1, l0 @ q])
    return jnp.concatenate([_F(z, w, params), A @ (A @ q) + kap * q, norm])


_SYSTEMS = {
    kind: (eqx.filter_jit(R), eqx.filter_jit(jax.jacfwd(R)))
    for kind, R in (("fold", _fold_system), ("hopf", _hopf_system))
}


def relocate(params, sp):
    """Re-locate a fold or Hopf point at `params` by the standard extended system (scipy
    `root`, `hybr`, Jacobian by JAX): fold {F, Dx F phi, phi0 . phi - 1}; Hopf {F,
    (Dx F)^2 q + kappa q, q0 . q - 1, (Dx F q0) . q}."""
    z0, w0 = np.asarray(sp.state), float(sp.value)
    A0 = np.asarray(_Jf(z0, w0, params))
    if sp.kind == "fold":
        phi0 = np.linalg.svd(A0)[2][-1]
        X0, extra = np.concatenate([z0, [w0], phi0]), (phi0,)
    else:
        ev, V = np.linalg.eig(A0)
        k = int(np.argmin(np.abs(ev.real)))
        q0 = np.real(V[:, k]) / np.linalg.norm(np.real(V[:, k]))
        X0, extra = np.concatenate([z0, [w0], q0, [ev[k].imag ** 2]]), (q0, A0 @ q0)
    R, DR = _SYSTEMS[sp.kind]
    sol = scipy.optimize.root(
        lambda X: np.asarray(R(X, *extra, params)),
        X0,
        jac=lambda X: np.asarray(DR(X, *extra, params)),
        method="hybr",
        options={"xtol": 1e-15},
    )
    assert np.max(np.abs(np.asarray(R(sol.x, *extra, params)))) < 1e-12
    return sol.x[4], 2 * np.hypot(sol.x[[0, 2]], sol.x[[1, 3]])


def central(params, sp, name, h=1e-6):
    x = float(getattr(params, name))
    plus = relocate(params.replace(**{name: x + h}), sp)
    minus = relocate(params.replace(**{name: x - h}), sp)
    return (plus[0] - minus[0]) / (2 * h), (plus[1] - minus[1]) / (2 * h)


@pytest.fixture(scope="module")
def case_a():
    out = {}
    for friction in (False, True):
        params = case_params("A", friction=friction)
        out[friction] = params, frequency_response_branches(params, 0.95, 1.65)
    return out


@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize("kind", ["fold", "hopf"])
def test_gradients_match_relocated_points(case_a, friction, kind):
    params, response = case_a[friction]
    points = [sp for _, sp in response.special_points() if sp.kind == kind]
    assert points
    problem = cxa_problem()
    for sp in points[:2]:
        g = point_gradients(problem, sp, params, NAMES)
        assert g.condition < 1e4  # a well-conditioned point
        for name in NAMES:
            dw, da = central(params, sp, name)
            scale = max(abs(dw), 1e-2)
            assert abs(g.value[name] - dw) <= 1e-5 * scale, (kind, sp.value, name)
            ascale = max(np.max(np.abs(da)), 1e-2)
            assert np.max(np.abs(g.amplitude[name] - da)) <= 1e-5 * ascale, (sp.value, name)


def test_tongue_edges_match_relocation_by_the_response():
    """Trivial-state points: against central differences of `trivial_branch_points` (the
    determinant bracketed by the core's root search, not the bordered system)."""
    params = case_params("B", friction=False)
    edges = trivial_branch_points(params, 0.9, 1.4)
    assert len(edges) == 2
    problem = cxa_problem()
    for k, sp in enumerate(edges):
        g = point_gradients(problem, sp, params, ("q", "zeta1", "mu"))
        for name in ("q", "zeta1", "mu"):
            x, h = float(getattr(params, name)), 1e-5
            wp = trivial_branch_points(params.replace(**{name: x + h}), 0.9, 1.4)[k].value
            wm = trivial_branch_points(params.replace(**{name: x - h}), 0.9, 1.4)[k].value
            fd = (wp - wm) / (2 * h)
            assert abs(g.value[name] - fd) <= 1e-6 * max(abs(fd), 1e-2), (k, name)
        assert np.all(g.amplitude["q"] == 0.0)


@pytest.mark.parametrize("zeta", [0.0, 0.02])
def test_mathieu_tongue_edge_closed_form(zeta):
    """mu = 0 leaves cart 1 a damped Mathieu oscillator u'' + 2 zeta u' + (1 + q cos 2 w t) u
    = 0. Its averaged trivial state A' = (i/2w)[(1 - w^2 + 2 i zeta w) A + (q/2) conj(A)] is
    singular where h = (1 - w^2)^2 + 4 zeta^2 w^2 - q^2/4 = 0 (for zeta = 0: w^2 = 1 -+ q/2),
    so dw/dq = -h_q/h_w and dw/dzeta = -h_zeta/h_w (implicit function theorem on h)."""
    q = 0.2
    params = case_params("A", friction=False).replace(mu=0.0, q=q, zeta1=zeta, kappa21=4.0)
    edges = trivial_branch_points(params, 0.8, 1.3)
    assert len(edges) == 2
    problem = cxa_problem()
    for sp in edges:
        w = sp.value
        h_w = -4 * w * (1 - w * w) + 8 * zeta**2 * w
        assert abs((1 - w * w) ** 2 + 4 * zeta**2 * w * w - q * q / 4) < 1e-13
        g = point_gradients(problem, sp, params, ("q", "zeta1"))
        assert abs(g.value["q"] - (q / 2) / h_w) < 1e-10
        assert abs(g.value["zeta1"] - (-8 * zeta * w * w) / h_w) < 1e-10
        if zeta == 0.0:
            # w^2 = 1 -+ q/2: dw/dq = -+ 1/(4 w)
            assert abs(abs(g.value["q"]) - 1 / (4 * w)) < 1e-10


@pytest.mark.slow
def test_jax_transforms_through_refine_point():
    """`refine_point` is differentiable: jax.jacfwd and jax.grad of a tongue edge's omega give
    `point_gradients`' dw/dq."""
    params = case_params("B", friction=False)
    sp = trivial_branch_points(params, 0.9, 1.4)[0]
    problem = cxa_problem()
    g = point_gradients(problem, sp, params, ("q",))

    def omega(q):
        return refine_point(problem, sp, params.replace(q=q))[-1]

    q = jnp.asarray(float(params.q))
    assert abs(float(omega(q)) - sp.value) < 1e-12
    assert abs(float(jax.jacfwd(omega)(q)) - g.value["q"]) < 1e-9
    assert abs(float(jax.grad(omega)(q)) - g.value["q"]) < 1e-9


def test_physical_gradients_by_the_chain_rule(case_a):
    """d w/d k13 through `to_nondimensional` = sum of d w/d kappa * d kappa/d k13."""
    params, response = case_a[True]
    phys = physical_case("A")
    build = PhysicalMap(phys, {}, friction=True, friction_law=params.friction)
    rebuilt = build({"k13": phys.k13, "T": phys.T1})
    for name in ("mu", "p", "q", "kappa13", "kappa23", "zeta1", "sigma1", "sigma2"):
        assert float(getattr(rebuilt, name)) == float(getattr(params, name))
    names = ("k13", "T", "kappa13", "kappa23", "sigma1", "sigma2")
    problem = cxa_problem()
    folds = [sp for _, sp in response.special_points() if sp.kind == "fold"][:2]
    rows = []
    for sp in folds:
        theta = {n: jnp.asarray(float(getattr(phys, n if n != "T" else "T1"))) for n in names[:2]}
        gp = point_sensitivity(problem, sp, build, theta).value
        gn = point_gradients(problem, sp, params, names[2:]).value
        rows.append({"gradients": {**gp, **gn}})

    def nd(k13, T):
        p = to_nondimensional(phys.set_tied(k13=k13, T=T))
        return jnp.stack([p.kappa13, p.kappa23, p.sigma1, p.sigma2])

    dk = np.asarray(jax.jacfwd(nd)(phys.k13, phys.T1))
    dT = np.asarray(jax.jacfwd(nd, argnums=1)(phys.k13, phys.T1))
    for row in rows:
        g = row["gradients"]
        chain = np.array([g["kappa13"], g["kappa23"], g["sigma1"], g["sigma2"]])
        assert abs(g["k13"] - chain @ dk) <= 1e-10 * max(abs(g["k13"]), 1e-12)
        assert abs(g["T"] - chain @ dT) <= 1e-10 * max(abs(g["T"]), 1e-12)


def test_branch_points_off_the_trivial_state_get_none():
    params = case_params("B", friction=False)
    response = frequency_response_branches(params, 1.0, 1.15)
    rows = special_point_gradients(response, params, ("q",))
    kinds = [sp.kind for _, sp in response.special_points()]
    for (_, sp), row in zip(response.special_points(), rows, strict=True):
        if sp.kind == "branch_point" and np.any(sp.state):
            assert row["gradients"]["q"] is None and "not a regular point" in row["reason"]
        else:
            assert isinstance(row["gradients"]["q"], float)
    assert "branch_point" in kinds


def test_cli_flag(tmp_path, capsys):
    from jaxosc.cli.frequency_response import main

    out = str(tmp_path)
    rc = main(
        [
            "--case",
            "A",
            "--no-friction",
            "--omega-min",
            "1.0",
            "--omega-max",
            "1.25",
            "--no-plot",
            "--gradients",
            "q,k13",
            "--out",
            out,
            "--json",
        ]
    )
    assert rc in (0, None)
    data = json.loads(capsys.readouterr().out)
    assert data["special_points"]
    for sp in data["special_points"]:
        assert {"type", "omega", "a1", "a2", "branch", "check", "beta"} <= set(sp)
        assert set(sp["gradients"]) == {"q", "k13"} == set(sp["amplitude_gradients"])
        assert "gradients_reason" in sp
        if sp["type"] in ("fold", "hopf"):
            assert isinstance(sp["gradients"]["q"], float)
            assert len(sp["amplitude_gradients"]["q"]) == 2
    # the summary prints the gradients of every special point beside it
    argv = ["--case", "A", "--no-friction", "--omega-min", "1.0", "--omega-max", "1.25"]
    rc = main([*argv, "--no-plot", "--gradients", "q,k13", "--out", out])
    assert rc in (0, None)
    text = capsys.readouterr().out
    for sp in data["special_points"]:
        if sp["gradients"]["q"] is not None:
            assert f"d omega/d q = {sp['gradients']['q']:.6g}" in text
    rc = main(["--case", "A", "--no-plot", "--gradients", "q,nope", "--out", out])
    assert rc == 2
    err = capsys.readouterr().err
    assert "unknown gradient name 'nope'" in err and len(err.strip().splitlines()) == 1
    # a bare --gradients names the choices, in one line
    for bare in (["--gradients"], ["--gradients", "--no-plot"]):
        rc = main(["--case", "A", *bare, "--out", out])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "known: mu, p, q" in err[0] and "k13" in err[0]
