"""The README's benchmark commands keep working at small sizes, and report what they claim: every
method's row, with the error after the span against the tight DOP853 reference."""

import pytest

from avid_warp.cli import main


def test_bench_propagate_defaults_run_small(capsys):
    main(["bench", "propagate", "--n", "200", "--days", "0.025", "--device", "cpu"])
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line and not line.startswith(("#", " " * 8 + "N"))]
    methods = {(row[1], row[2]): row for row in rows if len(row) == 9}
    # the default integrators (with the default random body rates, also for RK4 at 10 s), 3DOF and 6DOF
    for method in ("dop853:1e-09", "dop853:1e-11", "rk4:10"):
        for six in ("no", "yes"):
            assert (method, six) in methods, rows
    errors = {key: float(row[7]) for key, row in methods.items()}
    assert errors[("dop853:1e-11", "no")] < errors[("dop853:1e-09", "no")] < 1.0  # metres, tighter is better
    assert errors[("dop853:1e-09", "yes")] == pytest.approx(errors[("dop853:1e-09", "no")], rel=1e-6)
