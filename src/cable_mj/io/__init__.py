"""Files in and out: every output written atomically (:mod:`~cable_mj.io.outputs`), every user
file read with a one-line error (:mod:`~cable_mj.io.readers`; nothing is unpickled or
evaluated), controller files (:mod:`~cable_mj.io.controller_files`) and the package's data."""
