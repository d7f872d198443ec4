"""Property-based: any finite or non-finite plant parameters and initial states given to ``simulate``
end in a result (exit 0), a one-line refusal (exit 2) or a one-line failed simulation (exit 3) —
never a traceback."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smc_mujoco.cli import main

anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 0.2, 2.19, 16.69, 0.01]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    scenario=st.sampled_from(["A-origin", "B-2", "C-1"]),
    params=st.dictionaries(st.sampled_from(["J", "Fs", "Fc", "vs", "sigma", "TL"]), anything, max_size=6),
    e0=st.one_of(st.none(), st.tuples(anything, anything)),
)
def test_simulate_never_tracebacks(capsys, scenario, params, e0):
    argv = ["simulate", "--scenario", scenario, "--duration", "0.01", "--json"]
    for name, value in params.items():
        argv += ["--param", f"{name}={value!r}"]
    if e0 is not None:
        argv += ["--e0", f"{e0[0]!r},{e0[1]!r}"]
    code = main(argv)
    out, err = capsys.readouterr()
    assert code in (0, 2, 3), err
    assert "Traceback" not in err
    if code != 0:
        assert out == ""
        lines = [ln for ln in err.splitlines() if "warning:" not in ln]
        assert len(lines) == 1 and lines[0].startswith("smc-mujoco: "), err
