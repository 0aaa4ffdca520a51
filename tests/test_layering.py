"""Physics and numerics never import presentation: importing them loads no matplotlib, no CLI."""

import subprocess
import sys

import pytest

NUMERIC = ["gaitforge.oscillation.natural_oscillation", "gaitforge.oscillation.optimal_gait",
           "gaitforge.oscillation.simulate", "gaitforge.oscillation.studies", "gaitforge.multibody",
           "gaitforge.models", "gaitforge.walking.continuation", "gaitforge.walking.sweep",
           "gaitforge.walking.findings", "gaitforge.study.execute", "gaitforge.study.families",
           "gaitforge.modelfile"]


@pytest.mark.parametrize("module", NUMERIC)
def test_numeric_module_imports_no_presentation(module):
    code = (f"import sys, {module}; bad = [m for m in sys.modules if m.split('.')[0] == 'matplotlib' "
            "or m.startswith(('gaitforge.cli', 'gaitforge.plotting', 'gaitforge.reproduce'))]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", f"{module} pulls in {out.stdout.strip()}"
