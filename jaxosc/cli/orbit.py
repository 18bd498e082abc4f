"""`python -m jaxosc.orbit`: one trajectory — time series, phase portraits, Poincaré points.

Defaults follow the paper's orbit figures: case A at omega = 1.15 from (0.55, 0.22, 1.1, -1.1)
(Fig. 121), case B at omega = 1.125 from (0.99, 0.88, 1.1, 0) (Fig. 12).
"""

import sys

import numpy as np

from ..model._cases import CASE_STATE, ORBIT_OMEGA
from ._common import (
    check_budget,
    check_positive_int,
    cli_main,
    context,
    emit_json,
    figure_context,
    log,
    make_parser,
    name_suffix,
    output_dir,
    params_from_args,
    parse_float,
    parse_ic,
    save_figure,
    say,
    setup_jax,
    system_from_args,
    time_unit,
    wants_plot,
    write_data,
)

DEFAULTS = {c: (ORBIT_OMEGA[c], CASE_STATE[c]) for c in CASE_STATE}


def build_parser():
    parser = make_parser("orbit", __doc__)
    parser.add_argument("--omega", default=None, help="forcing frequency (default: per case)")
    parser.add_argument("--transient", type=int, default=100, help="discarded periods (100)")
    parser.add_argument("--periods", type=int, default=50, help="recorded periods (50)")
    parser.add_argument(
        "--no-lyapunov", action="store_true", help="skip the largest Lyapunov exponent"
    )
    parser.add_argument(
        "--lle-periods",
        type=int,
        default=1000,
        help="periods of the record that classifies the motion (1000; 0: the plotted record)",
    )
    parser.add_argument(
        "--lle-steps-per-period",
        type=int,
        default=800,
        help="minimum steps per period of that record (800)",
    )
    return parser


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    from ..analyses._orbit import analyse_orbit
    from ..model._oscillator import OSCILLATOR
    from ..model._params import _check_case

    case = _check_case(args.case)
    omega0, ic0 = DEFAULTS[case]
    omega = omega0 if args.omega is None else parse_float(args.omega, "--omega", positive=True)
    system = system_from_args(args)
    y0 = parse_ic(args.ic, default=ic0, system=system)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=2)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    params = params_from_args(args, omega=omega)
    pdict = system.params_dict(params)
    omega = float(system.frequency_of(params))
    case = case if system == OSCILLATOR else type(system).__name__
    lle_periods = check_positive_int(args.lle_periods, "--lle-periods", minimum=0)
    lle_spp = check_positive_int(args.lle_steps_per_period, "--lle-steps-per-period", minimum=4)
    lle_steps = (transient + max(periods, lle_periods)) * max(spp, lle_spp) * 2 * bool(lle_periods)
    check_budget(
        args,
        steps=(transient + periods) * spp * 2 + lle_steps * (not args.no_lyapunov),
        memory=periods * spp * 80.0,
    )  # the saved record: t, state, accelerations
    out = output_dir(args)
    orb = analyse_orbit(
        params,
        y0,
        transient=transient,
        periods=periods,
        steps_per_period=spp,
        method=args.method,
        lyapunov=not args.no_lyapunov,
        lle_periods=lle_periods,
        lle_steps_per_period=lle_spp,
        system=system,
    )
    payload = {
        "omega": orb.omega,
        "amplitude": orb.amplitude,
        "maxima_u1": orb.maxima_u1,
        "maxima_u2": orb.maxima_u2,
        "strobe": orb.strobe,
        "motion": orb.motion,
        "period": orb.motion_period,
        "final_state": orb.final_state,
        "lle": orb.lle,
        "lle_error": orb.lle_error,
        "status": ["ok", "diverged", "nonfinite", "overflow"][orb.status],
    }
    stem = f"orbit_{case}_w{omega:g}" + name_suffix(args)
    files = [
        str(
            write_data(
                out / f"{stem}.npz",
                {
                    "ts": orb.ts,
                    "ys": orb.ys,
                    "strobe": orb.strobe,
                    "maxima_u1": orb.maxima_u1,
                    "maxima_u2": orb.maxima_u2,
                    "lle_running": orb.lle_running,
                },
                {
                    "command": "orbit",
                    "case": case,
                    "params": pdict,
                    "settings": {
                        "ic": y0,
                        "transient": transient,
                        "periods": periods,
                        "steps_per_period": spp,
                        "method": args.method,
                    },
                    "result": payload,
                },
            )
        )
    ]
    if wants_plot(args, system):
        from ..plots import plot_orbit, plot_system_orbit

        if system == OSCILLATOR:
            fig = plot_orbit(orb, context=figure_context(case, params, system))
        else:
            fig = plot_system_orbit(orb, system)
        files += save_figure(fig, out, stem)
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        k = f" (period {orb.motion_period})" if orb.motion_period else ""
        say(f"{context(system, case, omega)}, ic = {np.asarray(y0).tolist()}: {orb.motion}{k}")
        say(
            "amplitudes (sqrt2 RMS): "
            + ", ".join(f"a{i + 1} = {a:.5f}" for i, a in enumerate(orb.amplitude))
        )
        if np.isfinite(orb.lle):  # not computed with --no-lyapunov or an adaptive method
            err = orb.lle_error
            note = f" +- {err:.2g}" if np.isfinite(err) else ""
            say(f"largest Lyapunov exponent: {orb.lle:.5g}{note} per unit {time_unit(system)}")
        log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())
