"""One FMU as the master sees it (imports :mod:`cosim.common` only).

- :mod:`cosim.fmi.archive`: zip archives (FMUs, SSPs) read with limits;
- :mod:`cosim.fmi.components`: an FMU's static description (ports, types, capabilities) and
  the live FMI 2.0 instance the master drives;
- :mod:`cosim.fmi.fmi3`: the same for FMI 3.0;
- :mod:`cosim.fmi.loader`: an FMU extracted once per process and opened by FMI version;
- :mod:`cosim.fmi.names`: variable names (vectors, ranges), column headers, messages;
- :mod:`cosim.fmi.buffers`: the value buffers' element types per kind.
"""
