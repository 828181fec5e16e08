"""trained_law.py SRC DST: write SRC's network with the guidance law it was trained with (from its training profile)."""
import sys
from pathlib import Path

sys.path.insert(0, "scripts")
from set_guidance import guidance_diff, load_residual, set_guidance, trained_guidance  # noqa: E402

agent = load_residual(Path(sys.argv[1]))
set_guidance(Path(sys.argv[1]), Path(sys.argv[2]), guidance_diff(agent.guidance, trained_guidance(agent)))
