"""The batched engine's request to glibc's malloc (sailsim.sim.heap): freed temporaries keep their pages."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from sailsim.sim import heap

# a working set like a batched step's: eight (N, 6) arrays of N = 10,000 boats made and freed, 50 times;
# prints the page faults per round and whether keep_freed_memory took; the module (argv[1]) is loaded alone,
# without the imports of the sailsim package, which it does not need
PROGRAM = """
import importlib.util
import resource
import sys
import numpy as np
spec = importlib.util.spec_from_file_location("heap", sys.argv[1])
heap = importlib.util.module_from_spec(spec)
spec.loader.exec_module(heap)
kept = heap.keep_freed_memory()
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def round_():
    arrays = [np.ones((10_000, 6)) for _ in range(8)]
    return sum(float(a[0, 0]) for a in arrays)
round_()
start = faults()
for _ in range(50):
    round_()
print(kept, (faults() - start) / 50)
"""


def _faults(**environment):
    out = subprocess.run([sys.executable, "-c", PROGRAM, heap.__file__], env={**os.environ, **environment},
                         check=True, capture_output=True, text=True).stdout.split()
    return out[0] == "True", float(out[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_freed_temporaries_keep_their_pages_unless_asked_not_to():
    kept, faults = _faults()
    assert kept and faults < 10
    # without the request the same working set comes back as fresh pages: 8 x 480 kB is ~940 pages a round
    kept, faults = _faults(SAILSIM_MALLOPT="0")
    assert not kept and faults > 100
