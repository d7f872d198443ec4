"""The polynomial coefficients of :mod:`smc_mujoco.servo.elementary`: ``python scripts/elementary_coefficients.py``.

Each polynomial interpolates its function at the Chebyshev nodes of its interval, computed in python-flint's
arb at 300 bits (the Vandermonde system solved in arb), and each coefficient is then rounded to the nearest
double. Prints the three tuples as the module writes them (hexadecimal, exact); ``tests/test_elementary.py``
checks that the module's constants are these.
"""

from __future__ import annotations

from collections.abc import Callable

from flint import arb, arb_mat, ctx

#: Where tanh leaves its polynomial (the module's TANH_SMALL).
TANH_SMALL = "0.625"


def chebyshev_interpolant(f: Callable[[arb], arb], a: arb, b: arb, degree: int) -> list[float]:
    """The monomial coefficients (constant first) of f's interpolant at the ``degree + 1`` Chebyshev nodes of [a, b].

    Args:
        f: the function, on arb balls.
        a, b: the interval.
        degree: the polynomial's degree.

    Returns:
        the coefficients, each the double nearest the arb ball's midpoint.
    """
    pi = arb.pi()
    nodes = [(a + b) / 2 + (b - a) / 2 * ((2 * j + 1) * pi / (2 * (degree + 1))).cos() for j in range(degree + 1)]
    vander = arb_mat([[x**k for k in range(degree + 1)] for x in nodes])
    c = vander.solve(arb_mat([[f(x)] for x in nodes]))
    return [float(c[k, 0].mid()) for k in range(degree + 1)]


def _atan_g(u: arb) -> arb:
    t = u.sqrt()
    return (t.atan() - t) / (t * u)


def _tanh_h(u: arb) -> arb:
    t = u.sqrt()
    return (t.tanh() - t) / (t * u)


def coefficients() -> dict[str, list[float]]:
    """The three tuples: ``EXP_COEFFS``, ``ATAN_COEFFS``, ``TANH_COEFFS`` (see the module's docstring)."""
    old, ctx.prec = ctx.prec, 300
    try:
        tiny = arb("1e-60")  # g and h are 0/0 at u = 0; the nodes never reach it
        half_ln2 = arb(2).log() / 2
        return {
            "EXP_COEFFS": chebyshev_interpolant(lambda r: r.exp(), -half_ln2, half_ln2, 12),
            "ATAN_COEFFS": chebyshev_interpolant(_atan_g, tiny, (arb(2).sqrt() - 1) ** 2, 10),
            "TANH_COEFFS": chebyshev_interpolant(_tanh_h, tiny, arb(TANH_SMALL) ** 2, 10),
        }
    finally:
        ctx.prec = old


def main() -> int:
    for name, values in coefficients().items():
        print(f"{name} = _hex(")
        for i in range(0, len(values), 4):
            print("    " + " ".join(f'"{v.hex()}",' for v in values[i : i + 4]))
        print(")")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
