import sys
from pathlib import Path

# the DEM test builders (tests/dem/dem_builders.py) are importable from every test
sys.path.insert(0, str(Path(__file__).parent / "dem"))
