"""The FMI Cross-Check tree of ``flexbeam-build SCENE --cross-check DIR``
(flexbeam_tools/cross_check.py): FMPy's vendor-repository validator finds no problem in
it, and FMPy's result validation accepts FMPy's Model Exchange run (at the FMU's
declared tolerance) against its reference. On the FMUs the other tests build."""
import fmpy
import pytest
from fmpy.cross_check import validate_result
from fmpy.cross_check.validate_vendor_repo import read_csv, validate_repo, validate_test_fmu
from fmpy.util import read_ref_opt_file

import build_fmu
from flexbeam_tools.cross_check import write_cross_check
from support.fmu import fmu_path


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["two_link", "two_link_torque"])
def test_the_cross_check_tree_validates(scene, fmu, tmp_path):
    folders = write_cross_check(fmu(scene), tmp_path)
    version = fmpy.read_model_description(str(fmu(scene))).fmiVersion
    assert [f.relative_to(tmp_path).parts[:3] for f in folders] == \
        [("fmus", version, "cs"), ("fmus", version, "me")]
    count, _, problems = validate_repo(str(tmp_path))
    assert count == 2 and problems == []
    for folder in folders:  # validate_repo checks FMI 1.0 and 2.0 only: each folder too
        assert validate_test_fmu(str(folder)) == []
        assert (folder / f"{scene}_in.csv").is_file() == (scene == "two_link_torque")


@pytest.mark.slow
def test_fmpys_result_validation_accepts_its_model_exchange_run(tmp_path):
    """At the FMU's declared tolerance, against the co-simulation reference (two_link:
    the Model Exchange kernels the other tests compile)."""
    me = write_cross_check(fmu_path("two_link"), tmp_path)[1]
    options = read_ref_opt_file(str(me / "two_link_ref.opt"))
    result = fmpy.simulate_fmu(str(me / "two_link.fmu"), fmi_type="ModelExchange",
                               stop_time=options["StopTime"],
                               output_interval=options["StepSize"])
    assert validate_result(result, read_csv(str(me / "two_link_ref.csv")),
                           options["StartTime"], options["StopTime"]) is None


def test_flexbeam_build_writes_the_tree_of_the_fmu_it_built(monkeypatch, tmp_path, capsys):
    built = fmu_path("two_link")
    monkeypatch.setattr(build_fmu, "build_fmu", lambda *args, **kwargs: built)
    assert build_fmu.main(["two_link", "--cross-check", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("wrote ") == 2 and "fmus/2.0/me/linux64/flexbeam-fmu/" in out
