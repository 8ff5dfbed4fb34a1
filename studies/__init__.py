"""Studies: experiments and comparisons that use the product but are not part of it.

- ``seed2.py`` (with ``pointmass.py``, the point-mass models only it uses): seed 2's tracker experiment
  (scripts/reproduce_seed2.py, docs/trackers.md);
- ``arduplane_check.py``: the emulated ArduPlane against a recording of the real one (scripts/compare_arduplane.py).

Not installed with the package (pyproject's package list leaves it out); tests and scripts import it from the
repository root. ``companion`` never imports it (tests/unit/test_boundaries.py).
"""
