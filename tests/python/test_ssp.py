"""`maglev ssp` archives run in two third-party SSP readers and reproduce the built-in master.

For plant + controller (the spring-rig lift from the skids) and for plant + controller +
GuidewayBeam (the magnet crossing the 2 m girder at 20 m/s), the test writes the archive with
`maglev ssp ... --csv`, which also runs the same system in the built-in Rust master, copies the
archive alone into an empty directory and runs it there, with nothing of this project:
- in fmpy: ``fmpy.ssp.simulation.simulate_ssp`` with the archive's parameter set (read with
  ``fmpy.ssp.ssd.read_ssd``, as docs/coupling.md shows);
- in libcosim: ``libcosimpy.CosimExecution.from_ssp_file(path, step_size=...)``.
Both must reproduce the built-in master's gap trajectory within 1e-9 m (well inside the
coupling error of the girder at this step, 0.5 um: docs/coupling.md table). The archive's structure is
checked against the SSP 1.0 schema (fmpy validates) and against the FMUs it carries.
"""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

from cosim_helpers import quiet_libcosim, read_csv, variable_refs

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
H = 1e-4
TOL = 1e-9  # m

CASES = {
    "plant-controller": [],
    "plant-controller-beam": ["--beam", "--speed", "20"],
}


@pytest.fixture(scope="module")
def archives(maglev_bin, fmu_paths, tmp_path_factory):
    """{case: (ssp path alone in an empty directory, built-in master CSV)}."""
    out = {}
    for case, extra in CASES.items():
        work = tmp_path_factory.mktemp(f"ssp-{case}")
        ssp, ref = work / f"{case}.ssp", work / f"{case}.csv"
        r = subprocess.run([str(maglev_bin), "ssp", *extra, "--out", str(ssp), "--csv", str(ref), "--no-build"], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, f"maglev ssp {' '.join(extra)} failed:\n{r.stdout}\n{r.stderr}"
        alone = tmp_path_factory.mktemp(f"user-{case}") / ssp.name
        shutil.copy(ssp, alone)
        out[case] = (alone, ref)
    return out



def archive_parameter_set(path):
    """What a user writes: the archive's per-component parameter sets as one fmpy ParameterSet
    with 'component.variable' names. (fmpy 0.3.22's simulate_ssp applies a parameter set only
    when given one, and turns any Boolean string into True, so Booleans become numbers here.)"""
    ssd = read_ssd(str(path))
    ps = ParameterSet(name="archive")
    for c in ssd.system.elements:
        for b in c.parameterBindings:
            for s in b.parameterValues:
                for p in s.parameters:
                    v = {"true": 1.0, "false": 0.0}[p.value] if p.type == "Boolean" else p.value
                    ps.parameters.append(Parameter(name=f"{c.name}.{p.name}", type=p.type, value=v))
    return ps


@pytest.mark.parametrize("case", list(CASES))
def test_archive_structure(archives, case):
    path, _ = archives[case]
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        assert root.get("version") == "1.0"
        system = root.find("ssd:System", NS)
        comps = system.findall("ssd:Elements/ssd:Component", NS)
        expected = {"plant", "controller"} | ({"beam"} if "beam" in case else set())
        assert {c.get("name") for c in comps} == expected
        units = {u.get("name") for u in root.findall("ssd:Units/ssc:Unit", NS)}
        connectors = {}
        for c in comps:
            src = c.get("source")
            assert src.startswith("resources/") and src in names, f"{c.get('name')}: {src} is not in the archive"
            md = fmpy.read_model_description(z.open(src))
            by_name = {v.name: v for v in md.modelVariables}
            for k in c.findall("ssd:Connectors/ssd:Connector", NS):
                v = by_name[k.get("name")]
                assert k.get("kind") == v.causality
                typed = list(k)
                assert len(typed) == 1 and typed[0].tag == f"{{{NS['ssc']}}}{v.type}", f"{c.get('name')}.{v.name}: connector type {typed}"
                if v.type == "Real" and v.unit:
                    assert typed[0].get("unit") == v.unit and v.unit in units
                connectors[(c.get("name"), v.name)] = v.causality
            # Parameter set: typed values of parameters of this FMU.
            for b in c.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                ssv = ET.fromstring(z.read(b.get("source")))
                for p in ssv.findall("ssv:Parameters/ssv:Parameter", NS):
                    v = by_name[p.get("name")]
                    assert v.causality in ("parameter", "input")
                    (val,) = list(p)
                    assert val.tag == f"{{{NS['ssv']}}}{v.type}"
        for con in system.findall("ssd:Connections/ssd:Connection", NS):
            a = (con.get("startElement"), con.get("startConnector"))
            b = (con.get("endElement"), con.get("endConnector"))
            assert connectors[a] == "output" and connectors[b] == "input"
        # No unconnected input connector (fmpy would overwrite its start value with 0).
        ends = {(con.get("endElement"), con.get("endConnector")) for con in system.findall("ssd:Connections/ssd:Connection", NS)}
        assert all(k in ends for k, kind in connectors.items() if kind == "input")
    read_ssd(str(path))  # validates against the SSP 1.0 schema


@pytest.mark.parametrize("case", list(CASES))
def test_fmpy_simulate_ssp_reproduces_the_builtin_master(archives, case):
    path, ref = archives[case]
    names, data = read_csv(ref)
    t_end = data[-1, 0]
    res = simulate_ssp(str(path), stop_time=t_end, step_size=H, parameter_set=archive_parameter_set(path))
    # simulate_ssp's row at t holds the outputs after the step from t (at t + h).
    gap = res["plant.gap"]
    n = len(gap)
    assert n >= len(data) - 1
    ref_gap = data[1 : n + 1, names.index("plant.gap")]
    n = min(n, len(ref_gap))
    diff = np.max(np.abs(gap[:n] - ref_gap[:n]))
    assert diff < TOL, f"{case}: fmpy simulate_ssp differs from the built-in master by {diff:.3e} m"
    assert np.ptp(ref_gap) > 1e-3, "the scenario should move the gap (lift from 8 mm)"


@pytest.mark.parametrize("case", list(CASES))
def test_libcosim_from_ssp_file_reproduces_the_builtin_master(archives, case):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    quiet_libcosim()
    path, ref = archives[case]
    names, data = read_csv(ref)
    ex = CosimExecution.from_ssp_file(str(path), step_size=int(round(H * 1e9)))
    obs = CosimObserver.create_last_value()
    assert ex.add_observer(observer=obs)
    plant = ex.slave_index_from_instance_name("plant")
    vr = variable_refs(ex, plant)["gap"][0]
    steps = len(data) - 1
    gap = np.empty(steps)
    for k in range(steps):
        assert ex.step()
        gap[k] = obs.last_real_values(plant, [vr])[0]
    diff = np.max(np.abs(gap - data[1:, names.index("plant.gap")]))
    assert diff < TOL, f"{case}: libcosim differs from the built-in master by {diff:.3e} m"


def test_crossing_archive_carries_the_moving_load(archives):
    """The girder's parameter set puts the magnet on the approach at -V T_entry, moving at V,
    and the built-in run shows it crossing the span (x_load from < 0 to > L)."""
    path, ref = archives["plant-controller-beam"]
    ps = {p.name: p.value for p in archive_parameter_set(path).parameters}
    assert float(ps["beam.V"]) == 20.0 and float(ps["beam.x0"]) < 0
    assert float(ps["plant.track_model"]) == 2
    names, data = read_csv(ref)
    x = data[:, names.index("beam.x_load")]
    assert x[0] < 0 < float(ps["beam.L"]) < x[-1]


@pytest.mark.parametrize(
    "args,message",
    [
        (["--beam", "--speed", "-3"], "speed"),
        (["--speed", "10"], "--beam"),
        (["--controller", "xx", "--beam"], "controller"),
        (["--frobnicate"], "unknown option"),
    ],
)
def test_ssp_command_rejects_bad_options(maglev_bin, tmp_path, args, message):
    r = subprocess.run([str(maglev_bin), "ssp", *args, "--out", str(tmp_path / "x.ssp"), "--no-build"], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert message in r.stderr, r.stderr
    assert not (tmp_path / "x.ssp").exists()


def test_readme_ssp_snippet_runs_as_written(archives):
    """The dozen lines of docs/coupling.md (libcosim and fmpy) run on the archive and give its trajectory."""
    from conftest import REPO_ROOT

    readme = (REPO_ROOT / "docs" / "coupling.md").read_text()
    start = readme.index("**SSP.**")
    code = readme[readme.index("```python", start) + len("```python") : readme.index("```", readme.index("```python", start) + 9)]
    path, ref = archives["plant-controller"]
    assert "maglev-lift.ssp" in code
    quiet_libcosim()
    ns = {}
    exec(compile(code.replace("maglev-lift.ssp", str(path)), "docs/coupling.md", "exec"), ns)
    names, data = read_csv(ref)
    ref_gap = data[1:, names.index("plant.gap")]
    gap = ns["res"]["plant.gap"]
    n = min(len(gap), len(ref_gap))  # fmpy's accumulated time may take one step more
    assert n >= len(ref_gap) - 1
    assert np.max(np.abs(gap[:n] - ref_gap[:n])) < TOL
    assert ns["ex"].status().current_time == 2_000_000_000
