"""``python -m sim``: the simulated cell (MuJoCo arm, gripper, wrist LRF, pile) on the bus until SIGTERM."""

import sys

from common.service_main import run_service
from sim.config import SimConfig
from sim.service import register

if __name__ == "__main__":
    sys.exit(run_service("sim", register, SimConfig))
