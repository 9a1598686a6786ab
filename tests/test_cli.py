"""The redctl CLI: dispatch table, solve / validate / methods, exit codes, no tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from controller import cli
from controller.cli import SUBCOMMANDS, main
from controller.methods import method_names
from controller.qp import installed_backends, verified_backends

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "config" / "seed"
REDCTL = ROOT / ".venv" / "bin" / "redctl"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_table(capsys):
    code, out, err = run(capsys, "solve", str(SEED / "ex3_4r.yaml"))
    assert code == 0 and err == ""
    assert "method sns, status ok" in out
    assert "2.8235" in out and "0.7059" in out and "saturated" in out
    assert "ee_velocity" in out


def test_solve_json_has_the_solution_fields(capsys):
    code, out, _ = run(capsys, "solve", str(SEED / "ex4_3r.yaml"), "--method", "augmented", "--json")
    assert code == 0
    data = json.loads(out)
    assert {"method", "qdot", "scales", "residuals", "saturated", "status", "ranks",
            "singular", "joint_names", "levels", "q", "box"} <= set(data)
    assert data["method"] == "augmented" and data["ranks"] == [2, 1, 3]
    assert data["levels"] == ["primary", "auxiliary"]
    assert data["box"]["lower"] == [None, None, None]  # inf is not JSON


def test_solve_guarded_reports_the_fallback(capsys):
    code, out, _ = run(capsys, "solve", str(SEED / "ex3_4r.yaml"), "--method", "pinv",
                       "--guarded", "--json")
    data = json.loads(out)
    assert code == 0 and data["method"] == "sns"
    assert data["info"]["fallback"] == "sns"
    assert data["info"]["raw_violation"] == pytest.approx(1 / 3)


def test_solve_with_solver(capsys):
    for backend in verified_backends():
        code, out, _ = run(capsys, "solve", str(SEED / "ex4_3r.yaml"), "--method", "hqp",
                           "--solver", backend, "--json")
        assert code == 0 and json.loads(out)["info"]["backend"] == backend


def test_validate_ok(capsys):
    code, out, _ = run(capsys, "validate", str(SEED / "ex1_elbow_3r.yaml"))
    assert code == 0
    assert "ok" in out and "weights=inertia" in out and "elbow_3r" in out


def test_methods_lists_methods_and_backends(capsys):
    code, out, _ = run(capsys, "methods")
    assert code == 0
    for name in method_names():
        assert name in out
    for backend in installed_backends():
        assert backend in out
    code, out, _ = run(capsys, "methods", "--json")
    data = json.loads(out)
    assert set(data["methods"]) == set(method_names()) and data["backends"] == installed_backends()
    # both kinds, each on its own line
    assert data["backends"] == data["native_backends"] + data["qpsolvers_backends"]
    assert all(b.startswith("qpsolvers:") for b in data["qpsolvers_backends"])
    assert "daqp" in data["native_backends"] and "qpsolvers:daqp" in data["qpsolvers_backends"]


BAD = {
    "unknown_key": ("stack[0].tasks[0].speed", lambda r: r["stack"][0]["tasks"][0].update(speed=1)),
    "wrong_type": ("control.rate_hz", lambda r: r["control"].update(rate_hz=[100])),
    "wrong_length": ("limits.velocity", lambda r: r["limits"].update(velocity=[1, 2, 3])),
    "unknown_frame": ("stack[0].tasks[0].frame", lambda r: r["stack"][0]["tasks"][0].update(frame="x0")),
    "unknown_method": ("method.name", lambda r: r["method"].update(name="snss")),
    "unknown_backend": ("method.options.backend",
                        lambda r: r.update(method={"name": "hqp", "options": {"backend": "mosek"}})),
}


def seed_ex3() -> dict:
    return yaml.safe_load((SEED / "ex3_4r.yaml").read_text())


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_yaml_exits_2_naming_the_path(case, tmp_path, capsys):
    path, edit = BAD[case]
    raw = seed_ex3()
    edit(raw)
    file = tmp_path / f"{case}.yaml"
    file.write_text(yaml.safe_dump(raw, sort_keys=False))
    for command in ("validate", "solve"):
        code, out, err = run(capsys, command, str(file))
        assert code == 2 and out == ""
        assert path in err and str(file) in err
        assert "Traceback" not in err


def test_malformed_yaml_exits_2(tmp_path, capsys):
    file = tmp_path / "mal.yaml"
    file.write_text("robot: {dh: [\nstack: : x\n")
    code, _, err = run(capsys, "validate", str(file))
    assert code == 2 and "malformed YAML" in err and "line 2" in err and str(file) in err


def test_several_errors_in_one_file(tmp_path, capsys):
    raw = seed_ex3()
    for _, edit in BAD.values():
        edit(raw)
    file = tmp_path / "many.yaml"
    file.write_text(yaml.safe_dump(raw, sort_keys=False))
    code, _, err = run(capsys, "validate", str(file))
    assert code == 2
    for path, _ in BAD.values():
        if path != "method.name":  # replaced by the unknown_backend edit
            assert path in err
    assert "5 error(s)" in err


def test_unknown_override_exits_2(capsys):
    code, _, err = run(capsys, "solve", str(SEED / "ex3_4r.yaml"), "--solver", "cplex")
    assert code == 2 and "cplex" in err and "daqp" in err and "Traceback" not in err


def test_usage(capsys):
    code, _, err = run(capsys)
    assert code == 2 and "solve" in err
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "validate" in out and "methods" in out
    code, _, err = run(capsys, "nope")
    assert code == 2 and "invalid choice" in err


def test_table_hides_modules_that_do_not_import(monkeypatch, capsys):
    monkeypatch.setitem(SUBCOMMANDS, "ghost", "controller.no_such_module")
    monkeypatch.setitem(SUBCOMMANDS, "ghost2", "controller.cli_solve:no_such_object")
    assert cli.load_subcommand("ghost") is None and cli.load_subcommand("ghost2") is None
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "ghost" not in out and "solve" in out
    for name in ("serve", "sim", "demo", "compare", "bench"):
        assert name in SUBCOMMANDS


def test_other_redctl_errors_exit_1(monkeypatch, capsys):
    from controller.errors import SolverError

    def boom(args):
        raise SolverError("daqp", "exploded")

    monkeypatch.setattr("controller.cli_solve.methods.run", boom)
    code, _, err = run(capsys, "methods")
    assert code == 1 and "exploded" in err and "Traceback" not in err


def test_installed_console_script():
    assert REDCTL.exists(), "the lead installs the package editable into .venv"
    res = subprocess.run([str(REDCTL), "solve", str(SEED / "ex3_4r.yaml"), "--method", "pinv",
                          "--json"], check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["status"] == "box_violated"
    assert data["qdot"] == pytest.approx([2.6667, 2.0, 1.3333, 0.6667], abs=1e-4)
    res = subprocess.run([str(REDCTL), "validate", str(ROOT / "config" / "nope.yaml")],
                         check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr and "nope.yaml" in res.stderr


def test_module_entry_point():
    res = subprocess.run([sys.executable, "-m", "controller.cli", "methods", "--json"],
                         check=False, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert res.returncode == 0 and "hqp" in json.loads(res.stdout)["methods"]
