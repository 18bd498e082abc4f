r"""Design through differentiable folds: put the jump down of case A at a chosen beam speed.

Case A with friction (Table 1): the up sweep on the large-amplitude branch jumps down where the
CxA branch folds, at about 65.7 rad/s. Which excitation depth q (the beam's stiffness
difference) moves that jump to 62 rad/s, with 0.15 <= q <= 0.35? And which q in the same range
makes the hysteresis band (jump down − jump up) widest?

    python examples/design_fold.py [OUT_DIR]

prints both results and writes them to OUT_DIR/design_fold.json (default /tmp/jaxosc-demo).
Each design locates the jump points once and follows them by Newton on their bordered
systems, the solver stepping on the logistic reparametrisation of the bounds
(`jaxosc.design_jumps`, docs/identify.md "Design").
"""

import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jaxosc  # noqa: E402


def main(out_dir="/tmp/jaxosc-demo"):
    phys = jaxosc.physical_case("A")
    target = 62.0
    placed = jaxosc.design_jumps(phys, "q", (0.15, 0.35), target=target, which="down")
    widened = jaxosc.design_jumps(phys, "q", (0.15, 0.35), widen=True)
    print(
        f"jump down at {target} rad/s: q = {placed.value:.6f} (start {placed.start:.5f}); "
        f"jump down {placed.omega_down:.9f} rad/s, error {placed.error:.2e}, "
        f"{placed.iterations} steps, {placed.message}"
    )
    print(
        f"widest band: q = {widened.value:.6f}; band {widened.start_band:.4f} -> "
        f"{widened.band:.4f} rad/s ({widened.omega_up:.4f} .. {widened.omega_down:.4f}), "
        f"{widened.message}"
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "design_fold.json"
    path.write_text(json.dumps({"target": placed.to_dict(), "band": widened.to_dict()}, indent=1))
    print(f"wrote {path}")
    return placed, widened


if __name__ == "__main__":
    main(*sys.argv[1:2])
