"""The HDF5 layout of ``granforce vibrate`` (docs/hdf5.md): gains (F, O, 4) with cases
g00, g01, g10, g11; omegas; outputs (1..N); modes; the static state and its flag."""
from __future__ import annotations

import json

import numpy as np

from granforce.io.hdf5 import new_file, write_provenance


def write_vibration(path, vib, config_text: str) -> None:
    s = vib.state
    with new_file(path) as h5:
        write_provenance(h5, "vibrate", config_text, seed=None, method=vib.method, amplitude=vib.amplitude,
                         drag=vib.drag, source=int(vib.drives.source) + 1,
                         inputs=json.dumps([int(vib.drives.in1) + 1, int(vib.drives.in2) + 1]),
                         main_table="gains,omegas,outputs")
        g = h5.create_dataset("gains", data=vib.gains)
        g.attrs["cases"] = ["00", "01", "10", "11"]
        g.attrs["axes"] = "omega, output, case"
        h5.create_dataset("omegas", data=vib.omegas)
        h5.create_dataset("outputs", data=np.asarray(vib.outputs) + 1)
        h5.create_dataset("modes", data=vib.modes)
        h5.create_dataset("stiffness", data=np.asarray(vib.tenths) / 10.0)
        st = h5.create_group("static")
        st.create_dataset("positions", data=np.stack([s.q[0::2], s.q[1::2]], axis=1))
        st.attrs["status"] = int(s.status)
        st.attrs["converged"] = bool(s.converged)
        st.attrs["residual"] = float(s.residual)
        st.attrs["contacts"] = int(s.contacts)
        if vib.opened is not None:
            h5.create_dataset("contacts_opened", data=vib.opened)
