"""fmpy accepts the packaged FMUs and sees the interface the tables declare.

- ``fmpy validate`` (library call and CLI) reports no problem for every .fmu in target/fmu;
- ``fmpy.read_model_description`` parses them, and every variable of the interface table
  modelDescription/<Model>.toml is there with the declared type, causality, variability,
  value reference (= position in the table) and start value;
- the variables the master connects and the scenarios set have the right causality and type.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
import zipfile

import fmpy
import pytest
from fmpy.validation import validate_fmu

from conftest import FMU_NAMES, REPO_ROOT

# Interface as the brief / README tables name it: (name, type, causality).
PLANT_INTERFACE = [
    ("u", "Real", "input"),
    ("F_track", "Real", "input"),
    ("F_magnet", "Real", "input"),
    ("z_track_in", "Real", "input"),
    ("v_track_in", "Real", "input"),
    ("a_track_in", "Real", "input"),
    ("gap", "Real", "output"),
    ("B", "Real", "output"),
    ("i", "Real", "output"),
    ("a_magnet", "Real", "output"),
    ("z_track", "Real", "output"),
    ("v_track", "Real", "output"),
    ("F_em", "Real", "output"),
    ("z_magnet", "Real", "output"),
    ("v_magnet", "Real", "output"),
    ("contact", "Integer", "output"),
    ("F_load", "Real", "output"),
    # parameters the scenarios set
    ("gap0", "Real", "parameter"),
    ("start_in_equilibrium", "Boolean", "parameter"),
    ("track_model", "Integer", "parameter"),
    ("k_t", "Real", "parameter"),
    ("R", "Real", "parameter"),
    ("fix_magnet", "Boolean", "parameter"),
    ("force_model", "Integer", "parameter"),
    ("zeta_t", "Real", "parameter"),
    ("accel_bias", "Real", "parameter"),
]

CONTROLLER_INTERFACE = [
    ("gap", "Real", "input"),
    ("B", "Real", "input"),
    ("a_magnet", "Real", "input"),
    ("gap_ref", "Real", "input"),
    ("z_track", "Real", "input"),
    ("v_track", "Real", "input"),
    ("u", "Real", "output"),
    ("B_des", "Real", "output"),
    ("F_des", "Real", "output"),
    ("z_track_est", "Real", "output"),
    ("v_track_est", "Real", "output"),
    # parameters the scenarios and analyses set
    ("track_model", "Integer", "parameter"),
    ("k_t", "Real", "parameter"),
    ("mode", "Integer", "parameter"),
    ("kp", "Real", "parameter"),
    ("kd", "Real", "parameter"),
    ("T_delay", "Real", "parameter"),
    ("track_states", "Integer", "parameter"),
    ("Ts", "Real", "parameter"),
    ("a_u", "Real", "parameter"),
    ("omega_obs", "Real", "parameter"),
    ("zeta_t", "Real", "parameter"),
    ("gap_land", "Real", "parameter"),
    ("t_on", "Real", "parameter"),
]

BEAM_INTERFACE = [
    ("F", "Real", "input"),
    ("F_ext", "Real", "input"),
    ("z_load", "Real", "output"),
    ("v_load", "Real", "output"),
    ("a_load", "Real", "output"),
    ("z_mid", "Real", "output"),
    ("v_mid", "Real", "output"),
    ("x_load", "Real", "output"),
    ("EI", "Real", "parameter"),
    ("rhoA", "Real", "parameter"),
    ("L", "Real", "parameter"),
    ("n_modes", "Integer", "parameter"),
    ("zeta", "Real", "parameter"),
    ("x0", "Real", "parameter"),
    ("V", "Real", "parameter"),
    ("F_hold", "Integer", "parameter"),
]

INTERFACE = {"MaglevPlant": PLANT_INTERFACE, "LevitationController": CONTROLLER_INTERFACE, "GuidewayBeam": BEAM_INTERFACE}


def _variables(path):
    md = fmpy.read_model_description(str(path))
    return md, {v.name: v for v in md.modelVariables}


def test_every_fmu_in_target_fmu_is_found(all_fmus):
    names = {p.stem for p in all_fmus}
    assert set(FMU_NAMES) <= names, f"target/fmu holds {sorted(names)}, expected at least {FMU_NAMES}"


def test_validate_fmu_reports_no_problem(all_fmus):
    for path in all_fmus:
        problems = validate_fmu(str(path))
        assert problems == [], f"fmpy.validation.validate_fmu({path.name}) found problems:\n" + "\n".join(problems)


def test_fmpy_validate_cli_reports_no_problem(all_fmus):
    for path in all_fmus:
        r = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(path)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, f"fmpy validate {path.name} exited {r.returncode}:\n{r.stdout}\n{r.stderr}"
        assert "No problems found" in r.stdout, f"fmpy validate {path.name}:\n{r.stdout}\n{r.stderr}"


def test_model_structure_dependencies_are_in_ascending_order(all_fmus):
    """The FMI 2.0 schema: the indices of a `dependencies` list "are ordered according to
    size, starting with the smallest index" (fmpy validate does not check it). Every list of
    every section of every FMU, read straight from the XML."""
    lists = 0
    for path in all_fmus:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        n_vars = len(root.find("ModelVariables"))
        for section in root.find("ModelStructure"):
            for u in section.iter("Unknown"):
                deps = u.get("dependencies")
                if deps is None:
                    continue
                idx = [int(t) for t in deps.split()]
                lists += 1
                where = f"{path.name}: {section.tag} Unknown index {u.get('index')}"
                assert idx == sorted(set(idx)), f"{where}: dependencies {deps!r} not ascending"
                assert all(1 <= i <= n_vars for i in idx), f"{where}: {deps!r}"
    assert lists > 20, lists


@pytest.mark.parametrize("model", FMU_NAMES)
def test_model_description_is_fmi2_cosimulation(model, fmu_paths):
    md, _ = _variables(fmu_paths[model])
    assert md.fmiVersion == "2.0"
    assert md.modelName == model
    assert md.coSimulation is not None, f"{model} is not a Co-Simulation FMU"
    assert md.coSimulation.modelIdentifier == model
    assert md.modelExchange is None
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.defaultExperiment is not None
    assert float(md.defaultExperiment.stopTime) == 2.0
    assert float(md.defaultExperiment.stepSize) == 1e-4
    # the binary for this platform is there
    assert "linux64" in fmpy.supported_platforms(str(fmu_paths[model]))


@pytest.mark.parametrize("model", FMU_NAMES)
def test_interface_variables_exist_with_causality(model, fmu_paths):
    _, by_name = _variables(fmu_paths[model])
    wrong = []
    for name, ty, causality in INTERFACE[model]:
        v = by_name.get(name)
        if v is None:
            wrong.append(f"{name}: missing")
        elif (v.type, v.causality) != (ty, causality):
            wrong.append(f"{name}: {v.type} {v.causality}, expected {ty} {causality}")
    assert not wrong, f"{model}: " + "; ".join(wrong)


@pytest.mark.parametrize("model", FMU_NAMES)
def test_model_description_matches_interface_table(model, fmu_paths):
    """Every row of modelDescription/<Model>.toml is in the XML fmpy reads, and nothing else."""
    table = tomllib.loads((REPO_ROOT / "modelDescription" / f"{model}.toml").read_text())
    rows = table["variables"]
    md, by_name = _variables(fmu_paths[model])
    assert [v.name for v in md.modelVariables] == [r["name"] for r in rows]
    for vr, row in enumerate(rows):
        v = by_name[row["name"]]
        where = f"{model}.{row['name']}"
        assert v.valueReference == vr, f"{where}: valueReference {v.valueReference}, the table's position is {vr}"
        assert v.type == row["type"], f"{where}: type {v.type}, table says {row['type']}"
        assert v.causality == row["causality"], f"{where}: causality {v.causality}, table says {row['causality']}"
        if "variability" in row:
            assert v.variability == row["variability"], f"{where}: variability {v.variability}, table says {row['variability']}"
        if "start" in row:
            start = row["start"]
            assert v.start is not None, f"{where}: no start value, table says {start}"
            if row["type"] == "Boolean":
                assert str(v.start).lower() == str(start).lower(), f"{where}: start {v.start}, table says {start}"
            else:
                assert math.isclose(float(v.start), float(start), rel_tol=0, abs_tol=0), f"{where}: start {v.start}, table says {start}"
        if "unit" in row:
            assert v.unit == row["unit"], f"{where}: unit {v.unit}, table says {row['unit']}"
        if row["causality"] == "input":
            assert v.start is not None, f"{where}: an input needs a start value"


@pytest.mark.parametrize("model", FMU_NAMES)
def test_model_structure_lists_every_output(model, fmu_paths):
    md, _ = _variables(fmu_paths[model])
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    listed = [u.variable.name for u in md.outputs]
    assert listed == outputs


# Plant outputs with direct feedthrough, and from which inputs. a_magnet: the external forces
# act on the magnet (and in contact on the track) at once, and on its skids the magnet moves
# with an external track's acceleration; F_load: in contact the magnet's load on the track
# carries F_magnet (and, with the internal track, the track's reaction to F_track). Nothing
# depends directly on u or on z/v_track_in, F_load not on a_track_in either, so a guideway FMU
# (whose outputs have no feedthrough) and the controller couple without an algebraic loop.
PLANT_FEEDTHROUGH = {"a_magnet": ["F_magnet", "F_track", "a_track_in"], "F_load": ["F_magnet", "F_track"]}


def test_plant_a_magnet_direct_feedthrough(plant_fmu):
    """a_magnet and F_load are the only plant outputs that depend on inputs."""
    md, _ = _variables(plant_fmu)
    deps = {u.variable.name: sorted(d.name for d in (u.dependencies or [])) for u in md.outputs}
    for name, expected in PLANT_FEEDTHROUGH.items():
        assert deps[name] == expected, f"plant.{name} depends on {deps[name]}, expected {expected}"
    # fmpy reads a missing `dependencies` attribute (= depends on everything) like an empty
    # one (= depends on nothing): check the attribute itself in the XML.
    with zipfile.ZipFile(plant_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    names = [sv.get("name") for sv in root.iter("ScalarVariable")]
    for u in root.find("ModelStructure").find("Outputs"):
        name = names[int(u.get("index")) - 1]
        assert u.get("dependencies") is not None, f"plant.{name}: no dependencies attribute (means: depends on everything)"
        if name not in PLANT_FEEDTHROUGH:
            assert u.get("dependencies").strip() == "", f"plant.{name} should depend on the state only, dependencies: {u.get('dependencies')!r}"


def test_beam_has_no_direct_feedthrough(beam_fmu):
    """Every GuidewayBeam output depends on the state only (the plant's F_load -> beam.F ->
    beam.z_load -> plant.z_track_in loop has no algebraic part)."""
    with zipfile.ZipFile(beam_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    outputs = list(root.find("ModelStructure").find("Outputs"))
    declared = [sv.get("name") for sv in root.iter("ScalarVariable") if sv.get("causality") == "output"]
    assert {"z_load", "v_load", "a_load"} <= set(declared)
    assert len(outputs) == len(declared)
    for u in outputs:
        assert u.get("dependencies") == "", f"GuidewayBeam output #{u.get('index')} has dependencies {u.get('dependencies')!r}"
