"""The laboratory beside the library: benchmarks, soaks, demos and the scripts that
produce the committed results in ``docs/``. Each is ``python -m urbandrive.tools.NAME``
(or ``urbandrive NAME`` for bench, soak and render-demo); none is imported by the
library itself."""
