"""The README's benchmark commands keep working at small sizes, and report what they claim: every
method's row, with the error after the span against the tight DOP853 reference."""

import pytest

from avid_warp.bench import heyoka_ref
from avid_warp.cli import main


def test_bench_propagate_defaults_run_small(capsys):
    main(["bench", "propagate", "--n", "200", "--days", "0.025", "--device", "cpu", "--sample", "8"])
    text = capsys.readouterr().out
    rows = [line.split() for line in text.splitlines() if line and not line.startswith(("#", " " * 8 + "N"))]
    methods = {(row[1], row[2]): row for row in rows if len(row) == 11}
    # the default integrators (with the default random body rates, also for RK4 at 10 s), 3DOF and 6DOF
    for method in ("dop853:1e-09", "dop853:1e-11", "rk4:10"):
        for six in ("no", "yes"):
            assert (method, six) in methods, rows
    errors = {key: float(row[7]) for key, row in methods.items()}
    assert errors[("dop853:1e-11", "no")] < errors[("dop853:1e-09", "no")] < 1.0  # metres, tighter is better
    assert errors[("dop853:1e-09", "yes")] == pytest.approx(errors[("dop853:1e-09", "no")], rel=1e-6)
    for row in methods.values():
        assert float(row[8]) <= float(row[7])  # the median error is at most the max
    if heyoka_ref.load_heyoka() is None:
        assert "heyoka is not installed" in text
    else:
        # the reference is heyoka's, and heyoka's own batch-mode row is the ratio column's unit
        assert "against heyoka" in text
        assert ("heyoka:1e-09", "no") in methods
        assert float(methods[("heyoka:1e-09", "no")][7]) < 0.1  # its 1e-9 run against its 1e-15 run [m]
        assert float(methods[("heyoka:1e-09", "no")][10]) == 1.0
        assert all(row[10] != "-" for row in methods.values())


def _table(text, width):
    return [line.split() for line in text.splitlines() if line and not line.startswith("#") and
            len(line.split()) == width and line.split()[0] != "gravity"]


def test_bench_device_defaults_run_small_on_the_cpu(capsys):
    main(["bench", "device", "--device", "cpu", "--n", "200", "--gravity", "zonal:6", "--span", "3600"])
    rows = _table(capsys.readouterr().out, 12)
    assert {row[2] for row in rows} == {"dop853:1e-09", "rk4:10"}  # the default methods, RK4 included
    assert all(float(row[7]) < 1.0 for row in rows)  # metres after an hour against the reference
    expected = "self" if heyoka_ref.load_heyoka() is None else "heyoka"  # zonal: heyoka at 1e-15 when installed
    assert {row[8] for row in rows} == {expected}


def test_bench_method_lists_are_checked(capsys):
    assert main(["bench", "device", "--device", "cpu", "--n", "10", "--methods", "euler:1"]) == 2
    assert "--methods items must be dop853:RTOL or rk4:DT" in capsys.readouterr().err
    assert main(["bench", "propagate", "--n", "10", "--integrators", "rk4:-10"]) == 2
    assert "--integrators items need a value > 0" in capsys.readouterr().err


def test_bench_device_drag_times_each_model_against_gravity_only(capsys):
    from avid_warp.bench import drag as bench_drag

    main(["bench", "device", "--device", "cpu", "--n", "100", "--gravity", "zonal:6", "--methods", "dop853:1e-9",
          "--span", "3600", "--drag", "exponential", "--attitude", "both", "--sample", "8"])
    rows = _table(capsys.readouterr().out, 12)
    assert [(row[3], row[4]) for row in rows] == [("no", "none"), ("no", "exponential"),
                                                  ("yes", "none"), ("yes", "exponential")]
    for row in rows:
        assert float(row[10]) <= float(row[9]) < 1.0  # metres after an hour against DOP853 rtol 1e-13 on the
        assert float(row[11]) > 0.0  # same equations; the median at most the max
    assert {row[11] for row in rows if row[4] == "none"} == {"1.00"}  # the unit of the cost column
    # the timed drag run has the drag: every object an area, the model in the simulation; the baseline none
    r, v = bench_drag.leo_shell(4, seed=1)
    sim = bench_drag._sim(bench_drag.GravityModel.zonal(2), r, v, "cpu", False, bench_drag.ExponentialAtmosphere(),
                          bench_drag.Earth())
    assert sim.atmosphere is not None
    assert sim.population.obj_drag_area.numpy()[:4].tolist() == [bench_drag.DRAG_AREA] * 4
    assert bench_drag.parse_drag("msis,exponential") == ("none", "exponential", "msis")
    capsys.readouterr()
    assert main(["bench", "device", "--device", "cpu", "--n", "10", "--drag", "jacchia"]) == 2
    assert ("--drag items must be among ['none', 'exponential', 'msis', 'aero-exponential', 'aero-msis']"
            in capsys.readouterr().err)


def test_bench_device_aero_times_the_table_against_gravity_only(capsys):
    """--drag aero-exponential: every object flies the sphere-cone table (force and 6DOF moment), timed
    against the gravity-only run; its error is against the coupled DOP853 reference."""
    from avid_warp.bench import drag as bench_drag

    main(["bench", "device", "--device", "cpu", "--n", "40", "--gravity", "zonal:2", "--methods", "dop853:1e-9",
          "--span", "1800", "--drag", "aero-exponential", "--rotation", "coupled", "--sample", "4"])
    text = capsys.readouterr().out
    assert "rotation coupled" in text
    rows = _table(text, 12)
    assert [(row[3], row[4]) for row in rows] == [("yes", "none"), ("yes", "aero-exponential")]
    assert float(rows[0][9]) < 0.1 and float(rows[1][9]) < 0.1  # metres after 30 min, same equations
    assert rows[0][11] == "1.00" and float(rows[1][11]) > 0.0
    # the timed aero run: the shipped table on every object, no cannonball, the CoP behind the CoM
    r, v = bench_drag.leo_shell(3, seed=1)
    sim = bench_drag._sim(bench_drag.GravityModel.zonal(2), r, v, "cpu", True, bench_drag.ExponentialAtmosphere(),
                          bench_drag.Earth(), bench_drag.bench_aero(), "coupled")
    pop = sim.population
    assert pop.obj_aero_table.numpy()[:3].tolist() == [0, 0, 0]
    assert pop.obj_drag_area.numpy()[:3].tolist() == [0.0] * 3
    assert pop.obj_aero_ref_area.numpy()[:3].tolist() == [bench_drag.DRAG_AREA] * 3
    assert pop.obj_aero_cop.numpy()[0].tolist() == list(bench_drag.AERO_COP_BODY)
    # the table read is the CSV's: Mach 10, alpha 0 row against the file's line (modified Newtonian)
    lines = open(bench_drag.asset_path(bench_drag.AERO_TABLE)).read().splitlines()
    cd_file = next(float(x.split(",")[2]) for x in lines if x.startswith("10,0,"))
    table = bench_drag.bench_aero().table
    assert table.evaluate(mach=10.0, alpha=0.0)[0, 0] == pytest.approx(cd_file, rel=1e-12)
    assert bench_drag.parse_drag("aero-msis,msis,aero-exponential") == ("none", "msis", "aero-exponential",
                                                                        "aero-msis")


def test_bench_drag_errors_leave_out_objects_that_ended():
    """An object deactivated in the timed run or its reference keeps its last state: its distance to the
    other run is no integrator error, so err and med leave it out and the row counts it."""
    import numpy as np

    from avid_warp.bench import drag as bench_drag

    class Ran:
        ends = {"id": np.array([2])}

        def state(self):
            return {"r": np.array([[1.0, 0, 0], [0, 3.0, 0], [0, 0, 1e6], [0, 0, 0], [5.0, 0, 0]])}

    reference = (np.zeros((4, 3)), {3})
    (err, med), ended = bench_drag._errors(Ran(), reference, 4)
    assert (err, med, ended) == (3.0, 2.0, 2)  # objects 0, 1 kept (1 m, 3 m); 2 and 3 ended; 4 outside k


def test_bench_burns_rows_and_accuracy():
    """bench burns: the three rows (no / late / yes), the burns' own error against the rtol 1e-13
    reference within a metre after 20 min, and the burning rows taking more steps (breakpoints)."""
    from avid_warp.bench.burns import bench_burns

    lines = []
    rows = bench_burns([64], device="cpu", span=1200.0, length=100.0, sample=8, out=lines.append)
    assert [r["burns"] for r in rows] == ["no", "late", "yes"]
    assert all(r["err_m"] < 1.0 for r in rows)
    assert rows[2]["steps_per_obj"] > rows[0]["steps_per_obj"]
    assert rows[0]["cost"] == 1.0 and len(lines) == 2 + 3


def test_bench_bad_device_is_one_line_and_exit_2(capsys):
    from avid_warp.cli import main

    assert main(["bench", "device", "--device", "cuda:97", "--n", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("avid-warp bench: error: device must be") and "Traceback" not in "\n".join(err)
