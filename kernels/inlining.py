"""Where the right-hand side's code is inlined and where it is called out of line (CUDA build time vs speed).

The equations of motion (kernels/dynamics.py ``derivative``, kernels/dop853_rv.py ``rate``) are called at 16
sites of the DOP853 kernel. Inlined with every model's code, NVRTC did not finish the module's sm_90 build
(> 10 CPU min). Out of line they passed the whole ``DynParams`` (3.3 kB: every model's struct) by value, a
local-memory copy at each of the 16 calls per step: the GPU step ran ~10x slower than version 1.

So the right-hand side is inlined (a gravity-only run reads the few fields it needs from registers), and
each heavy, optional model is one out-of-line function taking only its own structs: spherical harmonics,
the IERS orientation, drag's atmosphere, aerodynamic tables, burns, propellant mass, Sun/Moon and
radiation pressure. Its by-value copy is paid only where that model is on, next to work much larger than
the copy; never pass ``DynParams`` itself out of line: the callee's frame (3.3 kB of stack per thread) is
reserved even where the call is not taken (``cuobjdump --dump-resource-usage`` on the cubin shows it).
"""

import inspect

import warp as wp

OUT_OF_LINE = {"inline": False} if "inline" in inspect.signature(wp.func).parameters else {}
"""``@wp.func(**OUT_OF_LINE)``: emit the function out of line where this Warp has ``@wp.func(inline=)``;
older Warp inlines it as before (the same results, a slower CUDA compile)."""
