"""Drive a plant FMU from fmpy as a Python master would: per communication step of 1e-4 s,
setReal(u, F_track, F_magnet), doStep, getReal(9 outputs). Used by `maglev bench` for the
pythonfmu plant and for this repository's MaglevPlant alike (same loop, same inputs).

    python drive_fmpy.py FMU STEPS      # prints "ns_per_step X" and "gap_end X" (gap after 30 ms)
"""

import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

INPUTS = ("u", "F_track", "F_magnet")
OUTPUTS = ("gap", "B", "i", "a_magnet", "z_track", "v_track", "F_em", "z_magnet", "v_magnet")


def main(path, steps):
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    vin = [vr[n] for n in INPUTS]
    vout = [vr[n] for n in OUTPUTS]
    # 4 V, a little below the equilibrium voltage R i0 = 4.81 V at 5 mm: the flux decays and
    # the magnet falls towards its skids (open loop, the same for both plants).
    u0 = 4.0
    h = 1e-4
    t0 = time.perf_counter()
    y = None
    gap_check = None
    for k in range(steps):
        slave.setReal(vin, [u0, 0.0, 0.0])
        slave.doStep(k * h, h)
        y = slave.getReal(vout)
        if k == 299:
            gap_check = y[0]
    wall = time.perf_counter() - t0
    slave.terminate()
    slave.freeInstance()
    print("ns_per_step %.1f" % (wall / steps * 1e9))
    print("gap_end %.12g" % (gap_check if gap_check is not None else y[0]))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
